r"""``dnper-edu report GRID_DIR``: the paper's Tables IV to IX, ours beside theirs, and Figure 6.

Writes ``GRID_DIR/report/`` with ``report.md`` (the tables), ``results.json`` (every number),
and ``figure6_ENV.png`` (mean training curves over seeds with 95% bands, one per environment).

Shapes follow the paper: for every baseline, a row of its per-seed values and their average, a
row of DNPER-DDPG's, and the paper's "decrease rate" (convergence) or "value added" (reward).
Unlike the paper, every comparison uses the same DNPER-DDPG runs, and "convergence time" is
defined precisely (`dnper_edu.metrics.convergence_episode`). Statistics across seeds are
in `dnper_edu.metrics.summarize`.
"""

from __future__ import annotations

import json
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

import numpy as np

from ..envs import SOLVED_THRESHOLDS
from ..errors import CheckpointError
from ..runs import read_run
from .metrics import CANNOT_TELL, CONVERGENCE_TOLERANCE, CONVERGENCE_WINDOW, seeds_needed, summarize, verdict
from .paper import ERRATA, PAPER, TABLE_NUMBERS, decrease_rate, value_added

BASELINES = ["ddpg", "per-ddpg", "td3", "ppo"]
ABLATIONS = ["dnper", "dnper-no-reward", "dnper-actor-q1", "dnper-uniform"]
ENV_ORDER = ["Pendulum-v1", "MountainCarContinuous-v0", "LunarLanderContinuous-v3"]


def collect(grid_dir: str | Path) -> dict[str, dict[str, list[dict[str, Any]]]]:
    """env -> variant -> per-seed summaries (finished cells only), sorted by seed."""
    grid = Path(grid_dir)
    found: dict[str, dict[str, list[dict[str, Any]]]] = defaultdict(lambda: defaultdict(list))
    for summary in sorted(grid.glob("*/*/seed*/summary.json")):
        data = json.loads(summary.read_text())
        data["path"] = str(summary.parent)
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
    """``mean [low, high]`` on one line (the docs keep ``.ci`` from wrapping); ``-`` if none."""
    if summary["mean"] is None or math.isnan(summary["mean"]):
        return "-"
    return (f'<span class="ci">{number(summary["mean"], digits)} [{number(summary["ci_low"], digits)}, '
            f'{number(summary["ci_high"], digits)}]</span>')


def _avg(values: list[Any]) -> float | None:
    present = [v for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))]
    return float(np.mean(present)) if present else None


def _per_seed(runs: list[dict], key: str, digits: int = 0) -> str:
    """Per-seed values; a convergence time of a run that never reached the threshold is marked †."""
    def one(r: dict) -> str:
        if r[key] is None:
            return "n.r."
        mark = "†" if key == "convergence_episode" and r.get("threshold_step") is None else ""
        return number(r[key], digits) + mark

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
                     "in the order of the rows below it; we use the same five runs for every comparison.")
    lines += [*errata, ""]
    lines.append("n.r.: never converged by the definition above within the budget; the means cover the runs "
                 "that converged (the verdicts count a run that never converged at its budget). †: the curve "
                 "became stable without its evaluation ever reaching the solved threshold (a stable failure, "
                 "such as PPO before it learns, or a car that pushes without arriving); such times count in the "
                 "means, as the paper's definition would count them, so read those comparisons with care." if kind ==
                 "convergence" else "Final deterministic evaluation, 10 episodes without exploration noise.")
    return "\n".join(lines) + "\n", rows


