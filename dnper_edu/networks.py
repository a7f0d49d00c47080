r"""The function approximators: the actor $\mu(s \mid \theta^\mu)$ and the critics
$Q_i(s, a \mid \theta^{Q_i})$.

* `Actor` maps a state to an action inside the environment's box, **per dimension**:
  $\mu(s) = c + h \odot \tanh(f_\theta(s))$ with centre $c = (high + low)/2$ and
  half-range $h = (high - low)/2$ taken separately for every action dimension.
* `Critics` holds $K$ critics (``K = 1`` for DDPG and PER-DDPG, ``K = 2`` for the
  twin critics of TD3 and DNPER-DDPG, Section III.A). They are independent networks with their
  own initial weights, stored as stacked weight tensors so that all $K$ are evaluated by
  one batched matrix product: one module, one optimiser, one soft update.

Initialisation: PyTorch's default for linear layers, every weight and bias uniform in
$\pm 1/\sqrt{n_{in}}$, drawn from the run's own generator (``generator``) so that building a network
leaves torch's global random state alone. (Lillicrap et al. draw the *last* layers from
$\pm 3\cdot10^{-3}$ so that the first actions and Q-values start near zero; this package keeps the
default for every layer, see the notes on the paper.)

Shapes: states ``(B, obs_dim)``, actions ``(B, act_dim)``; critics return ``(K, B)``.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn


def init_uniform_(weight: torch.Tensor, bias: torch.Tensor, n_in: int, generator: torch.Generator | None) -> None:
    r"""PyTorch's default initialisation of a linear layer, $\mathcal{U}(\pm 1/\sqrt{n_{in}})$, from ``generator``."""
    bound = 1.0 / math.sqrt(n_in)
    with torch.no_grad():
        weight.uniform_(-bound, bound, generator=generator)
        bias.uniform_(-bound, bound, generator=generator)


def mlp(sizes: Sequence[int], generator: torch.Generator | None = None) -> nn.Sequential:
    """A ReLU multilayer perceptron with the given layer widths (no activation after the last)."""
    layers: list[nn.Module] = []
    for i, (n_in, n_out) in enumerate(itertools.pairwise(sizes)):
        layer = nn.Linear(n_in, n_out, device="meta").to_empty(device="cpu")  # no draw from the global RNG
        init_uniform_(layer.weight, layer.bias, n_in, generator)
        layers.append(layer)
        if i < len(sizes) - 2:
            layers.append(nn.ReLU())
    return nn.Sequential(*layers)


class Actor(nn.Module):
    r"""Deterministic policy $\mu(s \mid \theta^\mu)$ with tanh output scaled per dimension.

    Args:
        obs_dim: size of the flat observation.
        action_low: lower bound of each action dimension, shape ``(act_dim,)``.
        action_high: upper bound of each action dimension, shape ``(act_dim,)``.
        hidden_sizes: widths of the hidden layers.
        generator: the random generator of the initial weights.
    """

    def __init__(
        self,
        obs_dim: int,
        action_low: np.ndarray,
        action_high: np.ndarray,
        hidden_sizes: Sequence[int] = (256, 256),
        generator: torch.Generator | None = None,
    ) -> None:
        super().__init__()
        low = torch.as_tensor(np.asarray(action_low, dtype=np.float32))
        high = torch.as_tensor(np.asarray(action_high, dtype=np.float32))
        assert low.ndim == 1 and low.shape == high.shape, "action bounds must be (act_dim,)"
        self.act_dim = int(low.shape[0])
        self.net = mlp([obs_dim, *hidden_sizes, self.act_dim], generator)
        self.register_buffer("action_scale", (high - low) / 2.0)
        self.register_buffer("action_bias", (high + low) / 2.0)
        # the same tensors as self.net's layers and the buffers, held in a plain list so that forward
        # does not look each one up through nn.Module.__getattr__ (in-place updates keep them current)
        linears = [m for m in self.net if isinstance(m, nn.Linear)]
        self._tensors = ([(m.weight, m.bias) for m in linears], self.action_bias, self.action_scale)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        r"""$\mu(s) = c + h \odot \tanh(f_\theta(s))$, shape ``(B, act_dim)``.

        $f_\theta$ is ``self.net`` (linear, ReLU, ..., linear), computed layer by layer with the
        functional ops: the same numbers as ``self.net(obs)``, without a module call per layer.
        """
        layers, bias, scale = self._tensors
        h, last = obs, len(layers) - 1
        for i, (weight, b) in enumerate(layers):
            h = F.linear(h, weight, b)
            if i < last:
                h = torch.relu(h)
        return bias + scale * torch.tanh(h)


