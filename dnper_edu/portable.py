r"""Portable kernels: the settings under which every x86-64 processor computes the same bits.

Each numerical library picks its kernels for the processor it finds: torch's own (``ATEN_CPU_CAPABILITY``:
AVX-512, AVX2 or none), MKL's matrix products (``MKL_CBWR``), oneDNN's (``ONEDNN_MAX_CPU_ISA``), NumPy's
(``NPY_DISABLE_CPU_FEATURES``) and Numba's compiled loops (``NUMBA_CPU_NAME``). Pinned to what every x86-64
processor has, the same run gives the same bits on any of them: ``benchmarks/portable.py`` measures it
on this machine and on emulated processors, with its price in speed (``docs/performance.md``).

The settings are read when the libraries load, so they must be in the environment before Python
imports torch or NumPy: ``dnper-edu train --portable`` and ``dnper-edu compare --portable`` set them first,
and so does `enable`. A run records them in its ``platform.json`` (``environment``). They are not the
default: they make training slower, and only x86-64 processors share them (an ARM processor computes
other bits whatever the settings).
"""

from __future__ import annotations

import os
import sys

from .errors import ConfigError

#: every library on the kernels that all x86-64 processors have
PORTABLE_ENV: dict[str, str] = {
    "ATEN_CPU_CAPABILITY": "default",  # torch: no AVX2 / AVX-512 kernels
    "MKL_CBWR": "COMPATIBLE",  # MKL: its conditional numerical reproducibility, the SSE2 code path
    "ONEDNN_MAX_CPU_ISA": "SSE41",  # oneDNN
    "NPY_DISABLE_CPU_FEATURES": "X86_V3 X86_V4 AVX512_ICL AVX512_SPR AVX AVX2 FMA3 F16C AVX512F AVX512CD "
                                "AVX512_SKX AVX512_CLX AVX512_CNL",  # NumPy's dispatch (2.4 names and older)
    "NUMBA_CPU_NAME": "generic",  # Numba: compile for any x86-64
}


def active() -> bool:
    """Whether this process runs with the portable settings."""
    return all(os.environ.get(name) == value for name, value in PORTABLE_ENV.items())


def enable() -> None:
    """Put the portable settings into this process's environment, before torch and NumPy load.

    Raises `dnper_edu.errors.ConfigError` if one of them is loaded already: its kernels are chosen."""
    if active():
        return
    loaded = [name for name in ("torch", "numpy", "numba") if name in sys.modules]
    if loaded:
        raise ConfigError(f"portable kernels must be chosen before {loaded[0]} is imported: set them in the "
                          "environment (python -c 'from dnper_edu.portable import PORTABLE_ENV; "
                          "print(PORTABLE_ENV)') or use dnper-edu train --portable")
    os.environ.update(PORTABLE_ENV)
