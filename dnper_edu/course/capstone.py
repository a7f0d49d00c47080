r"""Chapter 7, DNPER-DDPG from scratch: checks that run your code and the library's from the same state.

You write, in this order,

1. a rank-based replay buffer (`check_replay`): ring storage, new transitions at the maximum
   priority, the stratified draw of eq. 12, the weights of eq. 13, priorities written back;
2. the targets of eq. 8, 9 and 11 with independent target noise (`check_targets`);
3. one whole update (`check_update`): critic loss with IS weights (eq. 2), the priorities of eq. 10
   and 14, the actor loss on $\min(Q_1, Q_2)$ (eq. 4), the soft updates (eq. 5, 6);
4. then train your agent on Pendulum-v1 (`train_from_scratch`) and compare it with the library's.

Each check builds the library's object and yours from the same buffer contents, the same generator
state and the same network weights, runs both, and compares every intermediate in the order they
are computed: it names the *first* number that differs, where, and by how much. The solutions are
at the end of this module (`SolutionRankReplay`, `solution_targets`, `solution_update`).

What your code must match exactly (the library's choices, so that the numbers can agree):

* ``buffer.priority`` holds the priority of every slot (shape ``(capacity,)``); a new transition gets
  ``np.nextafter(max_priority, np.inf)``, where ``max_priority`` starts at 1 and is the largest
  priority ever written; ranks order slots by priority, highest first, ties by slot, lowest first;
* ``sample(batch_size, beta, rng)`` draws ``rng.random(batch_size)`` once: $u_k = (k + U_k)/M$;
  rank of segment $k$: the first rank whose cumulative $\sum_{i \le k} i^{-\alpha}$ exceeds
  $u_k \sum_{i \le S} i^{-\alpha}$; it returns a dict with ``indices``, ``ranks`` (1-based),
  ``probabilities``, ``weights`` and the transitions' ``obs``, ``action``, ``reward``, ``next_obs``,
  ``terminated``;
* ``update_priorities(indices, priorities)``: a slot drawn several times gets the mean of its copies;
* the target noise of both critics is drawn at once, ``torch.randn(2, B, act_dim, generator=g)``.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from ..algorithms import ALGORITHMS, Agent
from ..config import Config
from ..replay import SortedRankReplay
from ..seeding import numpy_generator
from ..targets import clipped_target, target_actions, td_target


def _first_difference(pairs: list[tuple[str, Any, Any]], atol: float = 1e-5) -> str | None:
    """The first named quantity where yours differs from the library's, described in one line."""
    for name, mine, ref in pairs:
        if mine is None:
            return f"{name}: yours is missing (None)"
        a = np.asarray(mine.detach() if isinstance(mine, torch.Tensor) else mine, dtype=np.float64)
        b = np.asarray(ref.detach() if isinstance(ref, torch.Tensor) else ref, dtype=np.float64)
        if a.shape != b.shape:
            return f"{name}: shape {a.shape}, the library's {b.shape}"
        if not np.allclose(a, b, atol=atol, rtol=1e-5):
            i = int(np.argmax(np.abs(a - b)))
            where = f" at position {np.unravel_index(i, a.shape)}" if a.ndim else ""
            return (f"{name} differs first{where}: yours {a.flat[i]:.6g}, the library's {b.flat[i]:.6g} "
                    f"(largest difference {np.abs(a - b).max():.3g})")
    return None


def _verdict(what: str, problem: str | None) -> bool:
    print(f"correct: {what}" if problem is None else f"not yet: {what}: {problem}")
    return problem is None


# -- 1. the replay buffer -----------------------------------------------------------------------
def _transition(i: int) -> tuple[np.ndarray, np.ndarray, float, np.ndarray, bool]:
    obs = np.array([np.cos(i), np.sin(i), 0.1 * i], dtype=np.float32)
    return obs, np.array([0.1 * (i % 7) - 0.3], dtype=np.float32), float(-(i % 5)), obs + 0.5, i % 9 == 8


