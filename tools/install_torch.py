"""Install torch, CPU build, into the running Python (``make install`` and ``make dev`` call it first).

    python tools/install_torch.py VERSION [INDEX_URL]

Everything in dnper-edu runs on a CPU. On Linux, PyPI's torch wheel is the CUDA build (several GB with
its NVIDIA libraries); the PyTorch project's own index, https://download.pytorch.org/whl/cpu, has the
CPU-only build (under 1 GB installed). So on Linux this asks that index for torch ``VERSION``; where it
cannot be reached (a machine that reaches only a package mirror, say), it says so in one line and installs
``torch==VERSION`` from pip's configured index instead. On macOS and Windows PyPI's wheels are CPU-only
already; ``INDEX_URL`` empty means PyPI (or whatever pip is configured with) everywhere.
"""

from __future__ import annotations

import subprocess
import sys
import urllib.error
import urllib.request


def reachable(index: str, timeout: float = 10.0) -> bool:
    try:
        with urllib.request.urlopen(index.rstrip("/") + "/torch/", timeout=timeout):
            return True
    except (urllib.error.URLError, OSError, ValueError):
        return False


def pip_install(*args: str) -> int:
    return subprocess.call([sys.executable, "-m", "pip", "install", "--progress-bar", "on", *args])


def main(version: str, index: str = "") -> int:
    wanted = f"torch=={version}"
    try:
        import torch  # already there (a venv that is set up): keep it if it is the pinned version

        if torch.__version__.split("+")[0] == version:
            print(f"==> torch {torch.__version__} is installed already")
            return 0
    except ImportError:
        pass
    if index and reachable(index):
        print(f"==> installing torch {version}, CPU build, from {index}", flush=True)
        if pip_install(wanted, "--index-url", index) == 0:
            return 0
        print(f"==> installing from {index} failed; trying pip's configured index instead", flush=True)
    elif index:
        print(f"==> {index} cannot be reached: installing {wanted} from pip's configured index instead "
              "(on Linux, PyPI's wheel is the CUDA build, several GB; a local mirror may hold the CPU one)", flush=True)
    else:
        print(f"==> installing {wanted} from pip's configured index", flush=True)
    return pip_install(wanted)


if __name__ == "__main__":
    sys.exit(main(*sys.argv[1:3]))