class EnsembleLinear(nn.Module):
    r"""``K`` independent linear layers applied at once: $x_k W_k + b_k$ for every member.

    Input ``(K, B, n_in)``, output ``(K, B, n_out)``. Each member is initialised like
    `torch.nn.Linear` (uniform in $\pm 1/\sqrt{n_{in}}$), independently.
    """

    def __init__(self, k: int, n_in: int, n_out: int, generator: torch.Generator | None = None) -> None:
        super().__init__()
        self.weight = nn.Parameter(torch.empty(k, n_in, n_out))
        self.bias = nn.Parameter(torch.empty(k, 1, n_out))
        init_uniform_(self.weight, self.bias, n_in, generator)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return torch.baddbmm(self.bias, x, self.weight)


class Critics(nn.Module):
    r"""$K$ action-value networks $Q_1, \dots, Q_K$, evaluated together.

    Args:
        obs_dim: size of the flat observation.
        act_dim: number of action dimensions.
        n_critics: $K$ (1 for DDPG / PER-DDPG, 2 for TD3 / DNPER-DDPG).
        hidden_sizes: widths of the hidden layers of every critic.
        generator: the random generator of the initial weights.
    """

    def __init__(
        self,
        obs_dim: int,
        act_dim: int,
        n_critics: int = 2,
        hidden_sizes: Sequence[int] = (256, 256),
        generator: torch.Generator | None = None,
    ) -> None:
        super().__init__()
        self.n_critics = int(n_critics)
        self.obs_dim = int(obs_dim)
        self.act_dim = int(act_dim)
        sizes = [obs_dim + act_dim, *hidden_sizes, 1]
        self.layers = nn.ModuleList(
            EnsembleLinear(self.n_critics, n_in, n_out, generator) for n_in, n_out in itertools.pairwise(sizes)
        )
        self._tensors = [(layer.weight, layer.bias) for layer in self.layers]  # (see Actor._tensors)

    def forward(self, obs: torch.Tensor, action: torch.Tensor) -> torch.Tensor:
        r"""All $Q_i(s, a)$ at once.

        Args:
            obs: states, ``(B, obs_dim)``.
            action: one action per state ``(B, act_dim)`` shared by all critics, or one per
                critic ``(K, B, act_dim)`` (the target actions of eq. 8-9 carry a different noise
                for each critic).

        Returns:
            ``(K, B)``: row ``i`` is $Q_{i+1}(s, a)$.
        """
        k, batch = self.n_critics, obs.shape[0]
        assert obs.shape == (batch, self.obs_dim), f"obs must be (B, {self.obs_dim}), got {tuple(obs.shape)}"
        if action.ndim == 2:
            assert action.shape == (batch, self.act_dim), f"action must be (B, {self.act_dim})"
            x = torch.cat([obs, action], dim=-1).expand(k, batch, -1)
        else:
            assert action.shape == (k, batch, self.act_dim), f"action must be ({k}, B, {self.act_dim})"
            x = torch.cat([obs.expand(k, batch, -1), action], dim=-1)
        last = len(self._tensors) - 1
        for i, (weight, bias) in enumerate(self._tensors):
            x = torch.baddbmm(bias, x, weight)  # = self.layers[i](x), without the module call
            if i < last:
                x = torch.relu(x)
        return x.squeeze(-1)
