r"""Chapter 7, DNPER-DDPG from scratch: checks that run your code and the library's from the same state.

You write, in this order,

1. a rank-based replay buffer (`check_replay`): ring storage, new transitions at the maximum
   priority, the stratified draw of eq. 12, the weights of eq. 13, priorities written back;
2. the targets of eq. 8, 9 and 11 with independent, clipped target noise (`check_targets`);
3. one whole update (`check_update`): critic loss with IS weights (eq. 2), the priorities of eq. 10
   and 14, the actor loss on $\min(Q_1, Q_2)$ (eq. 4), the soft updates (eq. 5, 6), three updates in a
   row on your own buffer;
4. the training loop (`check_loop`): warm-up, exploration, what to store, episode ends, noise resets,
   when to update, evaluation; then `train_from_scratch` trains your whole agent (your buffer, your
   update, your loop) on Pendulum-v1, next to the library's.

Each check builds the library's object and yours from the same buffer contents, the same generator
state and the same network weights, runs both, and compares every intermediate in the order they
are computed: it names the *first* number that differs, where, and by how much. The solutions are
at the end of this module (`SolutionRankReplay`, `solution_targets`, `solution_update`, `solution_loop`).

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
* the target noise of both critics is drawn at once, ``torch.randn(2, B, act_dim, generator=g)``;
* the loop counts steps from 1, acts randomly for the first ``learning_starts`` steps, and updates once
  after every step from step ``learning_starts`` on (the library's `dnper_edu.training.Trainer`).
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch

from ..algorithms import ALGORITHMS, Agent
from ..config import Config
from ..replay import SortedRankReplay, beta_by_step
from ..seeding import numpy_generator
from ..targets import clipped_target, target_actions, td_target
from ..training import Trainer


def _first_difference(pairs: list[tuple[str, Any, Any]], atol: float = 1e-5) -> str | None:
    """The first named quantity where yours differs from the library's, described in one line."""
    for name, mine, ref in pairs:
        if mine is None:
            return f"{name}: yours is missing (None)"
        a = np.asarray(mine.detach() if isinstance(mine, torch.Tensor) else mine, dtype=np.float64)
        b = np.asarray(ref.detach() if isinstance(ref, torch.Tensor) else ref, dtype=np.float64)
        if a.shape != b.shape:
            return f"{name}: shape {a.shape}, the library's {b.shape}"
        if not np.allclose(a, b, atol=atol, rtol=atol):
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
                *[(f"batch {n}: {field} of the drawn slots", b_mine.get(field), getattr(b_ref, field))
                  for field in ("obs", "action", "reward", "next_obs", "terminated")],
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
    """A small agent whose numbers make every mistake visible: large target noise with a small clip (most
    draws are clipped), target actions near the bounds (many leave them before clipping), and a large tau,
    not 0.5 (a soft update done before the actor's step moves the target actor by tau times that step;
    tau and 1 - tau swapped differ)."""
    config = Config(algo="dnper", hidden_sizes=(16, 16), batch_size=8, learning_starts=8, seed=seed,
                    target_noise=0.8, target_noise_clip=0.3, tau=0.4)
    agent = Agent(ALGORITHMS["dnper"], config, 3, np.array([-2.0]), np.array([2.0]))
    with torch.no_grad():
        for actor in (agent.actor, agent.actor_target):
            actor.net[-1].weight.mul_(8.0)  # tanh near +-1 for many states: mu'(s') near the bounds
    return agent, config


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
    r"""What an update works on: the four networks and the two optimisers (the library's objects), and
    three lists of their parameters, made once (walking a network's parameters at every update costs more
    time than the arithmetic): ``actor_parameters``, the actor's (what ``loss.backward(inputs=...)`` of eq. 4
    takes); ``target_parameters``, every $\theta'$ of eq. 5-6, those of ``actor_target`` then of
    ``critics_target``; ``online_parameters``, every $\theta$ in the same order, ``actor``'s then ``critics``'."""

    actor: torch.nn.Module
    critics: torch.nn.Module
    actor_target: torch.nn.Module
    critics_target: torch.nn.Module
    actor_optimizer: torch.optim.Optimizer
    critic_optimizer: torch.optim.Optimizer
    actor_parameters: list[torch.Tensor] = field(init=False)
    """``list(actor.parameters())``, listed once: what ``loss.backward(inputs=...)`` of eq. 4 needs."""
    target_parameters: list[torch.Tensor] = field(init=False)
    r"""Every $\theta'$ of eq. 5-6: the parameters of ``actor_target``, then of ``critics_target``."""
    online_parameters: list[torch.Tensor] = field(init=False)
    r"""Every $\theta$ of eq. 5-6, in the same order: the parameters of ``actor``, then of ``critics``."""

    def __post_init__(self) -> None:  # (walking a module's parameters takes time: once, not every update)
        self.actor_parameters = list(self.actor.parameters())
        self.target_parameters = [*self.actor_target.parameters(), *self.critics_target.parameters()]
        self.online_parameters = [*self.actor.parameters(), *self.critics.parameters()]


