r"""Which machine and which software made a run: its *platform*, recorded beside every run.

Training is deterministic on one platform: the same seed, code and platform give the same bits, run
after run. Across platforms it is not. The last bits of a float32 matrix product depend on which
kernels the libraries pick for the processor (AVX-512 or AVX2 or none, Intel or AMD, x86 or ARM), on
the library versions and on the thread count; after a few thousand updates those bits have grown
into different episode returns. So a run records where it was made, and a comparison with another
machine's numbers is a statistical one (``experiments/verify_cell.py``), never a row-by-row one.

`platform_record` is what a run folder's ``platform.json`` holds for each training session; the
fields of `NUMERIC_FIELDS` are those that can change the numbers; `differences` names the ones
in which two records differ.
"""

from __future__ import annotations

import functools
import os
import platform
import subprocess
import sys
from importlib import metadata
from pathlib import Path
from typing import Any

#: environment variables that choose kernels or threads, read before the libraries load
KERNEL_VARIABLES = (
    "ATEN_CPU_CAPABILITY", "MKL_CBWR", "MKL_ENABLE_INSTRUCTIONS", "ONEDNN_MAX_CPU_ISA", "NPY_DISABLE_CPU_FEATURES",
    "NUMBA_CPU_NAME", "OMP_NUM_THREADS", "MKL_NUM_THREADS",
)

#: the fields of a record on which training's floating-point results depend
NUMERIC_FIELDS = (
    "machine", "cpu", "cpu_capability", "threads", "python", "torch", "numpy", "numba", "gymnasium", "box2d",
    "environment",
)

_PACKAGES = {"torch": "torch", "numpy": "numpy", "numba": "numba", "gymnasium": "gymnasium", "box2d": "box2d",
             "dnper_edu": "dnper-edu"}


def _version(distribution: str) -> str | None:
    try:
        return metadata.version(distribution)
    except metadata.PackageNotFoundError:
        return None


@functools.cache
def cpu_model() -> str:
    """The processor's name ("AMD EPYC 7B13", "Apple M2", ...), or the architecture if the OS does not say."""
    if sys.platform.startswith("linux"):
        try:
            for line in Path("/proc/cpuinfo").read_text(errors="replace").splitlines():
                key, _, value = line.partition(":")
                if key.strip() in ("model name", "Hardware", "Processor", "uarch") and value.strip():
                    return value.strip()
        except OSError:
            pass
    elif sys.platform == "darwin":
        try:
            out = subprocess.run(["sysctl", "-n", "machdep.cpu.brand_string"], capture_output=True, text=True,
                                 timeout=5, check=False).stdout.strip()
            if out:
                return out
        except (OSError, subprocess.SubprocessError):
            pass
    return platform.processor() or platform.machine() or "unknown"


@functools.cache
def source_commit() -> str | None:
    """The git commit of the source tree dnper-edu runs from (``+dirty`` if it has changes), or ``None``
    where there is no repository or no git (an installed wheel): never an error."""
    here = Path(__file__).resolve().parent
    try:
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=here, capture_output=True, text=True,
                                timeout=10, check=False)
        if commit.returncode != 0 or not commit.stdout.strip():
            return None
        dirty = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", "."], cwd=here,
                               capture_output=True, text=True, timeout=10, check=False).stdout.strip()
    except (OSError, subprocess.SubprocessError):
        return None
    return commit.stdout.strip() + ("+dirty" if dirty else "")


def platform_record(threads: int | None = None) -> dict[str, Any]:
    """This process's platform: OS, processor, torch's CPU capability, thread count, library versions,
    the kernel-choosing environment variables set, and dnper-edu's version and commit.

    ``threads`` is torch's thread count for training (default: torch's current one)."""
    import torch

    versions = {field: _version(dist) for field, dist in _PACKAGES.items()}
    return {
        "os": platform.platform(),
        "machine": platform.machine(),
        "cpu": cpu_model(),
        "cpu_capability": torch.backends.cpu.get_cpu_capability(),
        "threads": int(threads if threads is not None else torch.get_num_threads()),
        "python": platform.python_version(),
        **versions,
        "commit": source_commit(),
        "environment": {name: os.environ[name] for name in KERNEL_VARIABLES if name in os.environ},
    }


def differences(a: dict[str, Any] | None, b: dict[str, Any] | None) -> list[str]:
    """The numeric fields in which two records differ, as ``"field: a -> b"`` (``["platform not recorded"]``
    if either is missing); an empty list means the same platform."""
    if not a or not b:
        return ["platform not recorded"]
    return [f"{field}: {a.get(field)} -> {b.get(field)}" for field in NUMERIC_FIELDS if a.get(field) != b.get(field)]


def describe(record: dict[str, Any] | None) -> str:
    """One line: ``AMD EPYC 7B13 (AVX2), 1 thread, Linux x86_64, Python 3.11.7, torch 2.13.0, numpy 2.3.5``."""
    if not record:
        return "platform not recorded"
    threads = record.get("threads")
    system = (record.get("os") or "").split("-")[0]
    text = (f"{record.get('cpu')} ({record.get('cpu_capability')}), {threads} thread{'s' if threads != 1 else ''}, "
            f"{system} {record.get('machine')}, Python {record.get('python')}, torch {record.get('torch')}, "
            f"numpy {record.get('numpy')}")
    if record.get("environment"):
        text += ", " + " ".join(f"{k}={v}" for k, v in record["environment"].items())
    return text
