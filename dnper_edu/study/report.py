r"""``dnper-edu report GRID_DIR``: the paper's Tables IV to IX, ours beside theirs, the paired comparisons
and their verdicts, and Figure 6.

Writes ``GRID_DIR/report/`` with ``report.md``, ``tables_ENV.md`` (one environment's tables, for the docs to
include), ``summary.md`` (the verdicts in a few lines), ``results.json`` (every number), and the figures
(``figure6_ENV.png``: mean training curves over seeds with 95% bands; ``final_returns_ENV.png``).

Every algorithm at one seed shares that seed's initial-weight stream and evaluation start states, so the
comparisons are paired by seed (`dnper_edu.study.metrics.paired_verdict`): *holds* when the 95% t-interval
of the per-seed differences lies above 0, *does not hold* when it lies below the paper's claimed effect
(the data exclude the claim), *cannot tell* otherwise, with an estimate of the seeds needed. The per-run
numbers are computed afresh from each finished cell's logs (`dnper_edu.study.metrics.run_metrics`).
"""

from __future__ import annotations

import json
import math
import re
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from ..envs import SOLVED_THRESHOLDS
from ..errors import CheckpointError
from ..provenance import describe, differences
from ..runs import read_platforms, read_run
from .metrics import (
    CANNOT_TELL,
    CONVERGENCE_TOLERANCE,
    CONVERGENCE_WINDOW,
    DOES_NOT_HOLD,
    HOLDS,
    convergence_episode,
    overlap_rates,
    overlap_verdict,
    paired_differences,
    paired_seeds_needed,
    paired_verdict,
    probability_of_improvement,
    run_metrics,
    summarize,
    t_interval,
    verdict_rates,
)
from .paper import ERRATA, PAPER, PAPER_BUDGETS, TABLE_NUMBERS, decrease_rate, value_added

BASELINES = ["ddpg", "per-ddpg", "td3", "ppo"]
ABLATIONS = ["dnper", "dnper-no-reward", "dnper-actor-q1", "dnper-uniform"]
ENV_ORDER = ["Pendulum-v1", "MountainCarContinuous-v0", "LunarLanderContinuous-v3"]


def collect(grid_dir: str | Path) -> dict[str, dict[str, list[dict[str, Any]]]]:
    """env -> variant -> per-seed metrics of the finished cells (a ``summary.json`` marks one), sorted by seed,
    computed afresh from each cell's logs."""
    grid = Path(grid_dir)
    found: dict[str, dict[str, list[dict[str, Any]]]] = defaultdict(lambda: defaultdict(list))
    for summary in sorted(grid.glob("*/*/seed*/summary.json")):
        stored = json.loads(summary.read_text())
        run = read_run(summary.parent)
        data = {**run_metrics(run), "variant": stored["variant"], "path": str(summary.parent),
                "returns": run.episodes.get("return", np.zeros(0)).tolist()}
        found[data["env_id"]][data["variant"]].append(data)
    if not found:
        raise CheckpointError(f"{grid} holds no finished cells (no */*/seed*/summary.json)")
    for variants in found.values():
        for runs in variants.values():
            runs.sort(key=lambda r: r["seed"])
    return found