def nets_of(agent: Agent) -> Nets:
    return Nets(agent.actor, agent.critics, agent.actor_target, agent.critics_target, agent.actor_optimizer,
                agent.critic_optimizer)


UPDATE_KEYS = ("y1", "y2", "y", "q1", "q2", "critic_loss", "delta", "priority", "actor_loss")


def check_update(fn: Callable[[Nets, Any, Config, torch.Generator], dict[str, Any]],
                 make_buffer: Callable[[int, int, int, float], Any] | None = None, updates: int = 3) -> bool:
    """``fn(nets, batch, config, generator)`` performs one DNPER-DDPG update in place and returns the
    numbers it computed: ``y1``, ``y2``, ``y``, ``q1``, ``q2``, ``critic_loss``, ``delta``, ``priority``,
    ``actor_loss``. ``updates`` updates in a row run on your buffer (``make_buffer``, your step 1; the
    solution's if ``None``) and on the library's `dnper_edu.algorithms.Agent.update` from the same state;
    after each, every number, every weight of the four networks and every stored priority are compared
    (a gradient left over from the update before shows in the second)."""
    agent, cfg = _agent(seed=1)
    warm = _filled_buffer(cfg, 48)
    for _ in range(3):  # a few real updates first: the optimisers have state, the targets lag
        agent.update(warm, 0.6)
    # the two critics must disagree in both directions on the batch, or an actor trained on Q1 alone
    # could not be told from one trained on min(Q1, Q2): centre Q2 on Q1 through its last bias
    probe = warm.sample(cfg.batch_size, 0.6)
    with torch.no_grad():
        q_pi = agent.critics(probe.obs, agent.actor(probe.obs))
        agent.critics.layers[-1].bias[1] += (q_pi[0] - q_pi[1]).median()
        q_pi = agent.critics(probe.obs, agent.actor(probe.obs))
    assert (q_pi[0] < q_pi[1]).any() and (q_pi[0] > q_pi[1]).any(), "the check's critics must disagree both ways"
    ref_agent, my_agent = copy.deepcopy(agent), copy.deepcopy(agent)
    seed = cfg.seed + 11
    ref_buffer = _filled_buffer(cfg, 48)
    try:
        mine = (make_buffer or SolutionRankReplay)(64, 3, 1, cfg.alpha)
        for i in range(48):
            mine.add(*_transition(i))
    except NotImplementedError:
        print("not done yet: the update needs your buffer of step 1 (it still raises NotImplementedError)")
        return False
    rng = np.random.default_rng(seed)  # advances exactly like the library buffer's own generator
    for k in range(1, updates + 1):
        beta = 0.5 + 0.1 * k
        trace = ref_agent.update(ref_buffer, beta, trace=True)["trace"]
        batch = _as_batch(mine.sample(cfg.batch_size, beta, rng))
        if not np.array_equal(batch.indices, trace["indices"]):
            return _verdict("update", f"update {k}: your buffer drew other slots than the library's: make "
                                      "check_replay pass first")
        try:
            out = fn(nets_of(my_agent), batch, cfg, my_agent.generator)
        except NotImplementedError:
            print("not done yet: the update (the stub still raises NotImplementedError)")
            return False
        if not isinstance(out, dict):
            return _verdict("update", "return a dict of the numbers you computed: " + ", ".join(UPDATE_KEYS))
        mine.update_priorities(np.asarray(batch.indices), np.asarray(_numbers(out.get("priority")),
                                                                      dtype=np.float64))
        pairs = [(f"update {k}: {key}", out.get(key), trace[key]) for key in UPDATE_KEYS]
        for part in ("critics", "actor", "critics_target", "actor_target"):
            mine_p = dict(getattr(my_agent, part).named_parameters())
            for name, p in getattr(ref_agent, part).named_parameters():
                pairs.append((f"update {k}: {part}.{name} after the update", mine_p[name], p))
        pairs.append((f"update {k}: the buffer's priorities after the write-back",
                      np.asarray(mine.priority)[: ref_buffer.size], ref_buffer.priority[: ref_buffer.size]))
        problem = _first_difference(pairs, atol=1e-6)
        if problem and k > 1:  # the first update agreed: something of it carried over into this one
            problem += (f" (update {k - 1} agreed: does something of one update carry over into the next, "
                        "a gradient not zeroed?)")
        if problem:
            return _verdict(f"{updates} updates in a row (eq. 2, 4, 5-6, 8-14)", problem)
    return _verdict(f"{updates} updates in a row (eq. 2, 4, 5-6, 8-14)", None)


