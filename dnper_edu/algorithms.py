r"""DDPG, PER-DDPG, TD3 and DNPER-DDPG, composed of the same pieces.

The four algorithms differ only in a handful of choices, so each is an `AlgoSpec`, and one
`Agent` performs the update for all of them:

| algorithm | critics | target | replay, priority | actor maximises | delay | target noise |
|---|---|---|---|---|---|---|
| ddpg | 1 | eq. 3 | uniform | $Q$ | 1 | none |
| per-ddpg | 1 | eq. 3 | rank-based, $\lvert\delta\rvert$ | $Q$ | 1 | none |
| td3 | 2 | min of twin targets | uniform | $Q_1$ | 2 | clipped, shared |
| dnper | 2 | eq. 8, 9, 11 | rank-based, eq. 14 | $\min(Q_1, Q_2)$ | 1 | eq. 8-9, independent |

One call of `Agent.update` is one pass of the inner loop of the paper's Table I: sample a
minibatch by priority (eq. 12) with IS weights (eq. 13); compute the targets (eq. 8, 9, 11); the
TD errors (eq. 10) and new priorities (eq. 14), and write them back; minimise the critic loss
(eq. 2); follow the policy gradient (eq. 4); soft-update the targets (eq. 5-6).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Callable
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import torch

from .config import Config
from .errors import ConfigError, NumericalError
from .losses import actor_loss, critic_loss
from .networks import Actor, Critics
from .optim import AdamStep, zero_grad
from .priority import dnper_priority, priority_from_targets, td_priority
from .replay import RankBasedReplay, SortedRankReplay, UniformReplay
from .seeding import torch_generator
from .targets import Array, clipped_target, soft_update, target_actions, td_error, td_target


@dataclass(frozen=True)
class AlgoSpec:
    """The choices that make an algorithm out of the shared pieces."""

    name: str
    """The algorithm's name: ddpg, per-ddpg, td3 or dnper."""
    n_critics: int
    r"""$K$, the number of critics: 1 (DDPG, PER-DDPG) or 2 (TD3, DNPER-DDPG)."""
    replay: str
    """``"uniform"`` or ``"rank"`` (rank-based prioritized replay, eq. 12-13)."""
    priority: str | None
    r"""``None`` (uniform replay), ``"td"`` ($|\delta| + \varepsilon$) or ``"dnper"`` (eq. 14)."""
    actor_objective: str
    r"""What the actor maximises (eq. 4): ``"q1"`` or ``"min"`` ($\min(Q_1, Q_2)$)."""
    policy_delay: int
    """Critic updates per actor (and target) update: 1, or 2 for TD3."""
    target_noise: bool
    r"""Whether the target actions carry the clipped noise $N_t$ of eq. 8-9 (target-policy smoothing)."""
    independent_target_noise: bool
    """One draw per critic (DNPER-DDPG, eq. 8-9) or one shared by both (TD3)."""


ALGORITHMS: dict[str, AlgoSpec] = {
    "ddpg": AlgoSpec("ddpg", 1, "uniform", None, "q1", 1, False, False),
    "per-ddpg": AlgoSpec("per-ddpg", 1, "rank", "td", "q1", 1, False, False),
    "td3": AlgoSpec("td3", 2, "uniform", None, "q1", 2, True, False),
    "dnper": AlgoSpec("dnper", 2, "rank", "dnper", "min", 1, True, True),
}
r"""The four algorithms, name -> `AlgoSpec`:

| name | critics | replay | priority | actor maximises | policy delay | target noise |
|---|---|---|---|---|---|---|
| ddpg | 1 | uniform | - | $Q$ | 1 | none |
| per-ddpg | 1 | rank-based | $\lvert\delta\rvert + \varepsilon$ | $Q$ | 1 | none |
| td3 | 2 | uniform | - | $Q_1$ | 2 | clipped, shared |
| dnper | 2 | rank-based | eq. 14 | $\min(Q_1, Q_2)$ | 1 | clipped, one per critic |
"""