def check_replay(make_buffer: Callable[[int, int, int, float], Any], seed: int = 3) -> bool:
    """``make_buffer(capacity, obs_dim, act_dim, alpha)`` builds your buffer; a scripted sequence of
    adds (past the capacity: the ring overwrites), samples and priority updates (with negative, tied and
    duplicate-slot priorities) runs on it and on the library's `SortedRankReplay`."""
    capacity, alpha, batch = 12, 0.7, 6
    try:
        mine = make_buffer(capacity, 3, 1, alpha)
    except NotImplementedError:
        print("not done yet: the replay buffer (the stub still raises NotImplementedError)")
        return False
    ref = SortedRankReplay(capacity, 3, 1, alpha=alpha, seed=seed)
    rng = np.random.default_rng(seed)  # advances exactly like the library's own generator
    values = np.random.default_rng(seed + 1)
    added = 0
    script = ["add"] * 7 + ["sample"] * 3 + ["add"] * 3 + ["sample"] * 2 + ["add"] * 6 + ["sample"] * 4
    try:
        for n, op in enumerate(script):
            if op == "add":
                slots = (mine.add(*_transition(added)), ref.add(*_transition(added)))
                added += 1
                if slots[0] != slots[1]:
                    return _verdict("replay buffer", f"step {n}: add returned slot {slots[0]}, the library {slots[1]}")
                continue
            beta = 0.4 + 0.1 * n / len(script)
            b_ref = ref.sample(batch, beta)
            b_mine = mine.sample(batch, beta, rng)
            problem = _first_difference([
                (f"batch {n}: indices (slots)", b_mine.get("indices"), b_ref.indices),
                (f"batch {n}: ranks", b_mine.get("ranks"), b_ref.ranks),
                (f"batch {n}: P(j) (eq. 12)", b_mine.get("probabilities"), b_ref.probabilities),
                (f"batch {n}: W_j (eq. 13)", b_mine.get("weights"), b_ref.weights),
                (f"batch {n}: rewards of the drawn slots", b_mine.get("reward"), b_ref.reward),
                (f"batch {n}: next_obs of the drawn slots", b_mine.get("next_obs"), b_ref.next_obs),
            ])
            if problem:
                return _verdict("replay buffer", problem)
            # new priorities: negative, with ties, and different values for copies of one slot
            new = np.round(values.normal(0, 3, batch), 1)
            new[::3] = -1.0
            mine.update_priorities(np.asarray(b_ref.indices).copy(), new.copy())
            ref.update_priorities(b_ref.indices, new)
            problem = _first_difference([(f"after batch {n}: priorities of the stored slots",
                                          np.asarray(mine.priority)[: ref.size], ref.priority[: ref.size])])
            if problem:
                return _verdict("replay buffer", problem)
    except NotImplementedError:
        print("not done yet: the replay buffer (a method still raises NotImplementedError)")
        return False
    return _verdict("replay buffer (ring, max priority, eq. 12 draw, eq. 13 weights, write-back)", None)


# -- 2. the targets -----------------------------------------------------------------------------
def _agent(seed: int = 0) -> tuple[Agent, Config]:
    config = Config(algo="dnper", hidden_sizes=(16, 16), batch_size=8, learning_starts=8, seed=seed)
    return Agent(ALGORITHMS["dnper"], config, 3, np.array([-2.0]), np.array([2.0])), config


def _filled_buffer(config: Config, n: int = 40) -> SortedRankReplay:
    buffer = SortedRankReplay(64, 3, 1, alpha=config.alpha, seed=config.seed + 11)
    for i in range(n):
        buffer.add(*_transition(i))
    return buffer


def check_targets(fn: Callable[..., tuple[torch.Tensor, torch.Tensor, torch.Tensor]]) -> bool:
    """``fn(reward, next_obs, terminated, actor_target, critics_target, gamma, noise_std, noise_clip,
    generator)`` returns ``(y1, y2, y)``, each of shape ``(B,)`` (eq. 8, 9, 11)."""
    agent, cfg = _agent()
    batch = _filled_buffer(cfg).sample(16, 0.5)
    assert batch.terminated.sum() > 0, "the check needs a terminal transition in its batch"
    g_mine, g_ref = torch.Generator().manual_seed(5), torch.Generator().manual_seed(5)
    with torch.no_grad():
        a_next = target_actions(agent.actor_target, batch.next_obs, 2, cfg.target_noise, cfg.target_noise_clip,
                                True, g_ref)
        y_i = td_target(batch.reward, agent.critics_target(batch.next_obs, a_next), batch.terminated, cfg.gamma)
        y = clipped_target(y_i)
        try:
            mine = fn(batch.reward, batch.next_obs, batch.terminated, agent.actor_target, agent.critics_target,
                      cfg.gamma, cfg.target_noise, cfg.target_noise_clip, g_mine)
        except NotImplementedError:
            print("not done yet: the targets (the stub still raises NotImplementedError)")
            return False
    if not isinstance(mine, tuple) or len(mine) != 3:
        return _verdict("targets", "return the tuple (y1, y2, y)")
    return _verdict("targets (eq. 8, 9, 11)", _first_difference([
        ("y1 (eq. 8)", mine[0], y_i[0]), ("y2 (eq. 9)", mine[1], y_i[1]), ("y (eq. 11)", mine[2], y)]))