def _numbers(x: Any) -> Any:
    return x.detach().numpy() if isinstance(x, torch.Tensor) else x


# -- 4. the training loop ------------------------------------------------------------------------
@dataclass
class LoopKit:
    """What a training loop works with: the library's pieces, seeded as `dnper_edu.training.Trainer` seeds
    them, so that your loop and the library's can take the same steps."""

    env: Any
    """The training environment (``reset(seed=...)``, ``step(action)``)."""
    eval_env: Any
    """A second environment, for evaluations."""
    agent: Agent
    """``agent.act(obs, noise)``: eq. 1, with noise in units of the action half-range; ``agent.act(obs)``: no noise."""
    buffer: Any
    """Where transitions go: ``buffer.add(obs, action, reward, next_obs, terminated)``."""
    noise: Any
    """The exploration noise process: ``noise()`` is the next value, ``noise.reset()`` restarts it."""
    warmup: np.random.Generator
    """The random actions of the warm-up: ``warmup.uniform(low, high)``."""
    low: np.ndarray
    high: np.ndarray
    """The action bounds."""
    update: Callable[[int], None]
    """One update, after environment step ``step`` (its beta follows the step)."""
    episode_seed: Callable[[int], int]
    """The reset seed of training episode ``k`` (0-based)."""
    evaluation_seed: Callable[[int], int]
    """The reset seed of evaluation episode ``i`` (0-based; the same for every evaluation)."""
    config: Config
    """``total_steps``, ``learning_starts``, ``eval_every``, ``eval_episodes``, ..."""


def _beta(config: Config, step: int) -> float:
    """$\beta$ of eq. 13 after step ``step``, annealed as the Trainer anneals it."""
    return beta_by_step(step, config.beta_steps or config.total_steps, config.beta0)


def _kit(trainer: Trainer, buffer: Any, update: Callable[[int], None]) -> LoopKit:
    from ..evaluation import evaluation_seed
    from ..training import episode_seed

    seed = trainer.config.seed
    return LoopKit(trainer.env, trainer.eval_env, trainer.agent, buffer, trainer.noise, trainer.rng,
                   trainer.info.action_low, trainer.info.action_high, update,
                   lambda k: episode_seed(seed, k), lambda i: evaluation_seed(seed, i), trainer.config)


class _Recorder:
    """What a loop did, step by step: every transition stored (through the buffer's ``add``) and how many
    updates ran after each step."""

    def __init__(self, buffer: Any) -> None:
        self._add, self.stored = buffer.add, []  # (the buffer's own add, even if replaced by this one)
        self.updates: dict[int, int] = {}

    def add(self, obs, action, reward, next_obs, terminated) -> Any:
        self.stored.append((np.array(obs, np.float32), np.array(action, np.float32), float(reward),
                            np.array(next_obs, np.float32), bool(terminated)))
        return self._add(obs, action, reward, next_obs, terminated)

    def updated(self) -> None:
        step = len(self.stored)
        self.updates[step] = self.updates.get(step, 0) + 1


LOOP_CONFIG = {"total_steps": 450, "learning_starts": 100, "batch_size": 16, "hidden_sizes": (16, 16),
               "eval_every": 150, "eval_episodes": 2, "checkpoint_every": 0}
_FIELDS = ("obs", "action", "reward", "next_obs", "terminated")
_WHY = {"action": " (the warm-up's random actions? the noise, its resets, or noise drawn elsewhere?)",
        "terminated": " (a time limit is not a terminal state)", "obs": " (each episode starts from its own seed)"}