def resolve_spec(config: Config) -> AlgoSpec:
    """The config's algorithm with its overrides (``replay``, ``priority``, ...) applied."""
    if config.algo not in ALGORITHMS:
        raise ConfigError(
            f"algo {config.algo!r} is not built here: dnper-edu train runs it with Stable-Baselines3 "
            '(pip install "dnper-edu[compare]"), and it has no update to trace'
        )
    spec = ALGORITHMS[config.algo]
    changes: dict[str, Any] = {}
    if config.replay is not None:
        changes["replay"] = config.replay
        if config.replay == "uniform":
            changes["priority"] = None
        elif spec.priority is None:
            changes["priority"] = "dnper" if spec.n_critics == 2 else "td"
    if config.priority is not None:
        changes["priority"] = config.priority
    if config.actor_objective is not None:
        changes["actor_objective"] = config.actor_objective
    if config.policy_delay is not None:
        changes["policy_delay"] = config.policy_delay
    spec = replace(spec, **changes)
    if spec.priority is not None and spec.replay == "uniform":
        replay = "replay uniform" if config.replay == "uniform" else f"algo {config.algo} (uniform replay)"
        raise ConfigError(
            f"priority {config.priority} needs rank-based replay, but {replay} has none: "
            "drop the priority or set replay rank"
        )
    return spec


def make_replay(spec: AlgoSpec, config: Config, obs_dim: int, act_dim: int, seed: int | None = None) -> UniformReplay:
    """The replay buffer an algorithm uses; ``seed`` seeds its sampler."""
    if spec.replay == "rank":
        kind = {"indexed": RankBasedReplay, "sorted": SortedRankReplay}[config.rank_sampler]
        return kind(config.buffer_size, obs_dim, act_dim, alpha=config.alpha, seed=seed)
    return UniformReplay(config.buffer_size, obs_dim, act_dim, seed=seed)


