"""The pre-registered analysis of ``experiments/preregistration.md`` (written before the runs).

    python experiments/prereg_analysis.py runs/prereg [--out results/preregistered/analysis.json]

Reads the finished cells of ``dnper`` and ``dnper-uniform`` on LunarLanderContinuous-v3, seeds 5-14, and
prints the primary result (the mean evaluation return over the whole run, paired by seed: the mean
difference, its 95% t-interval, the two-sided paired t-test and the verdict of the pre-registered rule),
then the secondary numbers, which the decision does not use.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from dnper_edu.provenance import describe
from dnper_edu.runs import read_run, run_platform
from dnper_edu.study.metrics import (
    DOES_NOT_HOLD,
    HOLDS,
    mean_eval_return,
    paired_differences,
    paired_verdict,
    probability_of_improvement,
    t_interval,
)

ENV, ARMS, SEEDS = "LunarLanderContinuous-v3", ("dnper", "dnper-uniform"), range(5, 15)
WORDS = {HOLDS: "prioritisation pays off", DOES_NOT_HOLD: "prioritisation costs return",
         "cannot tell": "no difference shown"}


def per_seed(grid: Path, arm: str, measure) -> dict[int, float]:
    out = {}
    for seed in SEEDS:
        cell = grid / ENV / arm / f"seed{seed}"
        if (cell / "summary.json").exists():
            out[seed] = float(measure(read_run(cell)))
    return out


def analyse(grid: Path) -> dict:
    from scipy import stats

    measures = {
        "mean evaluation return (primary)": mean_eval_return,
        "final evaluation": lambda run: run.eval["mean_return"][-1],
        "mean of the last 3 evaluations": lambda run: np.mean(run.eval["mean_return"][-3:]),
    }
    result: dict = {"grid": str(grid), "measures": {}}
    for name, measure in measures.items():
        ours, theirs = per_seed(grid, ARMS[0], measure), per_seed(grid, ARMS[1], measure)
        seeds, d = paired_differences(ours, theirs)
        mean, low, high = t_interval(d)
        entry = {
            "seeds": seeds, "dnper": [ours[s] for s in seeds], "dnper-uniform": [theirs[s] for s in seeds],
            "differences": d.tolist(), "mean_difference": mean, "ci95": [low, high],
            "p_two_sided": float(stats.ttest_1samp(d, 0.0).pvalue) if d.size >= 2 else None,
            "dnper_higher_on": int((d > 0).sum()),
            "probability_of_improvement": probability_of_improvement([ours[s] for s in seeds],
                                                                     [theirs[s] for s in seeds]),
        }
        if name.endswith("(primary)"):
            entry["verdict"] = paired_verdict(d)
            entry["verdict_words"] = WORDS[entry["verdict"]]
        result["measures"][name] = entry
    result["platforms"] = {f"{arm}/seed{s}": describe(run_platform(grid / ENV / arm / f"seed{s}"))
                           for arm in ARMS for s in SEEDS if (grid / ENV / arm / f"seed{s}").exists()}
    return result


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("grid", type=Path)
    parser.add_argument("--out", type=Path, default=Path("results/preregistered/analysis.json"))
    args = parser.parse_args()
    result = analyse(args.grid)
    for name, m in result["measures"].items():
        n = len(m["seeds"])
        p = "-" if m["p_two_sided"] is None else f"{m['p_two_sided']:.3f}"
        print(f"{name}: {n} pairs, dnper minus dnper-uniform {m['mean_difference']:.1f} "
              f"[{m['ci95'][0]:.1f}, {m['ci95'][1]:.1f}], p {p}, dnper higher on {m['dnper_higher_on']} of {n}, "
              f"P(dnper > uniform) {m['probability_of_improvement']:.2f}"
              + (f": {m['verdict_words']}" if "verdict" in m else ""))
    for cell, platform in result["platforms"].items():
        print(f"  {cell}: {platform}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
