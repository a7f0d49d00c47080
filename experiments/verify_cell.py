"""Rerun one reproduction cell with the code checked out now, and check it against the committed logs.

    python experiments/verify_cell.py results/reproduction/cells/Pendulum-v1/dnper/seed0

Training is deterministic on one platform (processor, its kernels, library versions, threads), not
across platforms (`dnper_edu.provenance`). So the check depends on where the cell was made:

* **the same platform** as this machine (the cell's ``platform.json`` and this process agree on every
  field that changes numbers): the rerun's episodes.csv and eval.csv must equal the committed ones in
  every column but the wall time, row by row;
* **another platform, or none recorded**: one line says what differs, then a statistical check that
  holds on any machine: the rerun's final return must lie within the 99% prediction interval of the
  final returns of the cell's seeds (its own and its siblings' in the same folder),
  mean +- t(0.995, n-1) * sd * sqrt(1 + 1/n). For a new run drawn like the committed ones it fails 1% of
  the time (``tests/test_grid.py`` simulates it); it catches a change that moves the final return
  by several times the spread between seeds (a broken update), not a subtle one.

Exit status 0 if the check holds, 1 if not.
"""

from __future__ import annotations

import csv
import math
import sys
import tempfile
from pathlib import Path

from dnper_edu.config import Config
from dnper_edu.provenance import differences
from dnper_edu.runs import read_csv, read_platforms, run_platform
from dnper_edu.training import train

LEVEL = 0.99


def rows(path: Path) -> list[dict[str, str]]:
    with path.open(newline="") as f:
        return [{k: v for k, v in row.items() if k != "wall_time"} for row in csv.DictReader(f)]


def final_return(cell: Path) -> float | None:
    """The last evaluation's mean return of a run folder (``None`` if it has none)."""
    table = read_csv(cell / "eval.csv") if (cell / "eval.csv").exists() else {}
    values = table.get("mean_return")
    return None if values is None or not len(values) else float(values[-1])


def prediction_interval(values: list[float], level: float = LEVEL) -> tuple[float, float]:
    r"""The interval that holds a new draw from the distribution of ``values`` (normal) with probability
    ``level``: $\bar x \pm t_{(1+\text{level})/2,\,n-1}\, s \sqrt{1 + 1/n}$."""
    from scipy.stats import t

    n = len(values)
    mean = sum(values) / n
    sd = math.sqrt(sum((v - mean) ** 2 for v in values) / (n - 1))
    half = float(t.ppf((1 + level) / 2, n - 1)) * sd * math.sqrt(1 + 1 / n)
    return mean - half, mean + half


def identical(committed: Path, rerun: Path) -> bool:
    for name in ("episodes.csv", "eval.csv"):
        old, new = rows(committed / name), rows(rerun / name)
        if old != new:
            pairs = enumerate(zip(old, new, strict=False))
            first = next((i for i, (a, b) in pairs if a != b), min(len(old), len(new)))
            print(f"{name} differs from row {first + 1} ({len(old)} committed rows, {len(new)} rerun)")
            return False
        print(f"{name}: {len(old)} rows identical")
    return True


def statistically_close(committed: Path, rerun: Path) -> bool:
    seeds = sorted(p for p in committed.parent.glob("seed*") if (p / "eval.csv").exists())
    finals = {p.name: final_return(p) for p in seeds}
    values = [v for v in finals.values() if v is not None]
    new = final_return(rerun)
    shown = ", ".join(f"{k} {v:.1f}" for k, v in finals.items() if v is not None)
    if new is None or len(values) < 3:
        print(f"cannot check: the rerun's final return is {new}, and {len(values)} committed seeds have one "
              "(3 or more are needed)")
        return False
    low, high = prediction_interval(values)
    holds = low <= new <= high
    print(f"final return: rerun {new:.1f}; committed {shown}; {int(LEVEL * 100)}% prediction interval of a "
          f"run like these [{low:.1f}, {high:.1f}]: {'holds' if holds else 'does not hold'}")
    return holds


def main(cell: str) -> int:
    committed = Path(cell)
    config = Config.load(committed / "config.json")
    if config.algo == "ppo":
        print("PPO cells come from Stable-Baselines3; this script checks the dnper-edu algorithms")
        return 1
    with tempfile.TemporaryDirectory() as tmp:
        rerun = Path(tmp) / "rerun"
        train(config, rerun)
        here = run_platform(rerun)
        made = run_platform(committed)
        changed = differences(made, here)
        if not changed:
            print("same platform as the cell: checking row by row")
            return 0 if identical(committed, rerun) else 1
        if read_platforms(committed) and made is None:
            changed = ["the cell was trained on several platforms (it was resumed elsewhere)"]
        print(f"another platform ({'; '.join(changed)}): the rows cannot be compared; checking the final return")
        return 0 if statistically_close(committed, rerun) else 1


if __name__ == "__main__":
    import argparse

    from dnper_edu.errors import ConfigError

    parser = argparse.ArgumentParser(description=__doc__.split("\n", 1)[0])
    parser.add_argument("cell", help="a cell's run folder, e.g. results/reproduction/cells/Pendulum-v1/dnper/seed0")
    args = parser.parse_args()
    if not (Path(args.cell) / "config.json").is_file():
        parser.error(f"{args.cell} is not a run folder (it has no config.json)")
    try:
        sys.exit(main(args.cell))
    except ConfigError as error:
        parser.error(str(error))