def _first_step_apart(mine: _Recorder, ref: _Recorder, my_out: dict, ref_out: dict, learning_starts: int) -> str | None:
    """Step by step, in the order things happen within a step (store, update, evaluate, end the episode):
    the first thing your loop did otherwise than the library's."""
    my_evals, ref_evals = dict(my_out["evaluations"]), dict(ref_out["evaluations"])
    my_ends, ref_ends = dict(my_out["episodes"]), dict(ref_out["episodes"])
    for step in range(1, max(len(mine.stored), len(ref.stored)) + 1):
        if step > len(mine.stored) or step > len(ref.stored):
            return f"you stored {len(mine.stored)} transitions, the library {len(ref.stored)}"
        for name, x, y in zip(_FIELDS, mine.stored[step - 1], ref.stored[step - 1], strict=True):
            if not np.array_equal(np.asarray(x), np.asarray(y)):
                return f"step {step}: the stored {name} differs: yours {x}, the library's {y}{_WHY.get(name, '')}"
        a, b = mine.updates.get(step, 0), ref.updates.get(step, 0)
        if a != b:
            return (f"step {step}: {a} updates after it, the library {b} (one after every step from step "
                    f"{learning_starts} on)")
        if (step in my_evals) != (step in ref_evals):
            return f"step {step}: {'you evaluated' if step in my_evals else 'the library evaluated'} here, " \
                   "the other did not (every eval_every steps, and at the end)"
        if step in my_evals and my_evals[step] != ref_evals[step]:
            return (f"step {step}: the evaluation gave {my_evals[step]:.6g}, the library's {ref_evals[step]:.6g} "
                    "(an evaluation has no noise, and its episodes their own start states)")
        if (step in my_ends) != (step in ref_ends):
            return f"step {step}: {'your' if step in my_ends else 'the library'} episode ended here, the other's not"
        if step in my_ends and abs(my_ends[step] - ref_ends[step]) > 1e-9:
            return f"step {step}: the episode's return is {my_ends[step]:.6g}, the library's {ref_ends[step]:.6g}"
    return None


def check_loop(loop: Callable[[LoopKit], dict[str, Any]], seed: int = 2) -> bool:
    """``loop(kit)`` trains for ``kit.config.total_steps`` steps and returns ``{"episodes": [(step, return),
    ...], "evaluations": [(step, mean return), ...]}``. It runs on a `LoopKit` built like the library's
    `dnper_edu.training.Trainer`, beside the Trainer itself, for 450 steps (two whole Pendulum episodes and
    the start of a third); step by step, the stored transitions, the updates, the evaluations and the episode ends are
    compared, and the first difference is named."""
    from ..events import EpisodeEnd, Evaluation
    from ..training import torch_settings

    config = Config(algo="dnper", seed=seed, **LOOP_CONFIG)
    library, seen = Trainer(config), {"episodes": [], "evaluations": []}
    library.observers.append(lambda e: seen["episodes"].append((e.step, e.ret)) if isinstance(e, EpisodeEnd)
                             else seen["evaluations"].append((e.step, e.mean_return)) if isinstance(e, Evaluation)
                             else None)
    reference = _Recorder(library.buffer)
    library.buffer.add = reference.add  # (recorded where the Trainer stores ...)
    update = library.agent.update
    library.agent.update = lambda *a, **k: (reference.updated(), update(*a, **k))[1]  # (... and updates)
    library.run()
    yours = Trainer(config)  # the same pieces, freshly built: the same state as the library's at its start
    recorded = _Recorder(yours.buffer)

    def one_update(step: int) -> None:
        recorded.updated()
        yours.agent.update(yours.buffer, _beta(yours.config, step))

    try:
        with torch_settings(config.threads):
            out = loop(_kit(yours, recorded, one_update))
    except NotImplementedError:
        print("not done yet: the training loop (the stub still raises NotImplementedError)")
        return False
    if not isinstance(out, dict) or "episodes" not in out or "evaluations" not in out:
        return _verdict("training loop", 'return {"episodes": [(step, return), ...], "evaluations": [...]}')
    return _verdict("training loop (warm-up, exploration, storing, episode ends, updates, evaluation)",
                    _first_step_apart(recorded, reference, out, seen, config.learning_starts))


