"""Shared helpers of the benchmark scripts: machine description, JSON and Markdown output."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import time
from pathlib import Path
from typing import Any

RESULTS = Path(__file__).resolve().parent / "results"


def machine() -> dict[str, Any]:
    """What the numbers were measured on."""
    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    import numpy
    import torch

    try:
        here = Path(__file__).parent
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                                cwd=here, check=False).stdout.strip()
        changed = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no", "--", "../dnper_edu",
                                  "../tui", "*.py"], capture_output=True, text=True, cwd=here, check=False).stdout
        if commit and changed.strip():
            commit += "+uncommitted changes"  # the numbers are not those of the commit alone
    except OSError:
        commit = ""
    return {
        "cpu": cpu,
        "cores": os.cpu_count(),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "numpy": numpy.__version__,
        "torch_threads": torch.get_num_threads(),
        "commit": commit,
        "date": time.strftime("%Y-%m-%d"),
    }


def write_results(name: str, data: dict[str, Any], table: str, quick: bool) -> None:
    """Write results/NAME.json and results/NAME.md (quick runs go to results/quick/, not committed)."""
    folder = RESULTS / "quick" if quick else RESULTS
    folder.mkdir(parents=True, exist_ok=True)
    data = {"machine": machine(), **data}
    (folder / f"{name}.json").write_text(json.dumps(data, indent=2) + "\n")
    m = data["machine"]
    footer = (f"\n*Measured on {m['cpu']} ({m['cores']} cores), Python {m['python']}, torch {m['torch']}, "
              f"{m['torch_threads']} torch thread(s), commit {m['commit']}, {m['date']}.*\n")
    (folder / f"{name}.md").write_text(table + footer)
    print(table + footer)


def markdown_table(header: list[str], rows: list[list[Any]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(str(c) for c in row) + " |" for row in rows]
    return "\n".join(lines) + "\n"


def load_baseline(rev: str) -> Any:
    """The ``dnper_edu`` package of commit ``rev``, imported beside the current one under another name
    (``dnper_edu_at_REV``), so that a benchmark can run the code before a change and after it in one process.
    The package imports itself relatively, so a renamed copy is a working package."""
    import importlib
    import sys
    import tarfile
    import tempfile

    root = Path(__file__).resolve().parents[1]
    sha = subprocess.run(["git", "rev-parse", "--short", rev], cwd=root, capture_output=True, text=True,
                         check=True).stdout.strip()
    name = f"dnper_edu_at_{sha}"
    folder = Path(tempfile.gettempdir()) / f"dnper-baseline-{sha}"
    if not (folder / name).exists():
        folder.mkdir(parents=True, exist_ok=True)
        archive = folder / "src.tar"
        subprocess.run(["git", "archive", "-o", str(archive), sha, "dnper_edu"], cwd=root, check=True)
        with tarfile.open(archive) as tar:
            tar.extractall(folder, filter="data")
        (folder / "dnper_edu").rename(folder / name)
    if str(folder) not in sys.path:
        sys.path.insert(0, str(folder))
    package = importlib.import_module(name)
    importlib.import_module(f"{name}.training")
    package.sha = sha
    return package