class Agent:
    r"""An actor, its critics, their target networks and optimisers, and the update rule.

    Args:
        spec: which algorithm (see `ALGORITHMS`).
        config: the run's settings (learning rates, $\gamma$, $\tau$, noises, ...).
        obs_dim: observation size.
        action_low: per-dimension lower action bounds, shape ``(act_dim,)``.
        action_high: per-dimension upper action bounds, shape ``(act_dim,)``.
    """

    def __init__(
        self,
        spec: AlgoSpec,
        config: Config,
        obs_dim: int,
        action_low: np.ndarray,
        action_high: np.ndarray,
    ) -> None:
        self.spec = spec
        self.config = config
        init = torch_generator(config.seed, "networks")  # the initial weights: the run's own stream
        self.actor = Actor(obs_dim, action_low, action_high, config.hidden_sizes, generator=init)
        self.critics = Critics(obs_dim, self.actor.act_dim, spec.n_critics, config.hidden_sizes, generator=init)
        self.actor_target = copy.deepcopy(self.actor).requires_grad_(False)
        self.critics_target = copy.deepcopy(self.critics).requires_grad_(False)
        self.actor_optimizer = torch.optim.Adam(self.actor.parameters(), lr=config.actor_lr, fused=True)
        self.critic_optimizer = torch.optim.Adam(self.critics.parameters(), lr=config.critic_lr, fused=True)
        # optimizer.zero_grad() / .step(), the same numbers without their per-call bookkeeping (optim.py);
        # textbook = True calls the optimisers' own methods and computes eq. 10 and 14 on tensors (a test
        # shows both paths train alike, bit for bit)
        self.textbook = False
        self._adam_steps = {id(o): AdamStep(o) for o in (self.actor_optimizer, self.critic_optimizer)}
        self._actor_params = list(self.actor.parameters())
        scale, bias = self.actor.action_scale, self.actor.action_bias
        self._bounds = ((bias - scale).numpy(), (bias + scale).numpy(), scale.numpy())  # float32, as torch has them
        # eq. (5)-(6) act on both targets at once: theta' <- tau theta + (1 - tau) theta'
        self._target_params = [*self.actor_target.parameters(), *self.critics_target.parameters()]
        self._online_params = [*self.actor.parameters(), *self.critics.parameters()]
        self.generator = torch_generator(config.seed, "target_noise")  # target-policy noise of eq. 8-9
        self.n_updates = 0
        self.priority_fn: Callable[[Array, Array], Array] | None = {
            None: None,
            "td": lambda delta, reward: td_priority(delta, config.priority_eps),
            "dnper": lambda delta, reward: dnper_priority(delta, reward, config.priority_eps),
        }[spec.priority]

    # -- acting -----------------------------------------------------------------------------
    def act(self, obs: np.ndarray, noise: np.ndarray | None = None) -> np.ndarray:
        r"""Eq. (1): $a_t = \mu(s_t) + \mathcal{N}_t$, clipped to the bounds.

        ``noise`` is in the normalised space (units of the action half-range); ``None`` gives the
        deterministic policy used for evaluation.
        """
        with torch.inference_mode():
            action = self.actor(torch.as_tensor(obs, dtype=torch.float32).unsqueeze(0))[0].numpy()
        if noise is None:
            return action
        # the same float32 arithmetic as in torch, in numpy: one tiny array, no torch calls
        low, high, scale = self._bounds
        return np.clip(action + scale * np.asarray(noise, dtype=np.float32), low, high)

    # -- learning ---------------------------------------------------------------------------
    def update(self, buffer: UniformReplay, beta: float = 1.0, trace: bool = False) -> dict[str, Any]:
        r"""One update of Table I's inner loop. Returns scalar metrics, plus every intermediate
        of this update (``"trace"``) if ``trace`` is true.
        """
        spec, cfg = self.spec, self.config
        batch = buffer.sample(cfg.batch_size, beta)  # eq. (12), (13)
        with torch.no_grad():
            a_next = target_actions(  # mu'(s') + N_t1, N_t2
                self.actor_target, batch.next_obs, spec.n_critics,
                cfg.target_noise if spec.target_noise else 0.0, cfg.target_noise_clip,
                spec.independent_target_noise, self.generator,
            )
            q_next = self.critics_target(batch.next_obs, a_next)  # Q'_i(s', a'_i), (K, B)
            y_i = td_target(batch.reward, q_next, batch.terminated, cfg.gamma)  # eq. (3) / (8)-(9)
            y = clipped_target(y_i)  # eq. (11)

        q = self.critics(batch.obs, batch.action)  # Q_i(s, a), (K, B)
        loss_q = critic_loss(q, y, batch.weights)  # eq. (2), IS-weighted
        critic_loss_value = loss_q.item()
        if not math.isfinite(critic_loss_value):  # checked before the step: weights stay finite
            raise NumericalError(f"critic loss became {critic_loss_value} at update {self.n_updates + 1}")
        self._zero_grad(self.critic_optimizer)
        loss_q.backward()
        self._step(self.critic_optimizer)

        priority = None
        if self.priority_fn is not None:
            if self.textbook:
                with torch.no_grad():
                    delta = td_error(y_i, q.detach())  # eq. (10)
                    priority = self.priority_fn(delta, batch.reward).numpy()  # eq. (14) or |delta| + eps
            else:  # the same equations in one compiled call on NumPy views of the same tensors: the same numbers
                priority = priority_from_targets(y_i.numpy(), q.detach().numpy(), batch.reward.numpy(),
                                                 cfg.priority_eps, spec.priority == "dnper")
            try:
                buffer.update_priorities(batch.indices, priority)
            except FloatingPointError:
                raise NumericalError(f"priority became NaN or infinite at update {self.n_updates + 1}") from None

        self.n_updates += 1
        loss_pi = None
        if self.n_updates % spec.policy_delay == 0:
            q_pi = self.critics(batch.obs, self.actor(batch.obs))  # Q_i(s, mu(s))
            loss_pi = actor_loss(q_pi, spec.actor_objective)  # eq. (4)
            self._zero_grad(self.actor_optimizer)
            loss_pi.backward(inputs=self._actor_params)  # chain rule of eq. (4); critics untouched
            self._step(self.actor_optimizer)
            soft_update(self._target_params, self._online_params, cfg.tau)  # eq. (5), (6)

        # tensors, turned into numbers only when someone reads them (logging every log_every updates)
        out: dict[str, Any] = {"critic_loss": critic_loss_value, "q": q.detach()}
        if loss_pi is not None:
            out["actor_loss"] = loss_pi.detach()
        if trace:
            out["trace"] = self._trace(batch, beta, y_i, y, q.detach(), priority, out)
        return out

    def _zero_grad(self, optimizer: torch.optim.Optimizer) -> None:
        if self.textbook:
            optimizer.zero_grad(set_to_none=True)
        else:
            zero_grad(self._adam_steps[id(optimizer)].params)

    def _step(self, optimizer: torch.optim.Optimizer) -> None:
        if self.textbook:
            optimizer.step()
        else:
            self._adam_steps[id(optimizer)]()

    def _trace(self, batch, beta, y_i, y, q, priority, losses) -> dict[str, Any]:
        """Every named intermediate of one update, as numpy arrays (``None`` where not used)."""
        two = self.spec.n_critics == 2
        delta = td_error(y_i, q)
        return {
            "update": self.n_updates,
            "algo": self.spec.name,
            "beta": beta,
            "indices": batch.indices.copy(),
            "ranks": None if batch.ranks is None else batch.ranks.copy(),
            "probabilities": None if batch.probabilities is None else batch.probabilities.copy(),
            "uniforms": None if batch.uniforms is None else batch.uniforms.copy(),
            "weights": None if batch.weights is None else batch.weights.numpy().copy(),
            "reward": batch.reward.numpy().copy(),
            "terminated": batch.terminated.numpy().copy(),
            "y1": y_i[0].numpy().copy(),
            "y2": y_i[1].numpy().copy() if two else None,
            "y": y.numpy().copy(),
            "q1": q[0].numpy().copy(),
            "q2": q[1].numpy().copy() if two else None,
            "delta": delta.numpy().copy(),
            "priority": None if priority is None else priority.copy(),
            "critic_loss": losses["critic_loss"],
            "actor_loss": None if losses.get("actor_loss") is None else losses["actor_loss"].item(),
        }

    @torch.no_grad()
    def q_values(self, obs: np.ndarray, action: np.ndarray) -> np.ndarray:
        """$Q_i(s, a)$ of every critic for arrays of states and actions, shape ``(K, N)``."""
        return self.critics(
            torch.as_tensor(obs, dtype=torch.float32), torch.as_tensor(action, dtype=torch.float32)
        ).numpy()

    # -- checkpointing ------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        return {
            "actor": self.actor.state_dict(),
            "critics": self.critics.state_dict(),
            "actor_target": self.actor_target.state_dict(),
            "critics_target": self.critics_target.state_dict(),
            "actor_optimizer": self.actor_optimizer.state_dict(),
            "critic_optimizer": self.critic_optimizer.state_dict(),
            "generator": self.generator.get_state(),
            "n_updates": self.n_updates,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.actor.load_state_dict(state["actor"])
        self.critics.load_state_dict(state["critics"])
        self.actor_target.load_state_dict(state["actor_target"])
        self.critics_target.load_state_dict(state["critics_target"])
        self.actor_optimizer.load_state_dict(state["actor_optimizer"])
        self.critic_optimizer.load_state_dict(state["critic_optimizer"])
        for step in self._adam_steps.values():
            step.reset()
        self.generator.set_state(state["generator"])
        self.n_updates = int(state["n_updates"])
