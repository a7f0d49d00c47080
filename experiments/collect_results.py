"""Copy the small files of a reproduction grid into the repository: the report, figures,
per-cell summaries and logs (episodes, evaluations, configs), never the checkpoints.

    python experiments/collect_results.py runs/repro results/reproduction
"""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

KEEP = ("config.json", "summary.json", "episodes.csv", "eval.csv", "platform.json", "sb3.json")


def main(grid: str, dest: str) -> None:
    src, out = Path(grid), Path(dest)
    out.mkdir(parents=True, exist_ok=True)
    shutil.copy2(src / "grid.json", out / "grid.json")
    if (src / "report").exists():
        shutil.copytree(src / "report", out / "report", dirs_exist_ok=True)
    for summary in src.glob("*/*/seed*/summary.json"):
        cell = summary.parent
        target = out / "cells" / cell.relative_to(src)
        target.mkdir(parents=True, exist_ok=True)
        for name in KEEP:
            if (cell / name).exists():
                shutil.copy2(cell / name, target / name)
    print(f"copied the report and {len(list(out.glob('cells/*/*/seed*')))} cells to {out}")


if __name__ == "__main__":
    main(*sys.argv[1:3])