def number(x: Any, digits: int = 0) -> str:
    """One number format everywhere: fixed digits, ``-`` for missing, and no ``-0.0``."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    text = f"{x:.{digits}f}"
    return text[1:] if text.startswith("-") and float(text) == 0 else text


def _ci(summary: dict[str, Any], digits: int = 0) -> str:
    """``mean [low, high]`` on one line (the docs keep ``.ci`` from wrapping); ``-`` if none; with fewer than 3
    values the bracket is their range, marked ‡."""
    if summary["mean"] is None or math.isnan(summary["mean"]):
        return "-"
    mark = "‡" if summary.get("range_only") and summary["n"] > 1 else ""
    return (f'<span class="ci">{number(summary["mean"], digits)} [{number(summary["ci_low"], digits)}, '
            f'{number(summary["ci_high"], digits)}]{mark}</span>')


def _avg(values: list[Any]) -> float | None:
    present = [v for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))]
    return float(np.mean(present)) if present else None


def _per_seed(runs: list[dict], key: str, digits: int = 0) -> str:
    """Per-seed values, ``n.r.`` where a run has none."""
    def one(r: dict) -> str:
        if r[key] is None:
            return "n.r."
        return number(r[key], digits)

    return " / ".join(one(r) for r in runs)


def paper_table(env_id: str, kind: str, variants: dict[str, list[dict]]) -> tuple[str, list[dict]]:
    """One of Tables IV-IX: ``kind`` is ``"convergence"`` (episodes) or ``"reward"``. One row per
    algorithm, ours beside the paper's; a baseline's row also compares DNPER-DDPG with it."""
    key = "convergence_episode" if kind == "convergence" else "final_return"
    table_no = TABLE_NUMBERS[(env_id, kind)]
    what = "Convergence time (episodes)" if kind == "convergence" else "Cumulative reward (final evaluation)"
    compare = "decrease rate %" if kind == "convergence" else "value added"
    header = ["algorithm", "per seed (ours)", "mean (ours)", "paper: mean", f"DNPER-DDPG vs it: {compare}, ours",
              "paper"]
    lines = [f"**Table {table_no}: {what}, {env_id}**", "", "| " + " | ".join(header) + " |",
             "|" + "---|" * len(header)]
    dnper = variants.get("dnper", [])
    digits = 1 if kind == "reward" else 0
    fn = decrease_rate if kind == "convergence" else value_added
    rows, paper_dnper, body, errata = [], [], [], []
    ours_d = _avg([r[key] for r in dnper])
    for base in BASELINES:
        if base not in variants or not dnper:
            continue
        ours_b = _avg([r[key] for r in variants[base]])
        paper = PAPER.get(env_id, {}).get(kind, {}).get(base)
        missing = ours_b is None or ours_d is None or (kind == "convergence" and ours_b == 0)
        ours_cmp = None if missing else fn(ours_b, ours_d)
        p_base = p_dnper = p_cmp = None
        if paper:
            p_base, p_dnper, p_cmp = float(np.mean(paper[0])), float(np.mean(paper[1])), paper[2]
            paper_dnper.append(number(p_dnper, digits))
        body.append(f"| {base} | {_per_seed(variants[base], key, digits)} | {number(ours_b, digits)} | "
                    f"{number(p_base, digits)} | {number(ours_cmp, 1)} | {number(p_cmp, 1)} |")
        rows.append({"baseline": base, "ours_baseline": ours_b, "ours_dnper": ours_d, compare: ours_cmp,
                     "paper_baseline": p_base, "paper_dnper": p_dnper, f"paper_{compare}": p_cmp})
        erratum = ERRATA.get((env_id, kind, base))
        if erratum:
            errata.append(f"Erratum ({base}): {erratum}")
    if dnper:
        per_comparison = " / ".join(paper_dnper) if paper_dnper else "-"
        lines.append(f"| **dnper** | {_per_seed(dnper, key, digits)} | {number(ours_d, digits)} | "
                     f"{per_comparison} | | |")
    lines += body
    lines.append("")
    if paper_dnper:
        lines.append("The paper ran DNPER-DDPG separately for each comparison: its row gives those averages "
                     f"in the order of the rows below it; we use the same {len(dnper)} runs for every comparison.")
    lines += [*errata, ""]
    lines.append("n.r.: never converged to a solved run by the definition above within the budget (a curve that "
                 "settles below the solved threshold, a stable failure, does not count); the means cover the runs "
                 "that converged. This count moves with its window and tolerance (see the sensitivity table), so "
                 "the verdicts judge the mean evaluation return and the first step at the threshold instead."
                 if kind == "convergence" else "Final deterministic evaluation, 10 episodes without exploration noise.")
    return "\n".join(lines) + "\n", rows


def stats_table(env_id: str, variants: dict[str, list[dict]], order: list[str]) -> tuple[str, dict]:
    header = ["algorithm", "seeds", "final return [95% CI]", "IQM", "mean eval return [95% CI]", "solved",
              "first step at threshold [95% CI]", "episodes ended before the time limit"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out = {}
    for variant in order:
        runs = variants.get(variant)
        if not runs:
            continue
        final = summarize([r["final_return"] for r in runs])
        auc = summarize([r["mean_eval_return"] for r in runs])
        thr = summarize([r["threshold_step"] for r in runs])
        ended = float(np.mean([r["terminated_share"] for r in runs]))
        out[variant] = {"final_return": final, "mean_eval_return": auc, "threshold_step": thr,
                        "terminated_share": ended}
        lines.append(f"| {variant} | {len(runs)} | {_ci(final, 1)} | {number(final['iqm'], 1)} | {_ci(auc, 1)} "
                     f"| {thr['n']}/{len(runs)} | {_ci(thr)} | {number(100 * ended, 1)}% |")
    lines.append("")
    lines.append("Intervals: the mean's 95% t-interval over seeds; ‡ marks a range of fewer than 3 values, not an "
                 "interval. Mean eval return: the mean of a run's evaluations over the whole run. Episodes ended "
                 "before the time limit: on MountainCar the car reached the goal, on LunarLander it landed or "
                 "crashed; Pendulum's never end early.")
    return "\n".join(lines) + "\n", out


#: (label, per-run key, claim kind, budget key of a run that never got there, higher is better)
MEASURES = [
    ("final return", "final_return", "reward", None, True),
    ("mean eval return", "mean_eval_return", None, None, True),
    ("first step at threshold", "threshold_step", "convergence", "total_steps", False),
]


def claimed_effect(env_id: str, base: str, kind: str | None) -> float | None:
    r"""The paper's claimed improvement over ``base`` in the units of the paired differences: its value added
    for the final return; for the time to the threshold, its decrease rate as a log ratio,
    $\log(T_{base}/T_{dnper}) = -\log(1 - \text{rate})$; ``None`` where the paper makes no claim."""
    paper = PAPER.get(env_id, {}).get(kind or "", {}).get(base)
    if paper is None:
        return None
    if kind == "reward":
        return float(paper[2])
    return -math.log(1 - paper[2] / 100)


def scores(runs: list[dict], key: str, budget: str | None, higher: bool) -> dict[int, float]:
    r"""Each run's value on a larger-is-better scale: the value itself, or for a time to the threshold minus
    its log, $-\log T$ (a run that never got there counted at its budget)."""
    out = {}
    for r in runs:
        v = r[key]
        if v is None and budget is not None:
            v = r[budget]
        if v is None or (isinstance(v, float) and math.isnan(v)):
            continue
        out[r["seed"]] = float(v) if higher else -math.log(max(float(v), 1.0))
    return out


def improvements(ours: list[dict], theirs: list[dict], key: str, budget: str | None, higher: bool
                 ) -> tuple[list[int], np.ndarray]:
    r"""Per-seed improvements of ours over theirs (larger is better): differences of returns, or for a time to
    the threshold the log ratio $\log(T_{theirs}/T_{ours})$."""
    return paired_differences(scores(ours, key, budget, higher), scores(theirs, key, budget, higher))


def comparison(env_id: str, ours: list[dict], base: str, theirs: list[dict]) -> dict[str, Any]:
    """DNPER-DDPG (``ours``) against one variant: each measure's paired differences and verdict."""
    row: dict[str, Any] = {"baseline": base}
    for _label, key, kind, budget, higher in MEASURES:
        seeds, d = improvements(ours, theirs, key, budget, higher)
        claim = claimed_effect(env_id, base, kind)
        mean, low, high = t_interval(d)
        verdict = paired_verdict(d, claim)
        row[key] = {
            "seeds": seeds, "differences": d.tolist(), "mean": mean, "ci_low": low, "ci_high": high,
            "claimed": claim, "verdict": verdict,
            "smaller_than_claimed": verdict == HOLDS and claim is not None and high < claim,
            "seeds_needed": paired_seeds_needed(d, claim) if verdict == CANNOT_TELL else None,
            "probability_of_improvement": probability_of_improvement(
                list(scores(ours, key, budget, higher).values()), list(scores(theirs, key, budget, higher).values())),
        }
    return row


