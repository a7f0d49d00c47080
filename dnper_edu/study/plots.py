r"""Matplotlib figures shared by the CLI, the notebooks and the docs."""

from __future__ import annotations

from collections.abc import Sequence

import matplotlib.pyplot as plt
import numpy as np

from ..runs import Run


def moving_average(x: np.ndarray, window: int) -> np.ndarray:
    """Trailing moving average; the first values average over what exists so far."""
    x = np.asarray(x, dtype=np.float64)
    if x.size == 0:
        return x
    c = np.cumsum(np.insert(x, 0, 0.0))
    n = np.minimum(np.arange(1, x.size + 1), window)
    return (c[1:] - c[np.arange(1, x.size + 1) - n]) / n


def learning_curve(run: Run, ax: plt.Axes | None = None, window: int = 10, label: str | None = None) -> plt.Figure:
    """Training returns per episode, their moving average, and the deterministic evaluations."""
    fig, ax = _axes(ax)
    steps, returns = run.episodes.get("step", np.zeros(0)), run.episodes.get("return", np.zeros(0))
    name = label or f"{run.config.algo} seed {run.config.seed}"
    ax.plot(steps, returns, color="C0", alpha=0.25, lw=1, label=f"{name}: episode return")
    ax.plot(steps, moving_average(returns, window), color="C0", lw=2, label=f"moving average ({window})")
    if run.eval.get("step", np.zeros(0)).size:
        ax.errorbar(run.eval["step"], run.eval["mean_return"], yerr=run.eval["std_return"],
                    fmt="o", color="C3", ms=4, capsize=2, label="evaluation (no noise)")
    ax.set_xlabel("environment step")
    ax.set_ylabel("return")
    ax.set_title(f"{run.config.algo} on {run.config.env_id}")
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def mean_curves(
    curves: dict[str, Sequence[tuple[np.ndarray, np.ndarray]]],
    ax: plt.Axes | None = None,
    grid: np.ndarray | None = None,
    band: str = "ci",
) -> plt.Figure:
    """Mean return over seeds with a 95% band, one line per label.

    Args:
        curves: label -> list of (steps, values) per seed.
        grid: common steps to interpolate on (default: 100 points over the shortest run).
        band: ``"ci"`` for a normal 95% interval of the mean, ``"minmax"`` for the range.
    """
    fig, ax = _axes(ax)
    for i, (label, runs) in enumerate(curves.items()):
        runs = [(np.asarray(s), np.asarray(v)) for s, v in runs if len(s)]
        if not runs:
            continue
        end = min(s[-1] for s, _ in runs)
        xs = grid if grid is not None else np.linspace(min(s[0] for s, _ in runs), end, 100)
        ys = np.stack([np.interp(xs, s, v) for s, v in runs])
        mean = ys.mean(axis=0)
        if band == "minmax" or len(runs) < 2:
            lo, hi = ys.min(axis=0), ys.max(axis=0)
        else:
            half = 1.96 * ys.std(axis=0, ddof=1) / np.sqrt(len(runs))
            lo, hi = mean - half, mean + half
        ax.plot(xs, mean, color=f"C{i}", lw=2, label=f"{label} (n={len(runs)})")
        ax.fill_between(xs, lo, hi, color=f"C{i}", alpha=0.2)
    ax.set_xlabel("environment step")
    ax.set_ylabel("return")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def _axes(ax: plt.Axes | None) -> tuple[plt.Figure, plt.Axes]:
    if ax is None:
        fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
        return fig, ax
    return ax.figure, ax
