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

    The y-axis shows every mean line, and the bands only as far as `band_limits` allows.
    """
    fig, ax = _axes(ax)
    means: list[np.ndarray] = []
    bands: list[tuple[np.ndarray, np.ndarray]] = []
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
        means.append(mean)
        bands.append((lo, hi))
    if means:
        ax.set_ylim(*band_limits(np.concatenate(means), np.concatenate([b[0] for b in bands]),
                                 np.concatenate([b[1] for b in bands])))
    ax.set_xlabel("environment step")
    ax.set_ylabel("return")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    return fig


def band_limits(mean: np.ndarray, lo: np.ndarray, hi: np.ndarray, reach: float = 0.25) -> tuple[float, float]:
    """The y-range of a plot of mean lines and their bands: every mean, and the bands only as far as
    ``reach`` times the means' range beyond them (a band of a few seeds, one of them far off, would
    otherwise squash every line into a strip), plus a margin of 5%."""
    top, bottom = float(mean.max()), float(mean.min())
    span = max(top - bottom, 1e-9)
    low = max(float(lo.min()), bottom - reach * span)
    high = min(float(hi.max()), top + reach * span)
    margin = 0.05 * (high - low)
    return low - margin, high + margin


def split_far_outliers(values: Sequence[float]) -> tuple[np.ndarray, np.ndarray]:
    """``(kept, far)``: a value is *far* when the gap between it and the nearest of the rest is
    larger than the whole range of the rest; the extremes are taken off one at a time, lowest or
    highest, for as long as one is far. A group of values (several failed seeds) is never far: only a
    value standing alone, like one diverged run among many, which would squash the others' scale."""
    kept = np.sort(np.asarray(values, dtype=np.float64))
    far: list[float] = []
    while kept.size >= 3:
        low_gap, high_gap = kept[1] - kept[0], kept[-1] - kept[-2]
        if low_gap >= high_gap and low_gap > kept[-1] - kept[1]:
            far.append(kept[0])
            kept = kept[1:]
        elif high_gap > low_gap and high_gap > kept[-2] - kept[0]:
            far.append(kept[-1])
            kept = kept[:-1]
        else:
            break
    return kept, np.asarray(far)


def _axes(ax: plt.Axes | None) -> tuple[plt.Figure, plt.Axes]:
    if ax is None:
        fig, ax = plt.subplots(figsize=(7, 4), layout="constrained")
        return fig, ax
    return ax.figure, ax