def _comparison_cell(c: dict[str, Any], log: bool, digits: int) -> str:
    if not c["seeds"]:
        return "-"
    if log:  # show the ratio T_theirs / T_ours
        shown = (f"x{math.exp(c['mean']):.2f} [{math.exp(c['ci_low']):.2f}, {math.exp(c['ci_high']):.2f}]"
                 if not math.isnan(c["ci_low"]) else f"x{math.exp(c['mean']):.2f}")
    else:
        shown = (f"{c['mean']:+.{digits}f} [{c['ci_low']:+.{digits}f}, {c['ci_high']:+.{digits}f}]"
                 if not math.isnan(c["ci_low"]) else f"{c['mean']:+.{digits}f}")
    verdict = f"**{c['verdict']}**"
    if c["smaller_than_claimed"]:
        verdict += ", smaller than claimed"
    if c["verdict"] == CANNOT_TELL:
        n = c["seeds_needed"]
        verdict += f" (~{n} seeds)" if n else " (> 1000 seeds, or no difference)"
    claim = ""
    if c["claimed"] is not None:
        claim = f"x{math.exp(c['claimed']):.2f}" if log else f"{c['claimed']:+.{digits}f}"
        claim = f"; paper {claim}"
    p = "" if c["probability_of_improvement"] is None else f"; P(X>Y) {c['probability_of_improvement']:.2f}"
    return f'<span class="ci">{shown}</span>{claim}{p}: {verdict}'