# -- 3. one whole update ------------------------------------------------------------------------
@dataclass
class Nets:
    """What an update works on: the four networks and the two optimisers (the library's objects)."""

    actor: torch.nn.Module
    critics: torch.nn.Module
    actor_target: torch.nn.Module
    critics_target: torch.nn.Module
    actor_optimizer: torch.optim.Optimizer
    critic_optimizer: torch.optim.Optimizer


def nets_of(agent: Agent) -> Nets:
    return Nets(agent.actor, agent.critics, agent.actor_target, agent.critics_target, agent.actor_optimizer,
                agent.critic_optimizer)


UPDATE_KEYS = ("y1", "y2", "y", "q1", "q2", "critic_loss", "delta", "priority", "actor_loss")


def check_update(fn: Callable[[Nets, Any, Config, torch.Generator], dict[str, Any]]) -> bool:
    """``fn(nets, batch, config, generator)`` performs one DNPER-DDPG update in place and returns the
    numbers it computed: ``y1``, ``y2``, ``y``, ``q1``, ``q2``, ``critic_loss``, ``delta``, ``priority``,
    ``actor_loss``. It is compared with `dnper_edu.algorithms.Agent.update` from the same state, number
    by number and then weight by weight."""
    agent, cfg = _agent(seed=1)
    buffer = _filled_buffer(cfg, 48)
    for _ in range(3):  # a few real updates first: the optimisers have state, the targets lag
        agent.update(buffer, 0.6)
    # the two critics must disagree in both directions on the batch, or an actor trained on Q1 alone
    # could not be told from one trained on min(Q1, Q2): centre Q2 on Q1 through its last bias
    probe = copy.deepcopy(buffer).sample(cfg.batch_size, 0.6)
    with torch.no_grad():
        q_pi = agent.critics(probe.obs, agent.actor(probe.obs))
        agent.critics.layers[-1].bias[1] += (q_pi[0] - q_pi[1]).median()
        q_pi = agent.critics(probe.obs, agent.actor(probe.obs))
    assert (q_pi[0] < q_pi[1]).any() and (q_pi[0] > q_pi[1]).any(), "the check's critics must disagree both ways"
    ref_agent, ref_buffer = copy.deepcopy(agent), copy.deepcopy(buffer)
    my_agent, my_buffer = copy.deepcopy(agent), copy.deepcopy(buffer)
    ref_agent.textbook = True
    trace = ref_agent.update(ref_buffer, 0.6, trace=True)["trace"]
    batch = my_buffer.sample(cfg.batch_size, 0.6)
    try:
        mine = fn(nets_of(my_agent), batch, cfg, my_agent.generator)
    except NotImplementedError:
        print("not done yet: the update (the stub still raises NotImplementedError)")
        return False
    if not isinstance(mine, dict):
        return _verdict("update", "return a dict of the numbers you computed: " + ", ".join(UPDATE_KEYS))
    pairs = [(f"{key}", mine.get(key), trace[key]) for key in UPDATE_KEYS]
    for part in ("critics", "actor", "critics_target", "actor_target"):
        mine_p = dict(getattr(my_agent, part).named_parameters())
        for name, p in getattr(ref_agent, part).named_parameters():
            pairs.append((f"{part}.{name} after the update", mine_p[name], p))
    return _verdict("one update (eq. 2, 4, 5-6, 8-14)", _first_difference(pairs))


