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

Both return shape ``(B,)``, of their inputs' type: tensors (what training passes) or NumPy arrays.
"""

from __future__ import annotations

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
