r"""TD targets, target-policy noise, the clipped double target, TD errors, soft updates.

Every equation here is computed by exactly one function; the agent, the notebooks and the
terminal app's step-through view all call these.

| equation | function |
|---|---|
| eq. (3), (8), (9) | `td_target`: $y_i = r + \gamma (1-d)\, Q'_i(s', a'_i)$ |
| eq. (8), (9) noise | `target_actions`: $a'_i = \mu'(s') + N_{t_i}$ |
| eq. (11) | `clipped_target`: $y = \min_i y_i$ |
| eq. (7), (10) | `td_error`: $\delta = \sum_i \lvert y_i - Q_i(s, a)\rvert$ |
| eq. (5), (6) | `soft_update`: $\theta' \leftarrow \tau\theta + (1-\tau)\theta'$ |

Shapes: ``B`` samples, ``K`` critics. Per-critic quantities are ``(K, B)``, per-sample ``(B,)``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import torch
from torch import nn

Array = torch.Tensor | np.ndarray
"""A tensor or a NumPy array: `td_error` computes the same numbers on either."""


def _check_per_sample(name: str, x: torch.Tensor, batch: int) -> None:
    assert x.shape == (batch,), f"{name} must have shape (B,) = ({batch},), got {tuple(x.shape)}"


def td_target(
    reward: torch.Tensor, q_next: torch.Tensor, terminated: torch.Tensor, gamma: float
) -> torch.Tensor:
    r"""One TD target per critic, eq. (3) for one critic and eq. (8)-(9) for two:

    $$
    y_i = r_{t+1} + \gamma\,(1 - d_{t+1})\, Q'_i\big(s_{t+1}, a'_i\big)
    $$

    where $d_{t+1} = 1$ only if $s_{t+1}$ is a true terminal state (the lander crashed or
    came to rest, the car reached the goal). An episode cut by the time limit is *not* terminal:
    the future still counts.

    Args:
        reward: $r_{t+1}$, shape ``(B,)``.
        q_next: $Q'_i(s_{t+1}, a'_i)$ from the target critics, shape ``(K, B)``.
        terminated: $d_{t+1}$ as 0.0 / 1.0, shape ``(B,)``.
        gamma: discount factor $\gamma$.

    Returns:
        $y_i$, shape ``(K, B)``.
    """
    batch = reward.shape[0]
    _check_per_sample("reward", reward, batch)
    _check_per_sample("terminated", terminated, batch)
    assert q_next.ndim == 2 and q_next.shape[1] == batch, f"q_next must be (K, B), got {tuple(q_next.shape)}"
    return reward + gamma * (1.0 - terminated) * q_next


def target_actions(
    actor_target: nn.Module,
    next_obs: torch.Tensor,
    n_critics: int,
    noise_std: float,
    noise_clip: float,
    independent: bool,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    r"""Target actions $a'_i = \mu'(s_{t+1}) + N_{t_i}$, the arguments of $Q'_i$ in
    eq. (8)-(9).

    The noise is the target-policy smoothing of TD3 (Fujimoto et al., 2018): clipped Gaussian,

    $$
    N_{t_i} = \mathrm{clip}\big(\sigma h \varepsilon_i, -c h, c h\big),
    \qquad \varepsilon_i \sim \mathcal{N}(0, I),
    $$

    drawn afresh for every sample, with $h$ the actor's per-dimension half-range, and the
    result clipped to the action bounds. With ``independent=True`` each critic gets its own
    draw, $N_{t_1} \neq N_{t_2}$ (DNPER-DDPG, eq. 8-9); with ``independent=False`` one draw
    is shared (TD3). With ``noise_std = 0`` this is plain $\mu'(s_{t+1})$ (eq. 3).
    ``generator`` is the random generator of the draws (the agent owns one, so that runs are
    reproducible and resumable).

    Returns:
        ``(K, B, act_dim)``: row ``i`` is the action fed to $Q'_{i+1}$.
    """
    action = actor_target(next_obs)
    batch, act_dim = action.shape
    if noise_std == 0.0:
        return action.expand(n_critics, batch, act_dim)
    scale = actor_target.action_scale
    draws = n_critics if independent else 1
    noise = (torch.randn(draws, batch, act_dim, generator=generator) * noise_std).clamp(-noise_clip, noise_clip) * scale
    low = actor_target.action_bias - scale
    high = actor_target.action_bias + scale
    return torch.clamp(action + noise, low, high).expand(n_critics, batch, act_dim)


def clipped_target(y: torch.Tensor) -> torch.Tensor:
    r"""The shared critic target, eq. (11): $y = \min_{i=1,2} y_i$.

    With one critic this is just $y_1$, the DDPG target of eq. (3).

    Args:
        y: per-critic targets $y_i$, shape ``(K, B)``.

    Returns:
        $y$, shape ``(B,)``.
    """
    assert y.ndim == 2, f"y must be (K, B), got {tuple(y.shape)}"
    return y.min(dim=0).values


def td_error(y: Array, q: Array) -> Array:
    r"""The summed absolute TD error of eq. (10):

    $$
    \delta_t = |y_1 - Q_1(s_t, a_t)| + |y_2 - Q_2(s_t, a_t)|
    $$

    Each critic is compared with its *own* target $y_i$ (eq. 8-9), not with the shared
    $y$ of eq. (11). With one critic it is $|y - Q(s_t, a_t)|$, the absolute value of
    the TD error of eq. (7), the priority of PER-DDPG.

    Args:
        y: targets $y_i$, shape ``(K, B)``.
        q: current estimates $Q_i(s_t, a_t)$, shape ``(K, B)``.

    Both may be tensors (what training passes) or NumPy arrays (the chapters' exercises).

    Returns:
        $\delta_t$, shape ``(B,)``, of the inputs' type.
    """
    assert y.shape == q.shape and y.ndim == 2, f"y and q must both be (K, B): {tuple(y.shape)} vs {tuple(q.shape)}"
    return abs(y - q).sum(0)


@torch.no_grad()
def soft_update(
    target: nn.Module | Sequence[torch.Tensor], source: nn.Module | Sequence[torch.Tensor], tau: float
) -> None:
    r"""Polyak ("soft") update of target networks, eq. (5)-(6) in their corrected form:

    $$
    \theta' \leftarrow \tau\,\theta + (1 - \tau)\,\theta'
    $$

    (the paper prints $(1-\tau)\theta$ for the second term; it must be the target's own
    $\theta'$, or the target would simply copy the network).

    Args:
        target: the target network $\theta'$, or a list of its parameters.
        source: the learnt network $\theta$, or a list of its parameters (same layout).
        tau: update rate $\tau$.

    Every parameter is updated in one call (a list of the actor's and critics' parameters
    updates both targets at once: eq. 5 and eq. 6 together).
    """
    target_params = list(target.parameters()) if isinstance(target, nn.Module) else list(target)
    source_params = list(source.parameters()) if isinstance(source, nn.Module) else list(source)
    assert len(target_params) == len(source_params), "target and source must have the same layout"
    torch._foreach_lerp_(target_params, source_params, tau)
