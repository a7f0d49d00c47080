"""Rerun one committed reproduction cell with the code checked out now, and compare its logs.

    python experiments/verify_cell.py results/reproduction/cells/Pendulum-v1/dnper/seed0

Training is deterministic on a CPU, so the rerun's episodes.csv and eval.csv must equal the
committed ones in every column but the wall time. Exit status 0 if they do, 1 if not.
"""

from __future__ import annotations

import csv
import sys
import tempfile
from pathlib import Path

from dnper_edu.config import Config
from dnper_edu.training import train


def rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return [{k: v for k, v in row.items() if k != "wall_time"} for row in csv.DictReader(f)]


def main(cell: str) -> int:
    committed = Path(cell)
    config = Config.load(committed / "config.json")
    if config.algo == "ppo":
        print("PPO cells come from Stable-Baselines3; this script checks the dnper-edu algorithms")
        return 1
    with tempfile.TemporaryDirectory() as tmp:
        rerun = Path(tmp) / "rerun"
        train(config, rerun)
        for name in ("episodes.csv", "eval.csv"):
            old, new = rows(committed / name), rows(rerun / name)
            if old != new:
                pairs = enumerate(zip(old, new, strict=False))
                first = next((i for i, (a, b) in pairs if a != b), min(len(old), len(new)))
                print(f"{name} differs from row {first + 1} ({len(old)} committed rows, {len(new)} rerun)")
                return 1
            print(f"{name}: {len(old)} rows identical")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1]))
