# Everything a fresh machine needs, one target each. The virtual environment lives in .venv.
PY ?= python3
VENV ?= .venv
BIN := $(VENV)/bin
# torch first and pinned: the CPU build from the local wheel directory (an unpinned torch pulls CUDA)
TORCH ?= torch==2.13.0

.PHONY: install dev tui test lint bench docs docs-serve notebooks chapters clean

# each set-up runs once, and again when pyproject.toml changes (a stamp in the venv), so that `make tui`
# opens the app straight away the second time, without pip's output in front of it
install: $(VENV)/.stamp-install
dev: $(VENV)/.stamp-dev

$(VENV)/.stamp-install: pyproject.toml
	@test -x $(BIN)/python || $(PY) -m venv $(VENV)
	@$(BIN)/python -m pip install -q --upgrade pip
	@$(BIN)/python -m pip install -q $(TORCH)
	@$(BIN)/python -m pip install -q -e ".[box2d]"
	@touch $@

$(VENV)/.stamp-dev: pyproject.toml
	@test -x $(BIN)/python || $(PY) -m venv $(VENV)
	@$(BIN)/python -m pip install -q --upgrade pip
	@$(BIN)/python -m pip install -q $(TORCH)
	@$(BIN)/python -m pip install -q -e ".[box2d,dev,docs,compare,ray]"
	@touch $@ $(VENV)/.stamp-install

tui: install
	$(BIN)/dnper-tui

test: dev
	$(BIN)/python -m pytest -n 2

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
