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

from ..errors import CheckpointError
from ..runs import read_run
from .metrics import CONVERGENCE_TOLERANCE, CONVERGENCE_WINDOW, summarize, verdict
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


def _num(x: Any, digits: int = 0) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return f"{x:.{digits}f}"


def _avg(values: list[Any]) -> float | None:
    present = [v for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))]
    return float(np.mean(present)) if present else None


def _per_seed(runs: list[dict], key: str, digits: int = 0) -> str:
    """Per-seed values; a convergence time of a run that never reached the threshold is marked †."""
    def one(r: dict) -> str:
        if r[key] is None:
            return "n.r."
        mark = "†" if key == "convergence_episode" and r.get("threshold_step") is None else ""
        return _num(r[key], digits) + mark

    return " / ".join(one(r) for r in runs)


def paper_table(env_id: str, kind: str, variants: dict[str, list[dict]]) -> tuple[str, list[dict]]:
    """One of Tables IV-IX: ``kind`` is ``"convergence"`` (episodes) or ``"reward"``."""
    key = "convergence_episode" if kind == "convergence" else "final_return"
    number = TABLE_NUMBERS[(env_id, kind)]
    what = "Convergence time (episodes)" if kind == "convergence" else "Cumulative reward (final evaluation)"
    compare = "decrease rate %" if kind == "convergence" else "value added"
    header = ["", "per seed (ours)", "average (ours)", f"{compare} (ours)", "paper: average", f"paper: {compare}"]
    lines = [f"**Table {number}: {what}, {env_id}**", "", "| " + " | ".join(header) + " |",
             "|" + "---|" * len(header)]
    dnper = variants.get("dnper", [])
    rows = []
    for base in BASELINES:
        if base not in variants or not dnper:
            continue
        ours_b, ours_d = _avg([r[key] for r in variants[base]]), _avg([r[key] for r in dnper])
        paper = PAPER.get(env_id, {}).get(kind, {}).get(base)
        fn = decrease_rate if kind == "convergence" else value_added
        missing = ours_b is None or ours_d is None or (kind == "convergence" and ours_b == 0)
        ours_cmp = None if missing else fn(ours_b, ours_d)
        p_base = p_dnper = p_cmp = None
        if paper:
            p_base, p_dnper, p_cmp = float(np.mean(paper[0])), float(np.mean(paper[1])), paper[2]
        digits = 1 if kind == "reward" else 0
        lines.append(f"| {base} | {_per_seed(variants[base], key, digits)} | {_num(ours_b, digits)} | | "
                     f"{_num(p_base, digits)} | |")
        lines.append(f"| dnper | {_per_seed(dnper, key, digits)} | {_num(ours_d, digits)} | "
                     f"{_num(ours_cmp, 1)} | {_num(p_dnper, digits)} | {_num(p_cmp, 1)} |")
        rows.append({"baseline": base, "ours_baseline": ours_b, "ours_dnper": ours_d, compare: ours_cmp,
                     "paper_baseline": p_base, "paper_dnper": p_dnper, f"paper_{compare}": p_cmp})
        erratum = ERRATA.get((env_id, kind, base))
        if erratum:
            lines.append(f"| | *erratum: {erratum}* | | | | |")
    lines.append("")
    lines.append("n.r.: never converged by the definition above within the budget. †: the curve became stable "
                 "without its evaluation ever reaching the solved threshold (a stable failure, such as PPO "
                 "before it learns, or a car that pushes without arriving); such times count in the averages, as "
                 "the paper's definition would count them, so read those comparisons with care. The paper "
                 "averages its own DNPER-DDPG runs per comparison; we reuse the same runs." if kind ==
                 "convergence" else "Final deterministic evaluation, 10 episodes without exploration noise.")
    return "\n".join(lines) + "\n", rows


def stats_table(env_id: str, variants: dict[str, list[dict]], order: list[str]) -> tuple[str, dict]:
    header = ["algorithm", "seeds", "final return: mean [95% CI]", "IQM", "solved (reached threshold)",
              "step to threshold: mean [95% CI]", "convergence episode: mean [95% CI]"]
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
        final_ci = f"{_num(final['mean'], 1)} [{_num(final['ci_low'], 1)}, {_num(final['ci_high'], 1)}]"
        lines.append(
            f"| {variant} | {len(runs)} | {final_ci} "
            f"| {_num(final['iqm'], 1)} | {thr['n']}/{len(runs)} | "
            f"{_num(thr['mean'])} [{_num(thr['ci_low'])}, {_num(thr['ci_high'])}] | "
            f"{_num(conv['mean'])} [{_num(conv['ci_low'])}, {_num(conv['ci_high'])}] |")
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
        row = {"baseline": base}
        for _column, key, budget, higher in CLAIMS:
            ours, theirs = [r[key] for r in dnper], [r[key] for r in variants[base]]
            censor = None if budget is None else [r[budget] for r in dnper + variants[base]]
            row[key] = verdict(ours, theirs, higher, censor)
        rows.append(row)
        lines.append(f"| {base} | " + " | ".join(row[c[1]] for c in CLAIMS) + " |")
    lines += ["", "Rule: *holds* when every DNPER-DDPG run has a value and its 95% interval of the mean lies "
              "strictly on the better side of the baseline's; *does not hold* when the baseline's mean is at "
              "least as good and it misses no more runs; *cannot tell* otherwise. A run that never reached the "
              "threshold (or never became stable) counts at its budget, a lower bound on its time.", ""]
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


def write_report(grid_dir: str | Path) -> Path:
    """Write GRID_DIR/report/ and return the path of report.md."""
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
        f"Convergence time: the first episode after which the {CONVERGENCE_WINDOW}-episode moving average of the "
        f"training return stays within {int(CONVERGENCE_TOLERANCE * 100)}% (of the curve's total rise) of its final "
        "level. Threshold: Pendulum-v1 -200, MountainCarContinuous-v0 90, LunarLanderContinuous-v3 200, on the "
        "deterministic evaluation. CI: 95% percentile bootstrap of the mean over seeds; IQM: interquartile mean.", ""]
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
        parts.append(f"![Figure 6, {env_id}]({fig.name})\n")
        results["envs"][env_id] = {"stats": stats, "verdicts": verdict_rows,
                                   "convergence": conv_rows, "reward": rew_rows,
                                   "runs": {v: [{k: r[k] for k in r if k != "cell"} for r in runs]
                                            for v, runs in variants.items()}}
    path = out / "report.md"
    path.write_text("\n".join(parts))
    (out / "results.json").write_text(json.dumps(results, indent=2, default=float) + "\n")
    return path
