r"""The two losses of the actor-critic update.

* `critic_loss`, eq. (2) with the importance-sampling weights of eq. (13):

  $$
  L(\theta^Q) = \frac{1}{M} \sum_j W_j \sum_{i=1}^{K} \big(y_j - Q_i(s_j, a_j)\big)^2
  $$

  With uniform replay every $W_j = 1$ and this is eq. (2) exactly (summed over the
  $K$ critics, each regressed on the same target $y$ of eq. 3 or eq. 11).

* `actor_loss`, the deterministic policy gradient of eq. (4), written as a loss to
  minimise: $-\frac{1}{M}\sum_j Q_\pi(s_j, \mu(s_j))$, where $Q_\pi$ is
  $Q_1$ (DDPG, TD3) or $\min(Q_1, Q_2)$ (DNPER-DDPG, as its abstract says).
  Autograd applies the chain rule of eq. (4): $\nabla_a Q \, \nabla_{\theta^\mu} \mu$.
"""

from __future__ import annotations

import torch


def critic_loss(q: torch.Tensor, y: torch.Tensor, weights: torch.Tensor | None = None) -> torch.Tensor:
    r"""Eq. (2), importance-weighted: $\frac{1}{M}\sum_j W_j \sum_i (y_j - Q_i(s_j,a_j))^2$.

    Args:
        q: $Q_i(s_j, a_j)$, shape ``(K, B)``.
        y: the shared target $y_j$ (no gradient), shape ``(B,)``.
        weights: $W_j$ of eq. (13), shape ``(B,)``; ``None`` means all ones.

    Returns:
        A scalar tensor.
    """
    assert q.ndim == 2 and y.shape == (q.shape[1],), f"q must be (K, B) and y (B,): {tuple(q.shape)}, {tuple(y.shape)}"
    squared = (y - q).pow(2).sum(dim=0)
    if weights is None:
        return squared.mean()
    assert weights.shape == y.shape, f"weights must be (B,), got {tuple(weights.shape)}"
    return (weights * squared).mean()


def actor_loss(q_pi: torch.Tensor, objective: str) -> torch.Tensor:
    r"""Eq. (4) as a loss: $-\frac{1}{M}\sum_j Q_\pi(s_j, \mu(s_j))$.

    Args:
        q_pi: $Q_i(s_j, \mu(s_j))$ for every critic, shape ``(K, B)``.
        objective: ``"min"`` to maximise $\min_i Q_i$ (DNPER-DDPG), ``"q1"`` to maximise
            $Q_1$ alone (DDPG, TD3).
    """
    assert q_pi.ndim == 2, f"q_pi must be (K, B), got {tuple(q_pi.shape)}"
    if objective == "min":
        return -q_pi.min(dim=0).values.mean()
    if objective == "q1":
        return -q_pi[0].mean()
    raise ValueError(f"actor_objective must be 'min' or 'q1', got {objective!r}")
