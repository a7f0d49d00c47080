r"""Checks for the chapters' exercises: write the function yourself, then ask whether it matches.

Each ``check_*`` calls your function and the library's on the same inputs (random ones and a
hand-worked case), prints what it found, and returns ``True`` when they agree::

    def my_soft_update(target_params, source_params, tau):
        ...
    check_soft_update(my_soft_update)   # eq. (5)-(6)

A stub that still raises ``NotImplementedError`` gets "not done yet" (and ``False``), not an error,
so a chapter runs from top to bottom before you have written anything. The inputs are chosen so that
the usual mistakes show: a terminal state in every TD-target batch, a non-zero OU mean, critics whose
own targets differ from the shared one, a batch whose weights are not already normalised. Every check
is tested against plausible wrong answers (``tests/test_exercises.py``). The solutions are in
`dnper_edu.course.solutions`: look there after you have tried.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from ..losses import actor_loss
from ..noise import OrnsteinUhlenbeckNoise
from ..priority import dnper_priority
from ..replay import beta_by_step, importance_weights, rank_probabilities
from ..study.paper import value_added
from ..targets import clipped_target, soft_update, td_error, td_target


def _report(name: str, ok: bool, detail: str = "") -> bool:
    print(f"{'correct' if ok else 'not yet'}: {name}" + ("" if ok else f": {detail}"))
    return ok


def _run(fn: Callable[..., Any], name: str, *args: Any) -> tuple[bool, Any]:
    """Call the learner's function; a stub's NotImplementedError is "not done yet", not a crash."""
    try:
        return True, fn(*args)
    except NotImplementedError:
        print(f"not done yet: {name} (the stub still raises NotImplementedError; write it, then run this again)")
        return False, None


def _close(mine: Any, ref: Any, name: str, hint: str, atol: float = 1e-6) -> bool:
    if mine is None:
        return _report(name, False, f"your function returned None. {hint}")
    mine_t = torch.as_tensor(np.asarray(mine.detach() if isinstance(mine, torch.Tensor) else mine, dtype=np.float64))
    ref_t = torch.as_tensor(np.asarray(ref.detach() if isinstance(ref, torch.Tensor) else ref, dtype=np.float64))
    if mine_t.shape != ref_t.shape:
        return _report(name, False, f"shape {tuple(mine_t.shape)}, expected {tuple(ref_t.shape)}. {hint}")
    if not torch.allclose(mine_t, ref_t, atol=atol, rtol=1e-5):
        worst = (mine_t - ref_t).abs().max().item()
        return _report(name, False, f"values differ by up to {worst:.3g}. {hint}")
    return _report(name, True)


def check_soft_update(fn: Callable[[list[torch.Tensor], list[torch.Tensor], float], None]) -> bool:
    r"""``fn(target_params, source_params, tau)`` updates the targets in place (eq. 5-6)."""
    g = torch.Generator().manual_seed(0)
    target = [torch.randn(3, 4, generator=g), torch.randn(4, generator=g)]
    source = [torch.randn(3, 4, generator=g), torch.randn(4, generator=g)]
    expected = [t.clone() for t in target]
    soft_update(expected, source, 0.1)
    mine = [t.clone() for t in target]
    with torch.no_grad():
        done, _ = _run(fn, "soft update (eq. 5-6)", mine, source, 0.1)
    if not done:
        return False
    return _close(torch.cat([m.flatten() for m in mine]), torch.cat([e.flatten() for e in expected]),
                  "soft update (eq. 5-6)", "theta' <- tau * theta + (1 - tau) * theta', in place")


def check_td_target(fn: Callable[..., torch.Tensor]) -> bool:
    r"""``fn(reward, q_next, terminated, gamma)`` returns $y_i$, shape ``(K, B)`` (eq. 3, 8-9)."""
    g = torch.Generator().manual_seed(1)
    r, q_next = torch.randn(6, generator=g), torch.randn(2, 6, generator=g)
    d = torch.tensor([0.0, 1.0, 0.0, 0.0, 1.0, 0.0])
    done, mine = _run(fn, "TD target (eq. 3, 8-9)", r, q_next, d, 0.9)
    return done and _close(mine, td_target(r, q_next, d, 0.9), "TD target (eq. 3, 8-9)",
                           "y = r + gamma * (1 - terminated) * Q'; a terminal state has no future")


def check_clipped_target(fn: Callable[[torch.Tensor], torch.Tensor]) -> bool:
    r"""``fn(y)`` with ``y`` of shape ``(K, B)`` returns the shared target, shape ``(B,)`` (eq. 11)."""
    y = torch.randn(2, 7, generator=torch.Generator().manual_seed(2))
    done, mine = _run(fn, "clipped double target (eq. 11)", y)
    return done and _close(mine, clipped_target(y), "clipped double target (eq. 11)",
                           "the smaller of y1 and y2, per sample")


def check_td_error(fn: Callable[[torch.Tensor, torch.Tensor], torch.Tensor]) -> bool:
    r"""``fn(y, q)``, both ``(K, B)``, returns $\delta$, shape ``(B,)`` (eq. 10)."""
    g = torch.Generator().manual_seed(3)
    y, q = torch.randn(2, 5, generator=g), torch.randn(2, 5, generator=g)
    done, mine = _run(fn, "summed TD error (eq. 10)", y, q)
    return done and _close(mine, td_error(y, q), "summed TD error (eq. 10)",
                           "each critic against its own target: |y1 - Q1| + |y2 - Q2| (not the shared min)")


def check_dnper_priority(fn: Callable[[torch.Tensor, torch.Tensor, float], torch.Tensor]) -> bool:
    r"""``fn(delta, reward, eps)`` returns eq. (14)'s priority, shape ``(B,)``."""
    g = torch.Generator().manual_seed(4)
    delta, r = torch.rand(8, generator=g) * 3, -torch.rand(8, generator=g) * 16
    done, mine = _run(fn, "DNPER priority (eq. 14)", delta, r, 1e-3)
    return done and _close(mine, dnper_priority(delta, r, 1e-3), "DNPER priority (eq. 14)",
                           "p = delta + r + eps, with the raw (here negative) reward")