def stats_table(env_id: str, variants: dict[str, list[dict]], order: list[str]) -> tuple[str, dict]:
    header = ["algorithm", "seeds", "final return [95% CI]", "IQM", "solved", "first step at threshold [95% CI]",
              "convergence episode [95% CI]"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out = {}
    for variant in order:
        runs = variants.get(variant)
        if not runs:
            continue
        final = summarize([r["final_return"] for r in runs])
        thr = summarize([r["threshold_step"] for r in runs])
        conv = summarize([r["convergence_episode"] for r in runs])
        out[variant] = {"final_return": final, "threshold_step": thr, "convergence_episode": conv}
        lines.append(f"| {variant} | {len(runs)} | {_ci(final, 1)} | {number(final['iqm'], 1)} "
                     f"| {thr['n']}/{len(runs)} | {_ci(thr)} | {_ci(conv)} |")
    return "\n".join(lines) + "\n", out


CLAIMS = [  # (column, per-run value, budget of a run that never got there, higher is better)
    ("first to the threshold (steps)", "threshold_step", "steps", False),
    ("stable convergence (episodes)", "convergence_episode", "episodes", False),
    ("final return", "final_return", None, True),
]


def verdict_table(env_id: str, variants: dict[str, list[dict]]) -> tuple[str, list[dict]]:
    """The paper's claims against each baseline, judged by `dnper_edu.metrics.verdict`."""
    dnper = variants.get("dnper", [])
    header = ["DNPER-DDPG against", *[c[0] for c in CLAIMS]]
    lines = [f"**Verdicts, {env_id}: is DNPER-DDPG better?**", "", "| " + " | ".join(header) + " |",
             "|" + "---|" * len(header)]
    rows = []
    for base in BASELINES:
        if base not in variants or not dnper:
            continue
        row: dict[str, Any] = {"baseline": base}
        cells = []
        for _column, key, budget, higher in CLAIMS:
            ours, theirs = [r[key] for r in dnper], [r[key] for r in variants[base]]
            censor = None if budget is None else [r[budget] for r in dnper + variants[base]]
            row[key] = verdict(ours, theirs, higher, censor)
            text = row[key]
            if row[key] == CANNOT_TELL:
                missing = sum(v is None for v in ours)
                # a DNPER-DDPG run without a value rules out "holds" at any number of seeds
                n = None if missing else seeds_needed(ours, theirs, higher, censor)
                row[f"{key}_seeds_needed"] = n
                if missing:
                    text += f" ({missing} DNPER-DDPG run{'s' if missing > 1 else ''} without a value)"
                else:
                    text += f" (~{n} seeds)" if n is not None else " (> 100 seeds, or no difference)"
            cells.append(text)
        rows.append(row)
        lines.append(f"| {base} | " + " | ".join(cells) + " |")
    lines += ["", "Rule: *holds* when every DNPER-DDPG run has a value and its 95% interval of the mean lies "
              "strictly on the better side of the baseline's; *does not hold* when the baseline's mean is at "
              "least as good and it misses no more runs; *cannot tell* otherwise. A run that never reached the "
              "threshold (or never became stable) counts at its budget, a lower bound on its time. After "
              "*cannot tell*: either how many DNPER-DDPG runs have no value (never reached the threshold, or "
              "never became stable), which rules out *holds* at any number of seeds, or how many seeds per "
              "algorithm would separate the two at the measured difference and spread, a bootstrap power "
              "estimate (80%; `dnper_edu.study.metrics.seeds_needed`).", ""]
    return "\n".join(lines) + "\n", rows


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


def write_report(grid_dir: str | Path, previous: str | Path | None = None) -> Path:
    """Write GRID_DIR/report/ and return the path of report.md. ``previous``: a ``previous.json`` of
    an earlier reproduction (`experiments/snapshot_previous.py`), for a table of what changed."""
    grid = Path(grid_dir)
    found = collect(grid)
    out = grid / "report"
    out.mkdir(exist_ok=True)
    settings = json.loads((grid / "grid.json").read_text()) if (grid / "grid.json").exists() else {}
    parts = ["# Reproduction report", ""]
    for command in settings.get("commands", []):
        steps = "" if command.get("total_steps") is None else f", --total-steps {command['total_steps']}"
        parts += [f"- `{command.get('command', '?')}` at commit `{command.get('commit', '?')}` "
                  f"({command.get('started', '?')}); budgets `{json.dumps(command.get('budgets', {}))}`{steps}"]
    parts.append("")
    parts += [
        f"Convergence time: the first episode from which the {CONVERGENCE_WINDOW}-episode moving average of the "
        f"training return never again falls more than {int(CONVERGENCE_TOLERANCE * 100)}% of the curve's total rise "
        "below its final level (one-sided: rising above it does not count against it). Threshold: Pendulum-v1 "
        "-200, MountainCarContinuous-v0 90, LunarLanderContinuous-v3 200, on the deterministic evaluation. "
        "CI: 95% percentile bootstrap of the mean over seeds; IQM: interquartile mean.", ""]
    results: dict[str, Any] = {"settings": settings, "envs": {}}
    for env_id in sorted(found, key=lambda e: ENV_ORDER.index(e) if e in ENV_ORDER else 99):
        variants = found[env_id]
        order = [v for v in ["dnper", *BASELINES, *ABLATIONS[1:]] if v in variants]
        parts.append(f"## {env_id}\n")
        conv_md, conv_rows = paper_table(env_id, "convergence", variants)
        rew_md, rew_rows = paper_table(env_id, "reward", variants)
        stats_md, stats = stats_table(env_id, variants, [v for v in order if v not in ABLATIONS[1:]])
        verdict_md, verdict_rows = verdict_table(env_id, variants)
        env_parts = [stats_md, verdict_md, conv_md, rew_md]
        ablations = [v for v in ABLATIONS if v in variants]
        if len(ablations) > 1:
            abl_md, abl_stats = stats_table(env_id, variants, ablations)
            env_parts += ["**Ablations: the paper's two ideas taken apart**\n", abl_md]
            stats.update(abl_stats)
        parts += env_parts
        (out / f"tables_{env_id}.md").write_text("\n".join(env_parts))  # for the docs to include
        fig = figure6(env_id, variants, out, order)
        points = final_returns_figure(env_id, variants, out, order)
        parts.append(f"![Figure 6, {env_id}]({fig.name})\n")
        parts.append(f"![Final returns, {env_id}]({points.name})\n")
        results["envs"][env_id] = {"stats": stats, "verdicts": verdict_rows,
                                   "convergence": conv_rows, "reward": rew_rows,
                                   "runs": {v: [{k: r[k] for k in r if k != "cell"} for r in runs]
                                            for v, runs in variants.items()}}
    if previous is not None:
        changes = changes_table(json.loads(Path(previous).read_text()), found)
        (out / "changes.md").write_text(changes)
        parts += ["## What changed against the previous reproduction", "", changes]
    path = out / "report.md"
    path.write_text("\n".join(parts))
    (out / "results.json").write_text(json.dumps(results, indent=2, default=float) + "\n")
    return path
