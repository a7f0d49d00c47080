# Everything a fresh machine needs, one target each. The virtual environment lives in .venv.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
# torch first, CPU build: on Linux from the PyTorch project's CPU-only index (PyPI's Linux wheel is the CUDA
# build, several GB); where that index cannot be reached, pip's configured index (tools/install_torch.py).
# macOS and Windows wheels on PyPI are CPU-only already. `make TORCH_INDEX= ...` uses pip's index everywhere.
TORCH_VERSION ?= 2.13.0
TORCH_INDEX ?= $(if $(filter Linux,$(shell uname -s)),https://download.pytorch.org/whl/cpu,)

.PHONY: install dev tui test test-kernels lint bench docs docs-serve notebooks chapters clean

# each set-up runs once, and again when pyproject.toml changes (a stamp in the venv), so that `make tui`
# opens the app straight away the second time; every step says what it does
install: $(VENV)/.stamp-install
dev: $(VENV)/.stamp-dev

$(BIN)/python:
	@$(PY) -c 'import sys; sys.exit(sys.version_info < (3, 11))' 2>/dev/null || \
		{ echo "dnper-edu needs Python 3.11 or newer; $(PY) is $$($(PY) --version 2>&1) (make PY=python3.12 ...)"; exit 2; }
	@echo "==> creating $(VENV), a virtual environment for $$($(PY) --version 2>&1)"
	@$(PY) -m venv $(VENV)
	@echo "==> upgrading pip in $(VENV)"
	@$(BIN)/python -m pip install -q --upgrade pip

$(VENV)/.stamp-torch: | $(BIN)/python
	@$(BIN)/python tools/install_torch.py $(TORCH_VERSION) "$(TORCH_INDEX)"
	@touch $@

$(VENV)/.stamp-install: pyproject.toml $(VENV)/.stamp-torch
	@echo "==> installing dnper-edu and its dependencies (gymnasium with Box2D, textual, JupyterLab, ...)"
	@$(BIN)/python -m pip install --progress-bar on -e ".[box2d]"
	@touch $@
	@echo "==> installed: the commands are in $(VENV)/bin (run them as $(BIN)/dnper-tui, or put them on PATH"
	@echo "    with: source $(BIN)/activate)"

$(VENV)/.stamp-dev: pyproject.toml $(VENV)/.stamp-torch
	@echo "==> installing dnper-edu with the test, docs and comparison extras (pytest, mkdocs, SB3, Ray, ...)"
	@$(BIN)/python -m pip install --progress-bar on -e ".[box2d,dev,docs,compare,ray]"
	@touch $@ $(VENV)/.stamp-install

tui: install
	@echo "==> starting $(BIN)/dnper-tui (DNPER-DDPG on Pendulum-v1; q saves and leaves)"
	@$(BIN)/dnper-tui

test: dev
	$(BIN)/python -m pytest -n 2

# the tests that train, again with torch's portable kernels instead of this CPU's: training's last bits
# differ, so a test that compares training numbers with values recorded elsewhere fails here
KERNEL ?= default
test-kernels: dev
	ATEN_CPU_CAPABILITY=$(KERNEL) $(BIN)/python -m pytest -n 2 -m "trains and not slow"

lint: dev
	$(BIN)/ruff check .

bench: dev
	$(BIN)/python benchmarks/run_all.py

# every chapter executed in full mode, stored in docs/chapters/ for the site (about 8 minutes on 2 cores)
chapters: dev
	$(BIN)/python docs/build_chapters.py --jobs 2

# (NO_MKDOCS_2_WARNING: Material's end-of-life notice; we stay on MkDocs on purpose, see docs/usage.md)
docs: dev
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs build --strict

docs-serve: dev
	NO_MKDOCS_2_WARNING=1 $(BIN)/mkdocs serve

# JupyterLab refuses to run as root unless told; containers often are root
ROOT_FLAG := $(if $(filter 0,$(shell id -u)),--allow-root,)

notebooks: install
	cd notebooks && ../$(BIN)/jupyter lab $(ROOT_FLAG)

clean:
	rm -rf site build *.egg-info .pytest_cache .ruff_cache
