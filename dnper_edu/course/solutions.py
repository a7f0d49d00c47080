r"""Solutions of the chapters' exercises. Try first; then compare.

Each ``solution_*`` is one way to write what the chapter's stub asks for; its check in
`dnper_edu.course.exercises` says "correct" for it. ``THINK`` holds the expected outcome of the
"think" exercises, with the numbers of full runs of the chapters (the site's rendered chapters show
those runs). The capstone's solutions (Chapter 7) are in `dnper_edu.course.capstone`.
"""

from __future__ import annotations

import re

import numpy as np
import torch


# -- Chapter 1 -----------------------------------------------------------------------------------
def solution_soft_update(target_params: list[torch.Tensor], source_params: list[torch.Tensor], tau: float) -> None:
    r"""Eq. (5)-(6): $\theta' \leftarrow \tau\theta + (1-\tau)\theta'$, in place."""
    for target, source in zip(target_params, source_params, strict=True):
        target.mul_(1.0 - tau).add_(tau * source)


def solution_td_target(reward: torch.Tensor, q_next: torch.Tensor, terminated: torch.Tensor,
                       gamma: float) -> torch.Tensor:
    r"""Eq. (3), (8)-(9): $y_i = r + \gamma (1 - d) Q'_i$, shape ``(K, B)`` (broadcast over the critics)."""
    return reward + gamma * (1.0 - terminated) * q_next


def solution_ou_step(x: np.ndarray, theta: float, sigma: float, dt: float, mu: float,
                     epsilon: np.ndarray) -> np.ndarray:
    r"""One Ornstein-Uhlenbeck step: $x + \theta(\mu - x)\,dt + \sigma\sqrt{dt}\,\varepsilon$."""
    return x + theta * (mu - x) * dt + sigma * np.sqrt(dt) * epsilon


# -- Chapter 2 -----------------------------------------------------------------------------------
def solution_clipped_target(y: torch.Tensor) -> torch.Tensor:
    r"""Eq. (11): $y = \min(y_1, y_2)$ per sample, ``(K, B)`` to ``(B,)``."""
    return y.min(dim=0).values


def solution_actor_loss(q_pi: torch.Tensor) -> torch.Tensor:
    r"""Eq. (4) with DNPER-DDPG's objective: $-\frac1M\sum_j \min(Q_1, Q_2)(s_j, \mu(s_j))$."""
    return -q_pi.min(dim=0).values.mean()


# -- Chapter 3 -----------------------------------------------------------------------------------
def solution_rank_probabilities(n: int, alpha: float) -> np.ndarray:
    r"""Eq. (12), Schaul's form: $P(k) = k^{-\alpha} / \sum_i i^{-\alpha}$ for ranks $k = 1..n$."""
    d_alpha = np.arange(1, n + 1, dtype=np.float64) ** -alpha
    return d_alpha / d_alpha.sum()


def solution_importance_weights(probabilities: np.ndarray, n: int, beta: float) -> np.ndarray:
    r"""Eq. (13), normalised: $(S P(j))^{-\beta} / \max_k (S P(k))^{-\beta}$."""
    weights = (n * probabilities) ** -beta
    return weights / weights.max()


def solution_beta(step: int, total_steps: int, beta0: float) -> float:
    r"""$\beta$ from $\beta_0$ to 1, linearly over ``total_steps``, then 1."""
    return beta0 + min(1.0, step / total_steps) * (1.0 - beta0)


# -- Chapter 4 -----------------------------------------------------------------------------------
def solution_td_error(y: torch.Tensor, q: torch.Tensor) -> torch.Tensor:
    r"""Eq. (10): $|y_1 - Q_1| + |y_2 - Q_2|$, each critic against its *own* target."""
    return (y - q).abs().sum(dim=0)


def solution_priority(delta: torch.Tensor, reward: torch.Tensor, eps: float) -> torch.Tensor:
    r"""Eq. (14): $p = \delta + r + \varepsilon$, with the raw reward."""
    return delta + reward + eps


# -- Chapter 8 -----------------------------------------------------------------------------------
def solution_value_added(baseline_runs: list[float], dnper_runs: list[float]) -> float:
    r"""Tables VII-IX's "value added": $\bar R_{dnper} - \bar R_{base}$, each the mean of its runs."""
    return float(np.mean(dnper_runs) - np.mean(baseline_runs))


def _read_think() -> dict[str, str]:
    """The entries of ``think.md``: ``## 1.4`` headings, each followed by its text."""
    from pathlib import Path

    text = (Path(__file__).with_name("think.md")).read_text()
    entries = re.split(r"^## (\d+\.\d+)\s*$", text, flags=re.MULTILINE)
    return {key: " ".join(body.split()) for key, body in zip(entries[1::2], entries[2::2], strict=True)}


#: the expected outcome of every "think" exercise, by chapter and number, with full-run numbers
THINK: dict[str, str] = _read_think()