def check_rank_probabilities(fn: Callable[[int, float], np.ndarray]) -> bool:
    r"""``fn(n, alpha)`` returns $P$ of ranks 1..n, shape ``(n,)`` (eq. 12, Schaul's form)."""
    done, mine = _run(fn, "eq. 12", 3, 1.0)
    ok = done and _close(mine, [6 / 11, 3 / 11, 2 / 11], "eq. 12 by hand (n = 3, alpha = 1)",
                         "D_j = 1 / rank(j); P(j) = D_j^alpha / sum_k D_k^alpha")
    if not ok:
        return False
    done, mine = _run(fn, "eq. 12", 500, 0.7)
    return done and _close(mine, rank_probabilities(500, 0.7), "eq. 12 (n = 500, alpha = 0.7)",
                           "did you raise the numerator to alpha too?")


def check_importance_weights(fn: Callable[[np.ndarray, int, float], np.ndarray]) -> bool:
    r"""``fn(probabilities, n, beta)`` returns eq. (13)'s weights divided by their batch maximum."""
    p = np.random.default_rng(5).dirichlet(np.ones(40))[:16]
    done, mine = _run(fn, "IS weights (eq. 13)", p, 40, 0.6)
    return done and _close(mine, importance_weights(p, 40, 0.6), "IS weights (eq. 13)",
                           "(S * P(j))^-beta with S the number stored (40), then divide by the batch's largest")


def check_beta_schedule(fn: Callable[[int, int, float], float]) -> bool:
    r"""``fn(step, total_steps, beta0)`` anneals $\beta$ linearly from beta0 to 1."""
    steps = [0, 250, 500, 1000, 2000]
    values = []
    for s in steps:
        done, value = _run(fn, "beta annealing", s, 1000, 0.4)
        if not done:
            return False
        values.append(value)
    return _close(values, [beta_by_step(s, 1000, 0.4) for s in steps], "beta annealing",
                  "linear from beta0 at step 0 to 1 at total_steps, then stays at 1")


def check_ou_step(fn: Callable[[np.ndarray, float, float, float, float, np.ndarray], np.ndarray]) -> bool:
    r"""``fn(x, theta, sigma, dt, mu, epsilon)`` returns the next OU value (eq. 1's noise)."""
    noise = OrnsteinUhlenbeckNoise(3, theta=0.15, sigma=0.3, dt=0.5, mu=0.4, seed=6)
    x = np.array([0.5, -1.0, 0.0])
    noise.x = x.copy()
    epsilon = np.random.default_rng(6).standard_normal(3)  # what the noise's own generator draws next
    done, mine = _run(fn, "Ornstein-Uhlenbeck step", x, 0.15, 0.3, 0.5, 0.4, epsilon)
    return done and _close(mine, noise(), "Ornstein-Uhlenbeck step",
                           "x + theta * (mu - x) * dt + sigma * sqrt(dt) * epsilon (here mu = 0.4, dt = 0.5)")


def check_actor_loss(fn: Callable[[torch.Tensor], torch.Tensor]) -> bool:
    r"""``fn(q_pi)`` with ``q_pi`` of shape ``(2, B)`` returns DNPER-DDPG's actor loss (eq. 4, min)."""
    q_pi = torch.randn(2, 9, generator=torch.Generator().manual_seed(7))
    done, mine = _run(fn, "actor loss (eq. 4 with min)", q_pi)
    return done and _close(mine, actor_loss(q_pi, "min"), "actor loss (eq. 4 with min)",
                           "minimise minus the mean over the batch of min(Q1, Q2)")


def check_value_added(fn: Callable[[list[float], list[float]], float]) -> bool:
    r"""``fn(baseline_runs, dnper_runs)`` returns the paper's "value added" of one row of Tables VII-IX:
    the mean of DNPER-DDPG's runs minus the mean of the baseline's ($\bar R_{dnper} - \bar R_{base}$)."""
    cases = [([-190.0, -200.0, -210.0], [-170.0, -180.0, -175.0, -185.0]), ([10.0, 30.0], [5.0, 5.0, 20.0])]
    for baseline_runs, dnper_runs in cases:  # runs of unequal length: a mean, not a sum
        done, mine = _run(fn, "value added", list(baseline_runs), list(dnper_runs))
        if not done:
            return False
        ref = value_added(float(np.mean(baseline_runs)), float(np.mean(dnper_runs)))
        if mine is None or not np.isclose(float(mine), ref):
            return _report("value added", False, f"got {mine} for baseline {baseline_runs} and dnper {dnper_runs}, "
                           "expected the mean of DNPER-DDPG's runs minus the mean of the baseline's")
    return _report("value added", True)