def comparison_table(env_id: str, variants: dict[str, list[dict]], against: list[str], title: str
                     ) -> tuple[str, list[dict]]:
    """DNPER-DDPG against each of ``against``, paired by seed, every measure with its verdict."""
    dnper = variants.get("dnper", [])
    header = ["DNPER-DDPG against", *[m[0] for m in MEASURES]]
    lines = [f"**{title}**", "", "| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    rows = []
    for base in against:
        if base not in variants or not dnper or base == "dnper":
            continue
        row = comparison(env_id, dnper, base, variants[base])
        rows.append(row)
        cells = [_comparison_cell(row[key], not higher, 1) for _, key, _, _, higher in MEASURES]
        lines.append(f"| {base} | " + " | ".join(cells) + " |")
    lines += ["", "Each cell: DNPER-DDPG's mean improvement over the seeds both have, with its 95% t-interval "
              "(for the first step at the threshold the ratio of their times, x1.25 meaning DNPER-DDPG 25% "
              "faster; a run that never got there counts at its budget), the paper's claimed improvement, "
              "rliable's probability that a run of DNPER-DDPG beats one of the other, and the verdict.", ""]
    return "\n".join(lines) + "\n", rows


def sensitivity_table(env_id: str, variants: dict[str, list[dict]]) -> str:
    """How the verdicts on the stable-convergence episode (the paper's "convergence time", defined by a window
    and a tolerance) move with those two constants."""
    dnper = variants.get("dnper", [])
    settings = [(w, t) for w in (5, 10, 20) for t in (0.05, 0.10, 0.20)]
    header = ["DNPER-DDPG against", *[f"window {w}, tol. {t:g}" for w, t in settings]]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    threshold = SOLVED_THRESHOLDS.get(env_id)

    def episodes(runs: list[dict], w: int, t: float) -> list[dict]:
        out = []
        for r in runs:
            solved = threshold is None or (r["final_return"] == r["final_return"] and r["final_return"] >= threshold)
            out.append({**r, "conv": convergence_episode(r["returns"], w, t, solved)})
        return out

    for base in BASELINES:
        if base not in variants or not dnper:
            continue
        cells = []
        for w, t in settings:
            _, d = improvements(episodes(dnper, w, t), episodes(variants[base], w, t), "conv", "episodes", False)
            claim = claimed_effect(env_id, base, "convergence")
            cells.append(paired_verdict(d, claim))
        lines.append(f"| {base} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def rule_rates_table() -> str:
    """The paired rule's verdicts for 5 and 10 seeds when the true improvement is 0, the claimed one, or half
    of it (normal differences, the claim at 1 and at 2 standard deviations of the differences)."""
    header = ["seeds", "claim (in SDs of the differences)", "true improvement", "holds", "does not hold",
              "cannot tell"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for n in (5, 10):
        for claim in (1.0, 2.0):
            for effect, name in ((0.0, "none"), (claim / 2, "half the claim"), (claim, "the claim")):
                r = verdict_rates(n, effect, claim, trials=20_000)
                lines.append(f"| {n} | {claim:g} | {name} | {100 * r[HOLDS]:.1f}% | {100 * r[DOES_NOT_HOLD]:.1f}% "
                             f"| {100 * r[CANNOT_TELL]:.1f}% |")
    return "\n".join(lines) + "\n"


OLD_CLAIMS = [  # the claims the old rule judged: (label, per-run key, budget key, higher is better)
    ("first to the threshold", "threshold_step", "steps", False),
    ("stable convergence", "convergence_episode", "episodes", False),
    ("final return", "final_return", None, True),
]


def rule_change_table(found: dict[str, dict[str, list[dict]]]) -> str:
    """The old, unpaired rule's verdicts beside the paired rule's, for the claims it judged (the stable
    convergence by the paired rule too, at the default window and tolerance)."""
    header = ["environment", "DNPER-DDPG against", *[f"{c[0]}: old rule -> paired" for c in OLD_CLAIMS]]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for env_id in [e for e in ENV_ORDER if e in found]:
        variants = found[env_id]
        dnper = variants.get("dnper", [])
        for base in BASELINES:
            if base not in variants or not dnper:
                continue
            cells = []
            for _, key, budget, higher in OLD_CLAIMS:
                ours, theirs = [r[key] for r in dnper], [r[key] for r in variants[base]]
                censor = None if budget is None else [r[budget] for r in dnper + variants[base]]
                old = overlap_verdict(ours, theirs, higher, censor)
                kind = "reward" if key == "final_return" else "convergence"
                _, d = improvements(dnper, variants[base], key, budget, higher)
                new = paired_verdict(d, claimed_effect(env_id, base, kind))
                cells.append(old if old == new else f"{old} -> **{new}**")
            lines.append(f"| {env_id} | {base} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


def summary_lines(env_id: str, rows: list[dict]) -> list[str]:
    """One line per measure: against which baselines the claim holds, does not hold, or cannot be told."""
    out = []
    for label, key, _, _, _ in MEASURES:
        by: dict[str, list[str]] = defaultdict(list)
        for row in rows:
            verdict = row[key]["verdict"]
            by[verdict + (" (smaller than the paper's)" if row[key]["smaller_than_claimed"] else "")].append(
                row["baseline"])
        parts = [f"*{v}* against {', '.join(bases)}" for v, bases in by.items()]
        out.append(f"- {env_id}, {label}: " + "; ".join(parts) + ".")
    return out


def figure6(env_id: str, variants: dict[str, list[dict]], out: Path, order: list[str]) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .plots import mean_curves, moving_average

    fig, axes = plt.subplots(1, 2, figsize=(11, 4), layout="constrained")
    train: dict[str, list] = {}
    evals: dict[str, list] = {}
    for variant in order:
        for r in variants.get(variant, []):
            run = read_run(r["path"])
            train.setdefault(variant, []).append((run.episodes["step"], moving_average(run.episodes["return"], 10)))
            evals.setdefault(variant, []).append((run.eval["step"], run.eval["mean_return"]))
    mean_curves(train, ax=axes[0])
    axes[0].set_title("training return, moving average of 10 episodes", fontsize=10)
    mean_curves(evals, ax=axes[1])
    axes[1].set_title("evaluation return, 10 episodes without noise", fontsize=10)
    fig.suptitle(f"{env_id}: mean over seeds, 95% band")
    path = out / f"figure6_{env_id}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def final_returns_figure(env_id: str, variants: dict[str, list[dict]], out: Path, order: list[str]) -> Path:
    """Each seed's final return as a point, per algorithm, with the mean and its 95% interval.

    A run far off from all the others (`dnper_edu.study.plots.split_far_outliers`, such as one
    diverged seed) would squash every other point into a strip: the axis is then cut at the others,
    and the run's value (and a mean pulled off the axis by it) is written at the edge.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from .plots import split_far_outliers

    fig, ax = plt.subplots(figsize=(8, 3.6), layout="constrained")
    present = [v for v in order if variants.get(v)]
    kept, far = split_far_outliers([r["final_return"] for v in present for r in variants[v]])
    span = kept[-1] - kept[0]
    low, high = kept[0] - 0.12 * span, kept[-1] + 0.12 * span

    def at_edge(x: float, value: float, text: str, right: bool) -> None:  # a value beyond the cut axis
        edge, marker, va = (low, "v", "bottom") if value < low else (high, "^", "top")
        ax.plot(x, edge, marker, color="k", ms=7, clip_on=False)
        ax.annotate(text, (x, edge), xytext=(7 if right else -7, 0), textcoords="offset points", va=va,
                    ha="left" if right else "right", fontsize=8)

    for x, variant in enumerate(present):
        values = [r["final_return"] for r in variants[variant]]
        jitter = np.linspace(-0.12, 0.12, len(values))
        ax.plot(x + jitter, values, "o", ms=5, alpha=0.8)
        s = summarize(values)
        ax.errorbar(x + 0.3, s["mean"], yerr=[[s["mean"] - s["ci_low"]], [s["ci_high"] - s["mean"]]], fmt="k_",
                    capsize=4, ms=12)
        if far.size:
            for dx, value in zip(jitter, values, strict=True):
                if value in far:
                    at_edge(x + dx, value, f"{value:.1f}", right=False)
            if not low <= s["mean"] <= high:
                at_edge(x + 0.3, s["mean"], f"mean {s['mean']:.1f}", right=True)
    title = f"{env_id}: each seed's final return; mean and 95% interval (black)"
    if far.size:
        ax.set_ylim(low, high)
        runs = f"{far.size} run{'s' if far.size > 1 else ''}"
        title += f"\naxis cut: {runs} far below or above the rest, value at the edge"
    threshold = SOLVED_THRESHOLDS.get(env_id)
    if threshold is not None:
        ax.axhline(threshold, color="gray", ls=":", lw=1, label=f"threshold {threshold:g}")
        ax.legend(loc="best", fontsize=8)
    ax.set_xticks(range(len(present)), present, rotation=20)
    ax.set_ylabel("final return (10 episodes)")
    ax.set_title(title, fontsize=10)
    path = out / f"final_returns_{env_id}.png"
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def changes_table(previous: dict[str, Any], found: dict[str, dict[str, list[dict]]]) -> str:
    """Old against new, per environment and algorithm: mean final return and mean first step at the
    threshold (seeds that reached it), with how many seeds each mean is over."""
    header = ["environment", "algorithm", "final return: before", "now", "first step at threshold: before", "now"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    old: dict[tuple[str, str], list[dict]] = defaultdict(list)
    for name, cell in previous.get("cells", {}).items():
        env_id, variant, _ = name.split("/")
        old[(env_id, variant)].append(cell)
    def mean(cells: list[dict], key: str, digits: int) -> str:
        got = [c[key] for c in cells if c.get(key) is not None]
        return "-" if not got else f"{number(float(np.mean(got)), digits)} ({len(got)}/{len(cells)})"

    for env_id in [e for e in ENV_ORDER if e in found]:
        for variant in [v for v in ["dnper", *BASELINES, *ABLATIONS[1:]] if v in found[env_id]]:
            new, before = found[env_id][variant], old.get((env_id, variant), [])
            lines.append(f"| {env_id} | {variant} | {mean(before, 'final_return', 1)} | "
                         f"{mean(new, 'final_return', 1)} | {mean(before, 'threshold_step', 0)} | "
                         f"{mean(new, 'threshold_step', 0)} |")
    return "\n".join(lines) + "\n"


def platform_section(found: dict[str, dict[str, list[dict]]]) -> tuple[str, str | None]:
    """Which platforms the cells were trained on (their ``platform.json``), and a warning if more than one
    or if some cells have no record: their numbers can then differ by the platform as well as by the code."""
    groups: list[tuple[dict, list[str]]] = []
    unrecorded, mixed = [], []
    for env_id, variants in found.items():
        for variant, runs in variants.items():
            for r in runs:
                name = f"{env_id}/{variant}/seed{r['seed']}"
                sessions = read_platforms(r["path"])
                if not sessions:
                    unrecorded.append(name)
                    continue
                if any(differences(sessions[0], s) for s in sessions[1:]):
                    mixed.append(name)
                for record, names in groups:
                    if not differences(record, sessions[0]):
                        names.append(name)
                        break
                else:
                    groups.append((sessions[0], [name]))
    total = sum(len(names) for _, names in groups) + len(unrecorded)
    lines = ["## Platform", ""]
    for record, names in groups:
        lines.append(f"- {len(names)} of {total} cells: {describe(record)}")
    if unrecorded:
        lines.append(f"- {len(unrecorded)} of {total} cells: platform not recorded (trained before dnper-edu "
                     "recorded it)")
    warning = None
    if len(groups) + bool(unrecorded) > 1 or mixed:
        warning = (f"the cells come from {len(groups)} platform{'s' if len(groups) != 1 else ''}"
                   + (f" and {len(unrecorded)} have none recorded" if unrecorded else "")
                   + (f"; {len(mixed)} were resumed on another platform" if mixed else "")
                   + ": differences between algorithms mix code and platform")
        lines += ["", f"**Warning:** {warning}."]
    return "\n".join(lines) + "\n", warning


def algorithm_table(variant: str, envs: dict[str, Any], found: dict[str, dict[str, list[dict]]]) -> str:
    """One algorithm's results in every environment of the grid (for its page on the site)."""
    header = ["environment", "seeds", "final return [95% CI]", "mean eval return [95% CI]", "solved",
              "first step at threshold [95% CI]"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for env_id, env in envs.items():
        st = env["stats"].get(variant)
        if st is None:
            continue
        seeds = len(found[env_id][variant])
        thr = st["threshold_step"]
        lines.append(f"| {env_id} | {seeds} | {_ci(st['final_return'], 1)} | {_ci(st['mean_eval_return'], 1)} "
                     f"| {thr['n']}/{seeds} | {_ci(thr)} |")
    return "\n".join(lines) + "\n"


def command_lines(commands: list[dict[str, Any]]) -> list[str]:
    """The commands that made the grid, one line per distinct command (a resumed grid records a session per
    start): its text without ``--workers``, the code it ran and the budgets, with the number of sessions and
    the first and last start."""
    groups: dict[str, list[dict[str, Any]]] = {}
    for command in commands:
        text = re.sub(r" --workers \d+", "", command.get("command", "?"))
        key = json.dumps([text, command.get("commit"), command.get("budgets"), command.get("total_steps")])
        groups.setdefault(key, []).append(command)
    lines = []
    for key, sessions in groups.items():
        text, commit, budgets, total_steps = json.loads(key)
        first = sessions[0]
        made = f"dnper-edu {first['version']}" if first.get("version") else "dnper-edu"
        made += f" at commit `{commit}`" if commit else " (commit not known)"
        steps = "" if total_steps is None else f", --total-steps {total_steps}"
        starts = sorted(c.get("started", "?") for c in sessions)
        when = (f"started {starts[0]}" if len(sessions) == 1
                else f"{len(sessions)} sessions, {starts[0]} to {starts[-1]}")
        lines.append(f"- `{text}`, {made}, {when}; budgets `{json.dumps(budgets or {})}`{steps}")
    return lines


def write_report(grid_dir: str | Path, previous: str | Path | None = None) -> Path:
    """Write GRID_DIR/report/ and return the path of report.md. ``previous``: a ``previous.json`` of
    an earlier reproduction (`experiments/snapshot_previous.py`), for a table of what changed."""
    grid = Path(grid_dir)
    found = collect(grid)
    out = grid / "report"
    out.mkdir(exist_ok=True)
    settings = json.loads((grid / "grid.json").read_text()) if (grid / "grid.json").exists() else {}
    parts = ["# Reproduction report", ""]
    parts += ["## The commands that made these runs", "", *command_lines(settings.get("commands", []))]
    parts.append("")
    platform_md, platform_warning = platform_section(found)
    parts.append(platform_md)
    rule = "\n".join([
        "Runs of two algorithms at one seed share that seed's initial weights and evaluation start states: they "
        "are a pair. For each measure, DNPER-DDPG's per-seed improvements over the other algorithm get a 95% "
        "t-interval. The claim *holds* when the interval lies above 0, *does not hold* when it lies below the "
        "paper's claimed improvement (its value added for the final return, its decrease rate for the time to "
        "the threshold; where the paper makes no claim, below 0), and otherwise we *cannot tell*, with the "
        "seeds a paired t-test would need at the measured difference and spread. A *holds* whose interval also "
        "lies below the claimed size is marked *smaller than claimed*: better, but not by as much as the paper "
        "says. The rule is symmetric: with no true difference it says *holds* about 2.5% of the time, and with "
        "exactly the claimed difference *does not hold* at most 2.5% of the time. How often it says "
        "each verdict (simulated, normal differences):", "", rule_rates_table(),
        f"The stable-convergence episode (the paper's convergence time): the first episode from which the "
        f"{CONVERGENCE_WINDOW}-episode moving average of the training return never again falls more than "
        f"{int(CONVERGENCE_TOLERANCE * 100)}% of the curve's total rise below its final level, in a run that ends "
        "solved. Threshold: Pendulum-v1 -200, MountainCarContinuous-v0 90, LunarLanderContinuous-v3 200, on the "
        "deterministic evaluation. IQM: interquartile mean.", ""])
    (out / "rule.md").write_text(rule)  # for the docs to include
    parts += ["## How a verdict is decided", "", rule]
    results: dict[str, Any] = {"settings": settings, "platform_warning": platform_warning, "envs": {}}
    summary = ["**The paper's claims, judged by the paired rule** (DNPER-DDPG against DDPG, PER-DDPG, TD3, PPO):",
               ""]
    for env_id in sorted(found, key=lambda e: ENV_ORDER.index(e) if e in ENV_ORDER else 99):
        variants = found[env_id]
        order = [v for v in ["dnper", *BASELINES, *ABLATIONS[1:]] if v in variants]
        seeds = max(len(runs) for runs in variants.values())
        parts.append(f"## {env_id}\n")
        stats_md, stats = stats_table(env_id, variants, [v for v in order if v not in ABLATIONS[1:]])
        compare_md, rows = comparison_table(env_id, variants, BASELINES,
                                            f"Is DNPER-DDPG better? {env_id}, paired by seed")
        env_parts = [stats_md, compare_md]
        ablations = [v for v in ABLATIONS if v in variants]
        ablation_rows: list[dict] = []
        if len(ablations) > 1:
            abl_md, abl_stats = stats_table(env_id, variants, ablations)
            abl_compare, ablation_rows = comparison_table(env_id, variants, ablations[1:],
                                                          "DNPER-DDPG against its ablations, paired by seed")
            env_parts += ["**Ablations: the paper's two ideas taken apart**\n", abl_md, abl_compare]
            stats.update(abl_stats)
        conv_md, conv_rows = paper_table(env_id, "convergence", variants)
        rew_md, rew_rows = paper_table(env_id, "reward", variants)
        env_parts += [conv_md, rew_md, "**The stable-convergence verdicts, by window and tolerance** (the paired "
                      "rule; the tables above use window 10 and tolerance 0.1)\n", sensitivity_table(env_id, variants)]
        if env_id in PAPER_BUDGETS:
            steps = max(r["total_steps"] for runs in variants.values() for r in runs)
            env_parts.append(f"The paper trained for {PAPER_BUDGETS[env_id]}; these runs for "
                             f"{steps:,} steps, {seeds} seeds.\n".replace(",", " "))
        parts += env_parts
        (out / f"tables_{env_id}.md").write_text("\n".join(env_parts))  # for the docs to include
        fig = figure6(env_id, variants, out, order)
        points = final_returns_figure(env_id, variants, out, order)
        parts.append(f"![Figure 6, {env_id}]({fig.name})\n")
        parts.append(f"![Final returns, {env_id}]({points.name})\n")
        summary += summary_lines(env_id, rows)
        results["envs"][env_id] = {"stats": stats, "comparisons": rows, "ablations": ablation_rows,
                                   "convergence": conv_rows, "reward": rew_rows,
                                   "runs": {v: [{k: (Path(r[k]).relative_to(grid).as_posix() if k == "path" else r[k])
                                                 for k in r if k not in ("cell", "returns")} for r in runs]
                                            for v, runs in variants.items()}}
    for variant in ["dnper", *BASELINES]:  # (a page's table for each algorithm the grid ran: none for the others)
        page = out / f"algorithm_{variant}.md"
        if any(variant in env["stats"] for env in results["envs"].values()):
            page.write_text(algorithm_table(variant, results["envs"], found))
        else:
            page.unlink(missing_ok=True)  # (an earlier report's, of a grid that had it)
    old = overlap_rates()
    rule_md = (f"The old rule, simulated with 5 seeds a side and no true difference, says *does not hold* "
               f"{old[DOES_NOT_HOLD]:.1%} of the time and *holds* {old[HOLDS]:.1%}; its percentile-bootstrap "
               f"interval of a 5-seed mean covers the true mean {old['coverage']:.1%} of the time, not 95%.\n\n"
               + rule_change_table(found))
    (out / "rule_change.md").write_text(rule_md)
    parts += ["## Verdicts by the old rule and by the paired one", "", rule_md]
    (out / "summary.md").write_text("\n".join(summary) + "\n")
    parts[2:2] = ["\n".join(summary), ""]
    if previous is not None:
        changes = changes_table(json.loads(Path(previous).read_text()), found)
        (out / "changes.md").write_text(changes)
        parts += ["## What changed against the previous reproduction", "", changes]
    path = out / "report.md"
    path.write_text("\n".join(parts))
    (out / "results.json").write_text(json.dumps(results, indent=2, default=float) + "\n")
    return path