# -- 4. train it ----------------------------------------------------------------------------------
def train_from_scratch(make_buffer: Callable[[int, int, int, float], Any],
                       update: Callable[[Nets, Any, Config, torch.Generator], dict[str, Any]],
                       config: Config) -> list[tuple[int, float]]:
    """Train on ``config.env_id`` with your buffer and your update (the library's networks, noise and
    environment); returns ``(step, episode return)`` for every episode. The loop is Table I of the paper,
    written out plainly: read it."""
    from ..envs import env_info, make_env
    from ..noise import make_noise
    from ..replay import beta_by_step
    from ..seeding import episode_seed, seed_sequence, torch_generator

    env = make_env(config.env_id)
    info = env_info(config.env_id, env)
    agent = Agent(ALGORITHMS["dnper"], config, info.obs_dim, info.action_low, info.action_high)
    nets = nets_of(agent)
    generator = torch_generator(config.seed, "target_noise")
    buffer = make_buffer(config.buffer_size, info.obs_dim, info.act_dim, config.alpha)
    noise = make_noise(config.noise, info.act_dim, config.noise_sigma, config.ou_theta, config.ou_dt,
                       seed=seed_sequence(config.seed, "exploration"))
    warmup, sampler = numpy_generator(config.seed, "warmup"), numpy_generator(config.seed, "replay")
    returns: list[tuple[int, float]] = []
    episode, obs, total = 0, env.reset(seed=episode_seed(config.seed, "episodes", 0))[0], 0.0
    noise.reset()
    for step in range(1, config.total_steps + 1):
        if step <= config.learning_starts:
            action = warmup.uniform(info.action_low, info.action_high).astype(np.float32)
        else:
            action = agent.act(obs, noise())  # eq. 1
        next_obs, reward, terminated, truncated, _ = env.step(action)
        buffer.add(obs, action, float(reward), next_obs, terminated)
        obs, total = next_obs, total + float(reward)
        if step > config.learning_starts:
            beta = beta_by_step(step, config.total_steps, config.beta0)
            batch = _as_batch(buffer.sample(config.batch_size, beta, sampler))
            out = update(nets, batch, config, generator)
            buffer.update_priorities(np.asarray(batch.indices), np.asarray(out["priority"], dtype=np.float64))
        if terminated or truncated:
            returns.append((step, total))
            episode += 1
            obs, total = env.reset(seed=episode_seed(config.seed, "episodes", episode))[0], 0.0
            noise.reset()
    return returns


@dataclass
class _Batch:
    obs: torch.Tensor
    action: torch.Tensor
    reward: torch.Tensor
    next_obs: torch.Tensor
    terminated: torch.Tensor
    indices: np.ndarray
    weights: torch.Tensor
    ranks: np.ndarray
    probabilities: np.ndarray


def _as_batch(d: dict[str, Any]) -> _Batch:
    """A buffer's sample dict as tensors with the library's shapes."""
    t = {k: torch.as_tensor(np.asarray(d[k]), dtype=torch.float32) for k in ("obs", "action", "reward", "next_obs",
                                                                             "terminated", "weights")}
    return _Batch(t["obs"], t["action"], t["reward"].reshape(-1), t["next_obs"], t["terminated"].reshape(-1),
                  np.asarray(d["indices"]), t["weights"].reshape(-1), np.asarray(d["ranks"]),
                  np.asarray(d["probabilities"]))


