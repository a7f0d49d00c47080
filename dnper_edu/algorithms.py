r"""DDPG, PER-DDPG, TD3 and DNPER-DDPG, composed of the same pieces.

The four algorithms differ only in a handful of choices, so each is an `AlgoSpec`, and one
`Agent` performs the update for all of them. `ALGORITHMS` holds them (a test checks this table
against it):

| algorithm | critics | replay, priority | actor maximises | policy delay | target noise |
|---|---|---|---|---|---|
| ddpg | 1 | uniform | $Q$ | 1 | none |
| per-ddpg | 1 | rank-based, $\lvert\delta\rvert + \varepsilon$ | $Q$ | 1 | none |
| td3 | 2 | uniform | $Q_1$ | 2 | clipped, shared |
| dnper | 2 | rank-based, eq. 14 | $\min(Q_1, Q_2)$ | 1 | clipped, one per critic |

One call of `Agent.update` is one pass of the inner loop of the paper's Table I, one line per
equation: sample a minibatch by rank (eq. 12) with IS weights (eq. 13); compute the targets
(eq. 8, 9, 11); minimise the critic loss (eq. 2); compute the TD errors (eq. 10) and the new
priorities (eq. 14) and write them back; follow the policy gradient (eq. 4); soft-update the
targets (eq. 5-6). Each line calls the one function that computes its equation, the same function
the chapters teach.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, replace
from typing import Any

import numpy as np
import torch

from .config import Config
from .errors import ConfigError, NumericalError
from .losses import actor_loss, critic_loss
from .networks import Actor, Critics
from .priority import dnper_priority, td_priority
from .replay import RankBasedReplay, SortedRankReplay, UniformReplay
from .seeding import torch_generator
from .targets import clipped_target, soft_update, target_actions, td_error, td_target
from .trace import update_trace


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
    "ddpg": AlgoSpec(name="ddpg", n_critics=1, replay="uniform", priority=None, actor_objective="q1",
                     policy_delay=1, target_noise=False, independent_target_noise=False),
    "per-ddpg": AlgoSpec(name="per-ddpg", n_critics=1, replay="rank", priority="td", actor_objective="q1",
                         policy_delay=1, target_noise=False, independent_target_noise=False),
    "td3": AlgoSpec(name="td3", n_critics=2, replay="uniform", priority=None, actor_objective="q1",
                    policy_delay=2, target_noise=True, independent_target_noise=False),
    "dnper": AlgoSpec(name="dnper", n_critics=2, replay="rank", priority="dnper", actor_objective="min",
                      policy_delay=1, target_noise=True, independent_target_noise=True),
}
"""The four algorithms, name -> `AlgoSpec` (the table at the top of this module)."""


def resolve_spec(config: Config) -> AlgoSpec:
    r"""The config's algorithm with its overrides applied, each changing one piece:

    * ``replay``: ``uniform`` drops the priority; ``rank`` on an algorithm without one (ddpg, td3) gives it
      the TD-error priority of PER, $|\delta| + \varepsilon$, unless ``priority`` says otherwise;
    * ``priority``: ``td`` or ``dnper`` (eq. 14), only with rank-based replay;
    * ``actor_objective``, ``policy_delay``: as given.
    """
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
            changes["priority"] = "td"  # PER's priority: rank replay is the one piece that changes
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
        self._actor_params = list(self.actor.parameters())
        scale, bias = self.actor.action_scale, self.actor.action_bias
        self._bounds = ((bias - scale).numpy(), (bias + scale).numpy(), scale.numpy())  # float32, as torch has them
        # eq. (5)-(6) act on both targets at once: theta' <- tau theta + (1 - tau) theta'
        self._target_params = [*self.actor_target.parameters(), *self.critics_target.parameters()]
        self._online_params = [*self.actor.parameters(), *self.critics.parameters()]
        self.generator = torch_generator(config.seed, "target_noise")  # target-policy noise of eq. 8-9
        self.n_updates = 0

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
        r"""One update, the inner loop of the paper's Table I.

        Args:
            buffer: the replay buffer to draw from (and, for rank-based replay, to write priorities to).
            beta: $\beta$ of eq. (13) for this update (the trainer anneals it, `dnper_edu.replay.beta_by_step`).
            trace: also return every intermediate of the update (`dnper_edu.trace`).

        Returns:
            ``critic_loss``, the critic loss of eq. (2) (a float); ``q``, $Q_i(s_j, a_j)$ on the batch, a
            ``(K, B)`` tensor; ``actor_loss``, eq. (4)'s loss as a 0-d tensor, only in an update that moved
            the actor (every ``policy_delay``-th); ``trace``, a dict of NumPy arrays, if ``trace``.
        """
        spec, cfg = self.spec, self.config
        # eq. (12)-(13): M transitions drawn by rank (uniformly for DDPG and TD3), with their IS weights W_j
        batch = buffer.sample(cfg.batch_size, beta)
        with torch.no_grad():
            # eq. (8)-(9): the target actions a'_i = mu'(s') + N_ti (no noise for DDPG: eq. 3)
            a_next = target_actions(
                self.actor_target, batch.next_obs, spec.n_critics,
                cfg.target_noise if spec.target_noise else 0.0, cfg.target_noise_clip,
                spec.independent_target_noise, self.generator,
            )
            q_next = self.critics_target(batch.next_obs, a_next)  # Q'_i(s', a'_i), (K, B)
            # eq. (3) / (8)-(9): y_i = r + gamma (1 - d) Q'_i(s', a'_i)
            y_i = td_target(batch.reward, q_next, batch.terminated, cfg.gamma)
            # eq. (11): y = min_i y_i
            y = clipped_target(y_i)

        # eq. (2): L = (1/M) sum_j W_j sum_i (y_j - Q_i(s_j, a_j))^2, one Adam step of the critics
        q = self.critics(batch.obs, batch.action)
        loss_q = critic_loss(q, y, batch.weights)
        critic_loss_value = loss_q.item()
        if not math.isfinite(critic_loss_value):  # checked before the step: the weights stay finite
            raise NumericalError(f"critic loss became {critic_loss_value} at update {self.n_updates + 1}")
        self.critic_optimizer.zero_grad(set_to_none=True)
        loss_q.backward()
        self.critic_optimizer.step()

        with torch.no_grad():
            # eq. (10): delta = sum_i |y_i - Q_i(s, a)|, each critic against its own target (eq. 7 for one)
            delta = td_error(y_i, q)
            priority = None
            if spec.priority == "dnper":
                priority = dnper_priority(delta, batch.reward, cfg.priority_eps).numpy()  # eq. (14)
            elif spec.priority == "td":
                priority = td_priority(delta, cfg.priority_eps).numpy()  # PER: |delta| + eps
        if priority is not None:  # Table I: "update the priority of sample data j"
            try:
                buffer.update_priorities(batch.indices, priority)
            except FloatingPointError:
                raise NumericalError(f"priority became NaN or infinite at update {self.n_updates + 1}") from None

        self.n_updates += 1
        loss_pi = None
        if self.n_updates % spec.policy_delay == 0:
            # eq. (4): the actor climbs Q_1 (DDPG, TD3) or min(Q_1, Q_2) (DNPER-DDPG) at a = mu(s)
            loss_pi = actor_loss(self.critics(batch.obs, self.actor(batch.obs)), spec.actor_objective)
            self.actor_optimizer.zero_grad(set_to_none=True)
            loss_pi.backward(inputs=self._actor_params)  # the chain rule of eq. (4); the critics untouched
            self.actor_optimizer.step()
            # eq. (5)-(6): theta' <- tau theta + (1 - tau) theta', for the target actor and critics
            soft_update(self._target_params, self._online_params, cfg.tau)

        # tensors, turned into numbers only when someone reads them (logging every log_every updates)
        out: dict[str, Any] = {"critic_loss": critic_loss_value, "q": q.detach()}
        if loss_pi is not None:
            out["actor_loss"] = loss_pi.detach()
        if trace:
            out["trace"] = update_trace(spec, self.n_updates, beta, cfg.gamma, batch, a_next, q_next, y_i, y,
                                        q.detach(), delta, priority, critic_loss_value,
                                        None if loss_pi is None else loss_pi.item())
        return out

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
        self.generator.set_state(state["generator"])
        self.n_updates = int(state["n_updates"])
