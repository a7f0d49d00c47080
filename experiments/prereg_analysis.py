"""The pre-registered analysis of ``experiments/preregistration.md`` (written before the runs).

    python experiments/prereg_analysis.py runs/prereg [--env Pendulum-v1] [--out results/preregistered/analysis.json]

It also writes the page's table and figure next to the JSON (``analysis.md`` and ``analysis.png``, shown by
docs/reproduction.md).

Reads the finished cells of ``dnper`` and ``dnper-uniform`` on LunarLanderContinuous-v3 (or ``--env``: Pendulum-v1
is ``experiments/preregistration_pendulum.md``, MountainCarContinuous-v0
``experiments/preregistration_mountaincar.md``), seeds 5-14, and
prints the primary result (the mean evaluation return over the whole run, paired by seed: the mean
difference, its 95% t-interval, the two-sided paired t-test and the verdict of the pre-registered rule),
then the secondary numbers, which the decision does not use.

A cell enters only if it finished with the plan's settings (arm, environment, seed, steps, evaluation
interval) and every one of its evaluations; the others are listed. Without ``--cells-missing-ok`` nothing is
analysed unless all 20 cells enter (the plan allows a partial analysis only for cells that cannot be finished).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from dnper_edu.envs import SOLVED_THRESHOLDS
from dnper_edu.provenance import describe
from dnper_edu.runs import Run, read_platforms, read_run, run_platform
from dnper_edu.study.metrics import (
    DOES_NOT_HOLD,
    HOLDS,
    mean_eval_return,
    paired_differences,
    paired_verdict,
    probability_of_improvement,
    t_interval,
    verdict_rates,
)

ENV, ARMS, SEEDS = "LunarLanderContinuous-v3", ("dnper", "dnper-uniform"), range(5, 15)
WORDS = {HOLDS: "prioritisation pays off", DOES_NOT_HOLD: "prioritisation costs return",
         "cannot tell": "no difference shown"}


ROOT = Path(__file__).resolve().parents[1]
#: what each plan assumed (experiments/preregistration*.md): the SD of the ten differences (seeds 0-4's), and the
#: rule's detection rate of each true effect it names at that SD (``verdict_rates``); the analysis gives the
#: rates again at the SD the differences really had
PLANS = {"LunarLanderContinuous-v3": {"sd_differences": 76.0, "detection": {"-110": 0.98, "-55": 0.53}},
         "Pendulum-v1": {"sd_differences": 14.1, "detection": {"+10": 0.51, "-10": 0.51}},
         # MountainCar's differences are not normal (a run solves or fails): its plan's rates come from a
         # model of runs (experiments/prereg_power_mountaincar.py), not from normal differences at an SD
         "MountainCarContinuous-v0": {"sd_differences": 82.0, "detection": {},
                                      "model": "experiments/prereg_power_mountaincar.py",
                                      "model_costs_return": {"prioritisation fails 30%, uniform 10%": 0.162,
                                                             "prioritisation fails 50%, uniform 10%": 0.503,
                                                             "neither fails, prioritisation 3 lower when solved":
                                                                 0.704}}}
REPLAY = {"dnper": "rank", "dnper-uniform": "uniform"}


def problem(run: Run | None, env: str, arm: str, seed: int) -> str | None:
    """Why a cell (``None``: not finished) cannot enter the analysis (not the plan's settings, an evaluation
    missing), or ``None``."""
    if run is None:
        return "not finished"
    budget = json.loads((ROOT / "experiments" / "budgets.json").read_text())[env]
    c = run.config
    planned = {"algo": "dnper", "env_id": env, "seed": seed, "replay": REPLAY[arm],
               "total_steps": budget["total_steps"], "eval_every": budget["eval_every"]}
    if "noise_sigma" in budget:
        planned["noise_sigma"] = budget["noise_sigma"]
    for key, value in planned.items():
        if getattr(c, key) != value:
            return f"{key} is {getattr(c, key)!r}, the plan's is {value!r}"
    returns = run.eval["mean_return"]
    if returns.size != c.total_steps // c.eval_every or not np.isfinite(returns).all():
        return f"{returns.size} evaluations (finite: {int(np.isfinite(returns).sum())}), the plan's are " \
               f"{c.total_steps // c.eval_every}"
    return None


def read_cells(grid: Path, env: str = ENV) -> tuple[dict[str, dict[int, Run]], dict[str, str]]:
    """Every cell of the plan, read once: the runs that can enter the analysis, by arm and seed, and the
    others with why they cannot."""
    runs: dict[str, dict[int, Run]] = {arm: {} for arm in ARMS}
    left_out = {}
    for arm in ARMS:
        for seed in SEEDS:
            cell = grid / env / arm / f"seed{seed}"
            run = read_run(cell) if (cell / "summary.json").exists() else None
            why = problem(run, env, arm, seed)
            if why:
                left_out[f"{arm}/seed{seed}"] = why
            else:
                runs[arm][seed] = run
    return runs, left_out


def lowest_evaluation(runs: dict[int, Run]) -> dict:
    """An arm's lowest single evaluation (descriptive: one diverged evaluation moves a run's mean over the run
    by a thirtieth of its size, and the figure draws it below its axis)."""
    seed, i = min(((seed, int(np.argmin(run.eval["mean_return"]))) for seed, run in runs.items()),
                  key=lambda si: runs[si[0]].eval["mean_return"][si[1]])
    return {"seed": seed, "step": int(runs[seed].eval["step"][i]), "return": float(runs[seed].eval["mean_return"][i])}


def analyse(grid: Path, env: str = ENV) -> dict:
    from scipy import stats

    measures = {
        "mean evaluation return (primary)": mean_eval_return,
        "final evaluation": lambda run: run.eval["mean_return"][-1],
        "mean of the last 3 evaluations": lambda run: np.mean(run.eval["mean_return"][-3:]),
    }
    runs, left_out = read_cells(grid, env)
    result: dict = {"grid": str(grid), "env": env, "left_out": left_out, "measures": {}}
    for name, measure in measures.items():
        ours, theirs = ({seed: float(measure(run)) for seed, run in runs[arm].items()} for arm in ARMS)
        seeds, d = paired_differences(ours, theirs)
        mean, low, high = t_interval(d)
        entry = {
            "seeds": seeds, "dnper": [ours[s] for s in seeds], "dnper-uniform": [theirs[s] for s in seeds],
            "differences": d.tolist(), "mean_difference": mean, "ci95": [low, high],
            "p_two_sided": float(stats.ttest_1samp(d, 0.0).pvalue) if d.size >= 2 else None,
            "dnper_higher_on": int((d > 0).sum()), "uniform_higher_on": int((d < 0).sum()),
            "ties": int((d == 0).sum()),
            "probability_of_improvement": probability_of_improvement([ours[s] for s in seeds],
                                                                     [theirs[s] for s in seeds]),
        }
        entry["sd_differences"] = float(d.std(ddof=1)) if d.size >= 2 else None
        entry["half_width"] = (high - low) / 2
        if name.endswith("(primary)"):
            entry["verdict"] = paired_verdict(d)
            entry["verdict_words"] = WORDS[entry["verdict"]]
            if entry["sd_differences"]:  # how often the rule would have seen the plan's effects, at this spread
                entry["detection_at_this_sd"] = {
                    effect: verdict_rates(d.size, float(effect), None, sd=entry["sd_differences"])[
                        HOLDS if float(effect) > 0 else DOES_NOT_HOLD]
                    for effect in PLANS.get(env, {}).get("detection", {})}
            if env in PLANS:
                entry["plan"] = PLANS[env]
        result["measures"][name] = entry
    result["lowest_evaluation"] = {arm: lowest_evaluation(runs[arm]) for arm in ARMS if runs[arm]}
    threshold = SOLVED_THRESHOLDS.get(env)  # descriptive: the runs whose final evaluation reaches it
    result["solved_at_end"] = {arm: int(sum(run.eval["mean_return"][-1] >= threshold for run in runs[arm].values()))
                               for arm in ARMS} if threshold is not None else None
    cells = [grid / env / arm / f"seed{s}" for arm in ARMS for s in SEEDS if (grid / env / arm / f"seed{s}").exists()]
    result["platforms"] = {f"{c.parent.name}/{c.name}": describe(run_platform(c)) for c in cells}
    commits: dict[str, int] = {}
    for cell in cells:
        for session in read_platforms(cell):
            commits[session["commit"]] = commits.get(session["commit"], 0) + 1
    result["sessions_by_commit"] = commits
    return result


def signed(x: float) -> str:
    return f"{x:+.1f}"


def markdown(result: dict) -> str:
    """The page's view of the result: the primary measure seed by seed, then every measure's summary."""
    primary = result["measures"]["mean evaluation return (primary)"]
    lines = ["| seed | DNPER-DDPG | DNPER-DDPG, uniform replay | difference |", "|---|---|---|---|"]
    for seed, ours, theirs, d in zip(primary["seeds"], primary["dnper"], primary["dnper-uniform"],
                                     primary["differences"], strict=True):
        lines.append(f"| {seed} | {ours:.1f} | {theirs:.1f} | {signed(d)} |")
    lines += ["", "| measure (DNPER-DDPG minus uniform replay) | pairs | mean difference [95% t-interval] | "
              "paired p | higher on: DNPER-DDPG / uniform (ties) | P(DNPER-DDPG > uniform), any run against any run "
              "(unpaired) |",
              "|---|---|---|---|---|---|"]
    for name, m in result["measures"].items():
        p = "-" if m["p_two_sided"] is None else f"{m['p_two_sided']:.3f}"
        n = len(m["seeds"])
        lines.append(f"| {name} | {n} | {signed(m['mean_difference'])} [{signed(m['ci95'][0])}, "
                     f"{signed(m['ci95'][1])}] | {p} | "
                     f"{m['dnper_higher_on']} / {m['uniform_higher_on']} ({m['ties']}) | "
                     f"{m['probability_of_improvement']:.2f} |")
    platforms = sorted(set(result["platforms"].values()))
    sessions = ", ".join(f"`{c}` ({k} session{'s' if k != 1 else ''})"
                         for c, k in sorted(result["sessions_by_commit"].items()))
    if result["left_out"]:
        lines += ["", "Left out: " + "; ".join(f"{cell} ({why})" for cell, why in result["left_out"].items()) + "."]
    if result.get("solved_at_end"):
        solved = result["solved_at_end"]
        lines += ["", f"Final evaluation at or above the threshold ({SOLVED_THRESHOLDS[result['env']]:g}): DNPER-DDPG "
                      f"{solved['dnper']} of {len(primary['seeds'])} runs, uniform replay {solved['dnper-uniform']} of "
                      f"{len(primary['seeds'])} (descriptive)."]
    lines += ["", f"Verdict of the pre-registered rule: **{primary['verdict_words']}**.", "",
              f"Platform of every cell: {'; '.join(platforms)}. Sessions recorded in the cells' `platform.json`, by "
              f"the commit their process recorded when it started (a resumed session is recorded when its "
              f"platform or commit differs from the one before): {sessions}."]
    return "\n".join(lines) + "\n"


def figure(grid: Path, result: dict, path: Path) -> None:
    """Left: every run's evaluation curve, the arm's mean thick. Right: the primary measure seed by seed,
    each seed's pair joined by a line, so that the pairing the test uses is what the eye sees."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    primary = result["measures"]["mean evaluation return (primary)"]
    fig, (curves, pairs) = plt.subplots(1, 2, figsize=(11, 4.2), gridspec_kw={"width_ratios": [2, 1]})
    evals = {arm: [read_run(grid / result["env"] / arm / f"seed{s}").eval for s in primary["seeds"]] for arm in ARMS}
    for arm, color in zip(ARMS, ("C0", "C1"), strict=True):
        runs = evals[arm]
        for run in runs:
            curves.plot(run["step"], run["mean_return"], color=color, lw=0.6, alpha=0.35)
        steps = runs[0]["step"]
        curves.plot(steps, np.mean([r["mean_return"] for r in runs], axis=0), color=color, lw=2.2,
                    label=f"{arm}: mean of {len(runs)} seeds")
    # an evaluation more than the whole range below the others (a lander that spins: LunarLander's shaping term
    # does not wrap its angle) would squash every curve into a line: it is drawn on the axis and labelled
    values = np.concatenate([run["mean_return"] for runs in evals.values() for run in runs])
    low_q = float(np.quantile(values, 0.01))
    bottom = low_q - (values.max() - low_q)
    if values.min() < bottom:
        curves.set_ylim(bottom, values.max() + 0.05 * (values.max() - bottom))
        for arm, low in result["lowest_evaluation"].items():
            if low["return"] < bottom:
                curves.annotate(f"{arm} seed {low['seed']}, step {low['step']}: {low['return']:.1f}, below the axis\n"
                                f"(the dip of the {arm} mean there is this one evaluation)",
                                (low["step"], bottom), xytext=(-8, 14), textcoords="offset points", ha="right",
                                fontsize=8, arrowprops={"arrowstyle": "->", "lw": 0.8})
    threshold = SOLVED_THRESHOLDS.get(result["env"])
    if threshold is not None:
        curves.axhline(threshold, color="gray", ls=":", lw=1, label=f"threshold {threshold:g}")
    curves.set_xlabel("environment step")
    curves.set_ylabel("evaluation return (10 episodes)")
    curves.set_title(f"{result['env']}: every seed's evaluations (thin) and the mean (thick)", fontsize=10)
    curves.legend(loc="upper left" if values.min() < bottom else "lower right", fontsize=8)  # (clear of the label)
    # each pair in the colour of the arm that is higher (the curves' colours), dnper's dashed too (not colour
    # alone); the seeds the eye looks for are named: the largest difference (and any within 10% of it), and those
    # where the arm higher on fewer seeds is higher (none when both are higher equally often)
    d = np.array(primary["differences"])
    fewer = (d > 0) if (d > 0).sum() < (d < 0).sum() else (d < 0) if (d < 0).sum() < (d > 0).sum() else d != d
    largest = np.flatnonzero(np.abs(d) >= 0.9 * np.abs(d).max())
    named = {int(i) for i in largest} | {int(i) for i in np.flatnonzero(fewer)}
    for ours, theirs in zip(primary["dnper"], primary["dnper-uniform"], strict=True):
        pairs.plot([0, 1], [ours, theirs], "--o" if ours > theirs else "-o", color="C0" if ours > theirs else "C1",
                   ms=4, lw=1)
    # named seeds whose dnper points nearly coincide share one label (two labels would print over each other)
    ys = np.array(primary["dnper"])
    close = 0.04 * (ys.max() - ys.min() or 1.0)
    groups: list[list[int]] = []
    for i in sorted(named, key=lambda i: ys[i]):
        if groups and ys[i] - ys[groups[-1][-1]] < close:
            groups[-1].append(i)
        else:
            groups.append([i])
    for group in groups:
        seeds = sorted(primary["seeds"][i] for i in group)
        text = f"seed {seeds[0]}" if len(seeds) == 1 else "seeds " + ", ".join(map(str, seeds))
        pairs.annotate(text, (0, float(np.mean(ys[group]))), xytext=(-6, 0), textcoords="offset points", ha="right",
                       va="center", fontsize=7)
    pairs.plot([], [], "--o", color="C0", ms=4, lw=1, label="dnper higher")
    pairs.plot([], [], "-o", color="C1", ms=4, lw=1, label="uniform higher")
    pairs.legend(loc="best", fontsize=8)
    pairs.set_xticks([0, 1], list(ARMS))
    pairs.set_xlim(-0.8 if any(len(g) > 2 for g in groups) else -0.45, 1.3)  # (room for a three-seed label)
    pairs.set_ylabel("mean evaluation return over the run")
    low, high = primary["ci95"]
    pairs.set_title(f"paired by seed: difference {primary['mean_difference']:+.1f} [{low:+.1f}, {high:+.1f}]",
                    fontsize=10)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("grid", type=Path)
    parser.add_argument("--env", default=ENV, help=f"the experiment's environment (default {ENV})")
    parser.add_argument("--out", type=Path, help="default: results/preregistered/analysis.json, or "
                        "analysis_ENV.json for another environment")
    parser.add_argument("--cells-missing-ok", action="store_true",
                        help="analyse the pairs there are when some cell cannot be finished (the plan's exception); "
                             "without it every one of the 20 cells must be in, as the plan says")
    args = parser.parse_args()
    args.out = args.out or ROOT / "results" / "preregistered" / (
        "analysis.json" if args.env == ENV else f"analysis_{args.env}.json")
    _, left_out = read_cells(args.grid, args.env)
    for cell, why in left_out.items():
        print(f"left out: {args.env}/{cell}: {why}", file=sys.stderr)
    if left_out and not args.cells_missing_ok:
        print(f"{len(left_out)} of {2 * len(SEEDS)} cells cannot enter the analysis: nothing analysed (the plan "
              "allows a partial analysis only for cells that cannot be finished: --cells-missing-ok)", file=sys.stderr)
        return 1
    result = analyse(args.grid, args.env)
    if len(result["measures"]["mean evaluation return (primary)"]["seeds"]) < 2:
        print("fewer than 2 pairs: nothing to analyse", file=sys.stderr)
        return 1
    for name, m in result["measures"].items():
        n = len(m["seeds"])
        p = "-" if m["p_two_sided"] is None else f"{m['p_two_sided']:.3f}"
        print(f"{name}: {n} pairs, dnper minus dnper-uniform {m['mean_difference']:.1f} "
              f"[{m['ci95'][0]:.1f}, {m['ci95'][1]:.1f}], p {p}, dnper higher on {m['dnper_higher_on']} of {n} "
              f"(uniform on {m['uniform_higher_on']}, ties {m['ties']}), "
              f"P(dnper > uniform) {m['probability_of_improvement']:.2f}"
              + (f": {m['verdict_words']}" if "verdict" in m else ""))
    for cell, platform in result["platforms"].items():
        print(f"  {cell}: {platform}")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    args.out.with_suffix(".md").write_text(markdown(result))
    figure(args.grid, result, args.out.with_suffix(".png"))
    return 0


if __name__ == "__main__":
    sys.exit(main())