# -- solutions ------------------------------------------------------------------------------------
class SolutionRankReplay:
    """One way to write step 1: sort, then draw (the library's `SortedRankReplay`, written out)."""

    def __init__(self, capacity: int, obs_dim: int, act_dim: int, alpha: float) -> None:
        self.capacity, self.alpha = capacity, alpha
        self.obs = np.zeros((capacity, obs_dim), np.float32)
        self.action = np.zeros((capacity, act_dim), np.float32)
        self.reward = np.zeros(capacity, np.float32)
        self.next_obs = np.zeros((capacity, obs_dim), np.float32)
        self.terminated = np.zeros(capacity, np.float32)
        self.priority = np.zeros(capacity)
        self.max_priority = 1.0
        self.size = self.pos = 0

    def add(self, obs, action, reward, next_obs, terminated) -> int:
        slot = self.pos
        self.obs[slot], self.action[slot], self.reward[slot] = obs, action, reward
        self.next_obs[slot], self.terminated[slot] = next_obs, float(terminated)
        self.max_priority = float(np.nextafter(self.max_priority, np.inf))  # the newest is strictly first
        self.priority[slot] = self.max_priority
        self.pos, self.size = (self.pos + 1) % self.capacity, min(self.size + 1, self.capacity)
        return slot

    def sample(self, batch_size: int, beta: float, rng: np.random.Generator) -> dict[str, Any]:
        n = self.size
        order = np.lexsort((np.arange(n), -self.priority[:n]))  # rank 1 first, ties by slot
        d_alpha = np.arange(1, n + 1, dtype=np.float64) ** -self.alpha
        cum = np.cumsum(d_alpha)
        u = (np.arange(batch_size) + rng.random(batch_size)) / batch_size  # one draw per segment
        rank_index = np.minimum(np.searchsorted(cum, u * cum[-1], side="right"), n - 1)
        probabilities = (rank_index + 1.0) ** -self.alpha / cum[-1]  # eq. 12
        weights = (n * probabilities) ** -beta
        weights = weights / weights.max()  # eq. 13, normalised
        idx = order[rank_index]
        return {"indices": idx, "ranks": rank_index + 1, "probabilities": probabilities, "weights": weights,
                "obs": self.obs[idx], "action": self.action[idx], "reward": self.reward[idx],
                "next_obs": self.next_obs[idx], "terminated": self.terminated[idx]}

    def update_priorities(self, indices: np.ndarray, priorities: np.ndarray) -> None:
        for slot in np.unique(indices):
            copies = priorities[indices == slot]
            self.priority[slot] = copies.sum() / copies.size  # the mean of the copies
        self.max_priority = max(self.max_priority, float(self.priority[np.unique(indices)].max()))


def solution_targets(reward, next_obs, terminated, actor_target, critics_target, gamma, noise_std, noise_clip,
                     generator):
    """One way to write step 2: eq. 8 and 9 with independent clipped noise, then eq. 11."""
    action = actor_target(next_obs)
    scale, bias = actor_target.action_scale, actor_target.action_bias
    noise = (torch.randn(2, *action.shape, generator=generator) * noise_std).clamp(-noise_clip, noise_clip) * scale
    a_next = torch.clamp(action + noise, bias - scale, bias + scale)  # (2, B, act_dim): one per critic
    q_next = critics_target(next_obs, a_next)  # (2, B)
    y_i = reward + gamma * (1.0 - terminated) * q_next
    return y_i[0], y_i[1], torch.minimum(y_i[0], y_i[1])


def solution_update(nets: Nets, batch: Any, config: Config, generator: torch.Generator) -> dict[str, Any]:
    """One way to write step 3: one DNPER-DDPG update, in the library's order."""
    with torch.no_grad():
        y1, y2, y = solution_targets(batch.reward, batch.next_obs, batch.terminated, nets.actor_target,
                                     nets.critics_target, config.gamma, config.target_noise,
                                     config.target_noise_clip, generator)
    q = nets.critics(batch.obs, batch.action)  # (2, B)
    loss_q = (batch.weights * ((y - q) ** 2).sum(dim=0)).mean()  # eq. 2, IS-weighted, both critics on y
    nets.critic_optimizer.zero_grad()
    loss_q.backward()
    nets.critic_optimizer.step()
    with torch.no_grad():
        delta = (y1 - q[0]).abs() + (y2 - q[1]).abs()  # eq. 10: each critic against its own target
        priority = delta + batch.reward + config.priority_eps  # eq. 14
    q_pi = nets.critics(batch.obs, nets.actor(batch.obs))
    loss_pi = -torch.minimum(q_pi[0], q_pi[1]).mean()  # eq. 4 on min(Q1, Q2)
    nets.actor_optimizer.zero_grad()
    loss_pi.backward(inputs=list(nets.actor.parameters()))
    nets.actor_optimizer.step()
    with torch.no_grad():  # eq. 5-6
        for target, source in ((nets.actor_target, nets.actor), (nets.critics_target, nets.critics)):
            for t, s in zip(target.parameters(), source.parameters(), strict=True):
                t.mul_(1 - config.tau).add_(config.tau * s)
    return {"y1": y1, "y2": y2, "y": y, "q1": q[0].detach(), "q2": q[1].detach(), "critic_loss": loss_q.item(),
            "delta": delta, "priority": priority, "actor_loss": loss_pi.item()}


__all__ = [
    "Nets", "SolutionRankReplay", "check_replay", "check_targets", "check_update", "nets_of", "solution_targets",
    "solution_update", "train_from_scratch",
]