def train_from_scratch(make_buffer: Callable[[int, int, int, float], Any],
                       update: Callable[[Nets, Any, Config, torch.Generator], dict[str, Any]],
                       loop: Callable[[LoopKit], dict[str, Any]], config: Config) -> dict[str, Any]:
    """Train your whole agent on ``config.env_id``: your buffer, your update and your loop, with the
    library's networks, noise and environments, at the library's speed (torch on ``config.threads``
    threads, as `dnper_edu.training.Trainer` runs). Returns what your loop returns."""
    from ..training import torch_settings

    shell = Trainer(config)  # the networks, environments, noise and generators, seeded as the library seeds them
    buffer = make_buffer(config.buffer_size, shell.info.obs_dim, shell.info.act_dim, config.alpha)
    nets, sampler = nets_of(shell.agent), numpy_generator(config.seed, "replay")

    def one_update(step: int) -> None:
        batch = _as_batch(buffer.sample(config.batch_size, _beta(shell.config, step), sampler))
        out = update(nets, batch, config, shell.agent.generator)
        buffer.update_priorities(np.asarray(batch.indices), np.asarray(_numbers(out["priority"]), dtype=np.float64))

    with torch_settings(config.threads):
        return loop(_kit(shell, buffer, one_update))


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
        self.cum = np.cumsum(np.arange(1, capacity + 1, dtype=np.float64) ** -alpha)  # sum_{i<=k} i^-alpha, once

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
        cum = self.cum[:n]  # the first n cumulative sums are those of n stored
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
        slots, copy_of = np.unique(indices, return_inverse=True)
        sums = np.bincount(copy_of, weights=priorities)  # per slot, the sum of its copies' priorities ...
        self.priority[slots] = sums / np.bincount(copy_of)  # ... over their number: the mean of the copies
        self.max_priority = max(self.max_priority, float(self.priority[slots].max()))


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
    loss_pi.backward(inputs=nets.actor_parameters)
    nets.actor_optimizer.step()
    with torch.no_grad():  # eq. 5-6: theta' <- tau theta + (1 - tau) theta', every parameter in one call each
        torch._foreach_mul_(nets.target_parameters, 1 - config.tau)  # (1 - tau) theta' ...
        torch._foreach_add_(nets.target_parameters, nets.online_parameters, alpha=config.tau)  # ... + tau theta
        # (the same as: for t, s in zip(target_parameters, online_parameters): t.mul_(1 - tau).add_(s, alpha=tau))
    return {"y1": y1, "y2": y2, "y": y, "q1": q[0].detach(), "q2": q[1].detach(), "critic_loss": loss_q.item(),
            "delta": delta, "priority": priority, "actor_loss": loss_pi.item()}


def solution_evaluate(kit: LoopKit) -> float:
    """One evaluation: ``eval_episodes`` episodes of mu(s), no noise, each from its own evaluation seed."""
    returns = []
    for i in range(kit.config.eval_episodes):
        obs, _ = kit.eval_env.reset(seed=kit.evaluation_seed(i))
        done, total = False, 0.0
        while not done:
            obs, reward, terminated, truncated, _ = kit.eval_env.step(kit.agent.act(obs))  # no noise
            total += float(reward)
            done = terminated or truncated
        returns.append(total)
    return float(np.mean(returns))


def solution_loop(kit: LoopKit) -> dict[str, Any]:
    """One way to write step 4: Table I's loop, as `dnper_edu.training.Trainer` runs it."""
    cfg = kit.config
    episodes, evaluations, episode = [], [], 0
    obs, _ = kit.env.reset(seed=kit.episode_seed(0))
    kit.noise.reset()
    total = 0.0
    for step in range(1, cfg.total_steps + 1):
        if step <= cfg.learning_starts:  # the warm-up: random actions fill the buffer first
            action = kit.warmup.uniform(kit.low, kit.high).astype(np.float32)
        else:
            action = kit.agent.act(obs, kit.noise())  # eq. 1
        next_obs, reward, terminated, truncated, _ = kit.env.step(action)
        kit.buffer.add(obs, action, float(reward), next_obs, terminated)  # a time limit is not terminal
        obs, total = next_obs, total + float(reward)
        if step >= cfg.learning_starts:  # from the last warm-up step on, one update per step
            kit.update(step)
        if (cfg.eval_every and step % cfg.eval_every == 0) or step == cfg.total_steps:
            evaluations.append((step, solution_evaluate(kit)))
        if terminated or truncated:  # either ends the episode: a new start, a new noise path
            episode += 1
            episodes.append((step, total))
            obs, _ = kit.env.reset(seed=kit.episode_seed(episode))
            kit.noise.reset()
            total = 0.0
    return {"episodes": episodes, "evaluations": evaluations}


__all__ = [
    "LoopKit", "Nets", "SolutionRankReplay", "check_loop", "check_replay", "check_targets", "check_update",
    "nets_of", "solution_evaluate", "solution_loop", "solution_targets", "solution_update", "train_from_scratch",
]
