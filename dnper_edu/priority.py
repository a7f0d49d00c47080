r"""Priorities of stored transitions: how important is it to replay sample $j$?

* PER-DDPG (Schaul et al., 2016, applied to DDPG): the absolute TD error,
  $p_j = |\delta_j| + \varepsilon$ (`td_priority`).
* DNPER-DDPG, eq. (14): the two critics' absolute TD errors *plus the immediate reward*,

  $$
  p = |y_1 - Q_1(s_t, a_t)| + |y_2 - Q_2(s_t, a_t)| + r + \varepsilon
  = \delta_t + r + \varepsilon \qquad (14)
  $$

  (`dnper_priority`; $\delta_t$ is eq. 10, computed by
  `dnper_edu.targets.td_error`). The paper's text calls the reward "$\gamma$" by
  mistake. The reward is added *raw*: on Pendulum-v1 rewards lie in $[-16.3, 0]$ and on
  LunarLander a crash costs -100, so $p$ can be negative. Rank-based replay (eq. 12) only
  uses the *order* of the priorities, so negative values are harmless; but the same fact means
  $\varepsilon$ has no effect at all there (adding a constant never changes an order).

Both return shape ``(B,)``, of their inputs' type: tensors or NumPy arrays. Training computes them
with `priority_from_targets`, eq. (10) and the priority in one compiled loop over NumPy views of the
tensors: the same float32 numbers, bit for bit (a test trains on both paths and compares every number).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from .targets import Array


def td_priority(delta: Array, eps: float) -> Array:
    r"""PER-DDPG priority $p_j = \delta_j + \varepsilon$ with $\delta_j \ge 0$ (eq. 10 / |eq. 7|).

    Args:
        delta: absolute TD error, shape ``(B,)``.
        eps: the small constant $\varepsilon$.
    """
    assert delta.ndim == 1, f"delta must be (B,), got {tuple(delta.shape)}"
    return delta + eps


def dnper_priority(delta: Array, reward: Array, eps: float) -> Array:
    r"""DNPER-DDPG priority, eq. (14): $p = \delta_t + r + \varepsilon$.

    Args:
        delta: $\delta_t = |y_1 - Q_1| + |y_2 - Q_2|$ (eq. 10), shape ``(B,)``.
        reward: the immediate reward $r$ of each sample, shape ``(B,)``.
        eps: the small constant $\varepsilon$.
    """
    assert delta.ndim == 1 and reward.shape == delta.shape, (
        f"delta and reward must both be (B,): {tuple(delta.shape)} vs {tuple(reward.shape)}"
    )
    return delta + reward + eps


@njit(cache=True, nogil=True)
def _priority_loop(y, q, reward, eps, with_reward):
    out = np.empty(y.shape[1], dtype=np.float32)
    for j in range(y.shape[1]):
        delta = abs(y[0, j] - q[0, j])  # eq. (10), one float32 operation at a time, as NumPy does it
        for k in range(1, y.shape[0]):
            delta += abs(y[k, j] - q[k, j])
        out[j] = delta + reward[j] + eps if with_reward else delta + eps
    return out


def priority_from_targets(
    y: np.ndarray, q: np.ndarray, reward: np.ndarray, eps: float, with_reward: bool
) -> np.ndarray:
    r"""`dnper_priority` (``with_reward``) or `td_priority` of $\delta_t$, eq. (10), in one call:

    $$
    p_j = \underbrace{\sum_{i=1}^{K} |y_{i,j} - Q_i(s_j, a_j)|}_{\delta_j,\ \text{eq. (10)}} + r_j + \varepsilon
    \qquad (14)
    $$

    ($r_j$ only if ``with_reward``), on float32 NumPy arrays, computed as
    ``dnper_priority(td_error(y, q), reward, eps)`` computes it, to the bit: each subtraction,
    absolute value and addition is one correctly rounded float32 operation, in the same order, with
    $\varepsilon$ rounded to float32 as NumPy rounds a Python float added to float32 numbers.
    One compiled call instead of five NumPy operations, each of which costs a few microseconds inside
    training (``docs/performance.md``).

    Args:
        y: targets $y_i$ (eq. 8-9), float32, shape ``(K, B)`` with $K \le 2$.
        q: current estimates $Q_i(s_j, a_j)$, float32, shape ``(K, B)``.
        reward: $r_j$, float32, shape ``(B,)``.
        eps: $\varepsilon$.
        with_reward: add $r_j$ (eq. 14) or not ($|\delta| + \varepsilon$, PER-DDPG).

    Returns:
        $p$, float32, shape ``(B,)``.
    """
    assert y.shape == q.shape and y.ndim == 2 and 1 <= y.shape[0] <= 2 and reward.shape == (y.shape[1],), (
        f"y and q must be (K, B) with K <= 2 and reward (B,): {y.shape}, {q.shape}, {reward.shape}"
    )
    assert y.dtype == q.dtype == reward.dtype == np.float32, "priority_from_targets computes in float32"
    return _priority_loop(y, q, reward, np.float32(eps), with_reward)
