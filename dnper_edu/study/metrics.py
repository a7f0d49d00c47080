r"""What a run achieved, and how the runs of several seeds compare.

Per run (`run_metrics`):

* **final return**: the last deterministic evaluation (10 episodes, no exploration noise);
* **time to threshold**: the first evaluation at or above the environment's solved score
  (Pendulum-v1 -200, MountainCarContinuous-v0 90, LunarLanderContinuous-v3 200), as a step and as
  a training episode; ``None`` means not reached;
* **convergence time**, the paper's "episode number used for the curve to reach a stable reward
  value", made precise by `convergence_episode`.

Across seeds (`summarize`): the mean with a 95% bootstrap confidence interval
(`scipy.stats.bootstrap`, percentile method) and the interquartile mean
(`scipy.stats.trim_mean` with 25% cut at each end), as Agarwal et al. (2021) recommend for few runs.

Claims (`verdict`): whether "DNPER-DDPG is better than a baseline" holds, does not hold, or cannot
be told from the seeds at hand, by one rule that the Reproduction page and Chapter 8 both use.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from ..envs import SOLVED_THRESHOLDS
from ..runs import Run
from .plots import moving_average

CONVERGENCE_WINDOW = 10  # episodes in the moving average
CONVERGENCE_TOLERANCE = 0.10  # fraction of the curve's total rise


def convergence_episode(
    returns: Sequence[float], window: int = CONVERGENCE_WINDOW, tolerance: float = CONVERGENCE_TOLERANCE
) -> int | None:
    r"""The first episode from which the learning curve stays at its final level.

    With $m_e$ the moving average of the training returns over ``window`` episodes, the final
    level $L$ the mean of $m_e$ over the last 10% of episodes (at least ``window``), and
    the band $b = \text{tolerance} \cdot (\max_e m_e - \min_e m_e)$, the convergence episode is
    the first $e$ such that $m_{e'} \ge L - b$ for every $e' \ge e$.

    Returns 1-based episode numbers; ``None`` if there are fewer than ``2 * window`` episodes.
    """
    r = np.asarray(returns, dtype=np.float64)
    if r.size < 2 * window:
        return None
    m = moving_average(r, window)[window - 1 :]  # full windows only
    tail = max(window, int(0.1 * r.size))
    level = m[-tail:].mean()
    band = tolerance * (m.max() - m.min())
    below = np.nonzero(m < level - band)[0]
    first = 0 if below.size == 0 else int(below[-1]) + 1
    if first >= m.size:
        return None
    return first + window  # m[k] ends at episode k + window (1-based)


def run_metrics(run: Run, threshold: float | None = None) -> dict[str, Any]:
    """The numbers of one run folder that the reproduction tables report."""
    if threshold is None:
        threshold = SOLVED_THRESHOLDS.get(run.config.env_id)
    ev, ep = run.eval, run.episodes
    out: dict[str, Any] = {
        "env_id": run.config.env_id,
        "algo": run.config.algo,
        "seed": run.config.seed,
        "steps": int(ep["step"][-1]) if ep.get("step", np.zeros(0)).size else 0,
        "episodes": int(ep["episode"][-1]) if ep.get("episode", np.zeros(0)).size else 0,
        "wall_time": float(ep["wall_time"][-1]) if ep.get("wall_time", np.zeros(0)).size else math.nan,
        "final_return": float(ev["mean_return"][-1]) if ev.get("mean_return", np.zeros(0)).size else math.nan,
        "final_return_std": float(ev["std_return"][-1]) if ev.get("std_return", np.zeros(0)).size else math.nan,
        "threshold": threshold,
        "threshold_step": None,
        "threshold_episode": None,
    }
    if threshold is not None and ev.get("mean_return", np.zeros(0)).size:
        hit = np.nonzero(ev["mean_return"] >= threshold)[0]
        if hit.size:
            out["threshold_step"] = int(ev["step"][hit[0]])
            out["threshold_episode"] = int(ev["episode"][hit[0]])
    returns = ep.get("return", np.zeros(0))
    conv = convergence_episode(returns)
    out["convergence_episode"] = conv
    out["convergence_step"] = None if conv is None else int(ep["step"][conv - 1])
    return out


def summarize(values: Sequence[float | None], seed: int = 0) -> dict[str, Any]:
    """Mean, 95% bootstrap CI of the mean, and interquartile mean of per-seed values.

    ``None`` entries (not reached) are counted in ``missing`` and left out of the statistics.
    """
    from scipy import stats

    present = np.array([v for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))],
                       dtype=np.float64)
    out: dict[str, Any] = {"n": int(present.size), "missing": len(values) - int(present.size),
                           "mean": math.nan, "ci_low": math.nan, "ci_high": math.nan, "iqm": math.nan}
    if present.size == 0:
        return out
    out["mean"] = float(present.mean())
    out["iqm"] = float(stats.trim_mean(present, 0.25))
    if present.size >= 2 and np.ptp(present) > 0:
        ci = stats.bootstrap((present,), np.mean, confidence_level=0.95, n_resamples=2000,
                             method="percentile", random_state=np.random.default_rng(seed)).confidence_interval
        out["ci_low"], out["ci_high"] = float(ci.low), float(ci.high)
    else:
        out["ci_low"] = out["ci_high"] = out["mean"]
    return out


HOLDS, DOES_NOT_HOLD, CANNOT_TELL = "holds", "does not hold", "cannot tell"


def _censored(ours: list, theirs: list, censor: Sequence[float] | None) -> list:
    """``ours + theirs`` with each run that never got there (``None``) at its budget from ``censor``
    (one budget per run, ours first); unchanged without ``censor``."""
    if censor is None:
        return ours + theirs
    censor = list(censor)
    if len(censor) != len(ours) + len(theirs):
        raise ValueError(f"censor needs {len(ours) + len(theirs)} budgets, got {len(censor)}")
    return [c if v is None else v for v, c in zip(ours + theirs, censor, strict=True)]


def verdict(
    ours: Sequence[float | None],
    theirs: Sequence[float | None],
    higher_is_better: bool,
    censor: Sequence[float] | None = None,
    seed: int = 0,
) -> str:
    r"""Does "ours is better than theirs" hold over seeds? One of `HOLDS`, `DOES_NOT_HOLD`, `CANNOT_TELL`.

    ``ours`` and ``theirs`` are per-seed values (``None``: not reached). For a time to a threshold,
    ``censor`` gives each seed's budget as ``[ours..., theirs...]``; a run that never reached the
    threshold then counts at its budget, a lower bound of its true time.

    * **holds**: every one of our runs has a value, and our 95% bootstrap interval of the mean
      (`summarize`) lies strictly on the better side of theirs;
    * **does not hold**: their mean is at least as good as ours, and they miss no more runs than we do;
    * **cannot tell**: anything else (overlapping intervals, or missing runs on our side).
    """
    ours, theirs = list(ours), list(theirs)
    filled = _censored(ours, theirs, censor)
    a, b = summarize(filled[: len(ours)], seed), summarize(filled[len(ours):], seed)
    missing_a = sum(v is None for v in ours)
    missing_b = sum(v is None for v in theirs)
    if a["n"] == 0 or b["n"] == 0:
        return CANNOT_TELL
    sign = 1.0 if higher_is_better else -1.0
    if missing_a == 0 and a["n"] == len(ours):
        worst_ours = a["ci_low"] if higher_is_better else a["ci_high"]
        best_theirs = b["ci_high"] if higher_is_better else b["ci_low"]
        if sign * (worst_ours - best_theirs) > 0:
            return HOLDS
    if sign * (b["mean"] - a["mean"]) >= 0 and missing_b <= missing_a:
        return DOES_NOT_HOLD
    return CANNOT_TELL


def seeds_needed(
    ours: Sequence[float | None],
    theirs: Sequence[float | None],
    higher_is_better: bool,
    censor: Sequence[float] | None = None,
    power: float = 0.8,
    candidates: Sequence[int] = (5, 6, 8, 10, 12, 15, 20, 25, 30, 40, 50, 75, 100),
    trials: int = 500,
    seed: int = 0,
) -> int | None:
    r"""How many seeds per algorithm would tell the measured difference apart: a bootstrap power estimate.

    Treat the per-seed values at hand as the population (runs that never reached a threshold at their
    budget, as in `verdict`). For each candidate number of seeds $n$, draw $n$ values with replacement
    for each side, ``trials`` times, and count how often their 95% intervals of the mean (normal
    approximation, $\bar x \pm 1.96\, s / \sqrt{n}$) separate in the direction of the measured
    difference. Returns the smallest $n$ separated in at least ``power`` of the trials, or ``None`` if
    even the largest candidate is not (or the two means are equal). An estimate, stated as such: it
    assumes the seeds at hand represent all seeds.
    """
    ours, theirs = list(ours), list(theirs)
    filled = _censored(ours, theirs, censor)
    a = np.array([v for v in filled[: len(ours)] if v is not None], dtype=np.float64)
    b = np.array([v for v in filled[len(ours):] if v is not None], dtype=np.float64)
    if a.size < 2 or b.size < 2 or a.mean() == b.mean():
        return None
    direction = 1.0 if a.mean() > b.mean() else -1.0
    rng = np.random.default_rng(seed)
    for n in candidates:
        xa = rng.choice(a, size=(trials, n))
        xb = rng.choice(b, size=(trials, n))
        ha = 1.96 * xa.std(axis=1, ddof=1) / math.sqrt(n)
        hb = 1.96 * xb.std(axis=1, ddof=1) / math.sqrt(n)
        gap = direction * (xa.mean(axis=1) - xb.mean(axis=1)) - ha - hb
        if (gap > 0).mean() >= power:
            return int(n)
    return None
