r"""What a run achieved, and how the runs of two algorithms compare, seed by seed.

Per run (`run_metrics`):

* **final return**: the last deterministic evaluation (10 episodes, no exploration noise);
* **mean evaluation return**: the mean of every evaluation of the run (`mean_eval_return`), the area
  under the evaluation curve over its length: how fast *and* how well it learnt, without a window or a
  tolerance to choose;
* **time to threshold**: the first evaluation at or above the environment's solved score
  (Pendulum-v1 -200, MountainCarContinuous-v0 90, LunarLanderContinuous-v3 200), as a step and as
  a training episode; ``None`` means not reached;
* **convergence time**, the paper's "episode number used for the curve to reach a stable reward
  value", made precise by `convergence_episode` (its verdicts move with its window and tolerance: the
  report shows how much); a run that settles below the solved score has not converged.

Across seeds (`summarize`): the mean with its 95% t-interval and the interquartile mean (Agarwal et al.,
2021). Between two algorithms (`paired_differences`, `paired_verdict`): the runs of one seed are a pair,
and the claim "DNPER-DDPG is better" is judged on the per-seed differences.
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
    returns: Sequence[float], window: int = CONVERGENCE_WINDOW, tolerance: float = CONVERGENCE_TOLERANCE,
    solved: bool = True,
) -> int | None:
    r"""The first episode from which the learning curve stays at its final level.

    With $m_e$ the moving average of the training returns over ``window`` episodes, the final
    level $L$ the mean of $m_e$ over the last 10% of episodes (at least ``window``), and
    the band $b = \text{tolerance} \cdot (\max_e m_e - \min_e m_e)$, the convergence episode is
    the first $e$ such that $m_{e'} \ge L - b$ for every $e' \ge e$.

    Returns 1-based episode numbers; ``None`` if there are fewer than ``2 * window`` episodes, or if the run
    was not ``solved`` (a curve that settles on a failure, PPO doing nothing on MountainCar, has not
    converged in the paper's sense).
    """
    if not solved:
        return None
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
        "total_steps": int(run.config.total_steps),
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
    out["mean_eval_return"] = mean_eval_return(run)
    out["terminated_share"] = terminated_share(run)
    returns = ep.get("return", np.zeros(0))
    solved = threshold is None or (math.isfinite(out["final_return"]) and out["final_return"] >= threshold)
    conv = convergence_episode(returns, solved=solved)
    out["convergence_episode"] = conv
    out["convergence_step"] = None if conv is None else int(ep["step"][conv - 1])
    return out


def terminated_share(run: Run) -> float:
    """The share of training episodes that ended before the time limit (terminated: on MountainCar the car
    reached the goal; on LunarLander it landed or crashed; Pendulum never terminates)."""
    import gymnasium as gym

    lengths = run.episodes.get("length", np.zeros(0))
    limit = gym.spec(run.config.env_id).max_episode_steps
    if not lengths.size or limit is None:
        return math.nan
    return float((lengths < limit).mean())


def summarize(values: Sequence[float | None]) -> dict[str, Any]:
    """Mean, its 95% t-interval (`t_interval`) and the interquartile mean of per-seed values.

    ``None`` entries (not reached) are counted in ``missing`` and left out of the statistics. With fewer than 3
    values the interval is their range, not a confidence interval (``range_only``).
    """
    from scipy import stats

    present = np.array([v for v in values if v is not None and not (isinstance(v, float) and math.isnan(v))],
                       dtype=np.float64)
    out: dict[str, Any] = {"n": int(present.size), "missing": len(values) - int(present.size),
                           "mean": math.nan, "ci_low": math.nan, "ci_high": math.nan, "iqm": math.nan,
                           "range_only": present.size < 3}
    if present.size == 0:
        return out
    out["mean"] = float(present.mean())
    out["iqm"] = float(stats.trim_mean(present, 0.25))
    if present.size >= 3:
        _, out["ci_low"], out["ci_high"] = t_interval(present)
    else:
        out["ci_low"], out["ci_high"] = float(present.min()), float(present.max())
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


def overlap_verdict(
    ours: Sequence[float | None],
    theirs: Sequence[float | None],
    higher_is_better: bool,
    censor: Sequence[float] | None = None,
    seed: int = 0,
) -> str:
    r"""The rule this project used before `paired_verdict`, kept only to show which verdicts the change of rule
    moved (the report's "what changed" table): unpaired, and asymmetric.

    ``ours`` and ``theirs`` are per-seed values (``None``: not reached). For a time to a threshold,
    ``censor`` gives each seed's budget as ``[ours..., theirs...]``; a run that never reached the
    threshold then counts at its budget, a lower bound of its true time.

    * **holds**: every one of our runs has a value, and our 95% percentile-bootstrap interval of the mean
      lies strictly on the better side of theirs;
    * **does not hold**: their mean is at least as good as ours, and they miss no more runs than we do
      (with no true difference that happens half of the time: the reason it was replaced);
    * **cannot tell**: anything else (overlapping intervals, or missing runs on our side).
    """
    ours, theirs = list(ours), list(theirs)
    filled = _censored(ours, theirs, censor)
    a, b = _bootstrap_summary(filled[: len(ours)], seed), _bootstrap_summary(filled[len(ours):], seed)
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


def _bootstrap_summary(values: Sequence[float | None], seed: int) -> dict[str, Any]:
    """The old rule's statistics: mean and 95% percentile-bootstrap interval (which covers about 83% with 5
    seeds, not 95%)."""
    from scipy import stats

    present = np.array([v for v in values if v is not None], dtype=np.float64)
    out = {"n": int(present.size), "mean": float(present.mean()) if present.size else math.nan}
    if present.size >= 2 and np.ptp(present) > 0:
        ci = stats.bootstrap((present,), np.mean, confidence_level=0.95, n_resamples=2000,
                             method="percentile", random_state=np.random.default_rng(seed)).confidence_interval
        out["ci_low"], out["ci_high"] = float(ci.low), float(ci.high)
    else:
        out["ci_low"] = out["ci_high"] = out["mean"]
    return out



def overlap_rates(n: int = 5, trials: int = 2000, resamples: int = 1000, seed: int = 0) -> dict[str, float]:
    """How often `overlap_verdict` says each verdict when nothing differs (two arms of ``n`` standard normal
    values, none missing), and how often its percentile-bootstrap interval covers the true mean: the old
    rule's error rates, by simulation (vectorised; ``tests/test_grid.py`` checks it against the rule)."""
    rng = np.random.default_rng(seed)
    arms = rng.normal(size=(2, trials, n))
    low, high = np.empty((2, trials)), np.empty((2, trials))
    for arm in range(2):
        picks = rng.integers(0, n, size=(trials, resamples, n), dtype=np.int32)
        means = np.take_along_axis(arms[arm][:, None, :], picks, axis=2).mean(axis=2)
        low[arm], high[arm] = np.percentile(means, [2.5, 97.5], axis=1)
    ours, theirs = arms.mean(axis=2)
    holds = low[0] > high[1]
    refuted = ~holds & (theirs >= ours)
    return {HOLDS: float(holds.mean()), DOES_NOT_HOLD: float(refuted.mean()),
            CANNOT_TELL: float(1 - holds.mean() - refuted.mean()),
            "coverage": float(((low[0] <= 0) & (high[0] >= 0)).mean())}

# -- paired comparisons ---------------------------------------------------------------------------
# At a given seed every algorithm gets the same initial-weight stream and the same evaluation start
# states: runs of two algorithms at one seed are a pair. Between seeds results vary far more than between
# algorithms within a seed (on Pendulum, 37 against 2.5), so the comparison is made on per-seed differences.


def t_interval(values: Sequence[float], level: float = 0.95) -> tuple[float, float, float]:
    r"""The mean of ``values`` and its ``level`` t-interval, $\bar x \pm t_{(1+\text{level})/2,\,n-1}\, s/\sqrt{n}$
    (exact for normal values; ``nan`` bounds for fewer than 2 values)."""
    from scipy import stats

    x = np.asarray(values, dtype=np.float64)
    if x.size == 0:
        return math.nan, math.nan, math.nan
    mean = float(x.mean())
    if x.size < 2:
        return mean, math.nan, math.nan
    half = float(stats.t.ppf((1 + level) / 2, x.size - 1)) * float(x.std(ddof=1)) / math.sqrt(x.size)
    return mean, mean - half, mean + half


def paired_differences(ours: dict[int, float], theirs: dict[int, float]) -> tuple[list[int], np.ndarray]:
    """The seeds both sides have, and ``ours - theirs`` at each of them."""
    seeds = sorted(set(ours) & set(theirs))
    return seeds, np.array([ours[s] - theirs[s] for s in seeds], dtype=np.float64)


def probability_of_improvement(ours: Sequence[float], theirs: Sequence[float]) -> float:
    r"""$P(X > Y)$ of Agarwal et al. (2021, rliable): the chance that a run of ours beats a run of theirs,
    over every pair of runs, ties counting half (the Mann-Whitney statistic over $n_x n_y$)."""
    x, y = np.asarray(ours, dtype=np.float64)[:, None], np.asarray(theirs, dtype=np.float64)[None, :]
    if x.size == 0 or y.size == 0:
        return math.nan
    return float(((x > y) + 0.5 * (x == y)).mean())


def paired_verdict(differences: Sequence[float], claimed: float | None = None, level: float = 0.95) -> str:
    r"""Whether the claim "ours is better" holds, from per-seed improvements $d_s$ (ours minus theirs, in
    the direction where larger is better), by their ``level`` t-interval $[\ell, h]$:

    * **holds** when $\ell > 0$: the data exclude no improvement;
    * **does not hold** when $h <$ ``claimed`` (the paper's claimed improvement): the data exclude the claim;
      without a claimed size, when $h < 0$: the data exclude any improvement;
    * **cannot tell** otherwise (and with fewer than 2 seeds).

    With no true difference it says *holds* 2.5% of the time; with the claimed difference, *does not hold*
    2.5% of the time (normal differences; ``tests/test_grid.py`` simulates both).
    """
    _, low, high = t_interval(differences, level)
    if math.isnan(low):
        return CANNOT_TELL
    if low > 0:
        return HOLDS
    if high < (0.0 if claimed is None else claimed):
        return DOES_NOT_HOLD
    return CANNOT_TELL


def paired_seeds_needed(differences: Sequence[float], claimed: float | None = None, power: float = 0.8,
                        level: float = 0.95, most: int = 1000) -> int | None:
    r"""How many seeds would settle the verdict at the measured mean $\bar d$ and spread $s$ of the
    improvements: the smallest $n$ at which a paired t-test separates $\bar d$ from the nearer boundary
    (0, or the claimed improvement) with probability ``power`` (noncentral t). ``None`` if the mean sits
    on a boundary or more than ``most`` seeds would be needed. An estimate that takes the seeds at hand
    as representative."""
    from scipy import stats

    d = np.asarray(differences, dtype=np.float64)
    if d.size < 2 or d.std(ddof=1) == 0:
        return None
    mean, sd = float(d.mean()), float(d.std(ddof=1))
    # the nearer boundary: to show "holds" the interval must clear 0; to show "does not hold", the claim
    boundaries = [0.0] if claimed is None else [0.0, claimed]
    gap = min(abs(mean - b) for b in boundaries)
    if gap == 0:
        return None
    for n in range(2, most + 1):
        t = stats.t.ppf((1 + level) / 2, n - 1)
        if 1 - stats.nct.cdf(t, n - 1, gap / (sd / math.sqrt(n))) >= power:
            return n
    return None


def verdict_rates(n: int, effect: float, claimed: float | None, sd: float = 1.0, trials: int = 20_000,
                  seed: int = 0) -> dict[str, float]:
    """How often `paired_verdict` says each verdict for ``n`` seeds whose improvements are normal with mean
    ``effect`` and standard deviation ``sd``: its error rates, by simulation."""
    rng = np.random.default_rng(seed)
    return verdict_shares(rng.normal(effect, sd, size=(trials, n)), claimed)


def verdict_shares(differences: np.ndarray, claimed: float | None = None, level: float = 0.95) -> dict[str, float]:
    """`paired_verdict` applied to every row of ``differences`` (trials x seeds) at once: the share of rows
    given each verdict. Simulations of the rule (`verdict_rates`, and models of runs that are not normal)
    call this, so that what they simulate is the rule itself."""
    from scipy import stats

    d = np.asarray(differences, dtype=float)
    assert d.ndim == 2 and d.shape[1] >= 2, f"differences must be (trials, seeds >= 2), got {d.shape}"
    n = d.shape[1]
    mean, half = d.mean(axis=1), stats.t.ppf(0.5 + level / 2, n - 1) * d.std(axis=1, ddof=1) / math.sqrt(n)
    holds = mean - half > 0
    refuted = ~holds & (mean + half < (0.0 if claimed is None else claimed))
    return {HOLDS: float(holds.mean()), DOES_NOT_HOLD: float(refuted.mean()),
            CANNOT_TELL: float(1 - holds.mean() - refuted.mean())}


def mean_eval_return(run: Run) -> float:
    """The mean of a run's evaluation returns over the whole run (every evaluation, the final one
    included): the area under its evaluation curve divided by its length, a measure of how fast *and* how
    well it learnt that needs no window or tolerance."""
    values = run.eval.get("mean_return", np.zeros(0))
    return float(values.mean()) if values.size else math.nan
