r"""Experience replay: uniform (DDPG, TD3) and rank-based prioritized (PER-DDPG, DNPER-DDPG).

Rank-based prioritized replay (Schaul et al., 2016, Section 3.3), as DNPER-DDPG uses it:

* every stored transition $j$ has a priority $p_j$ (eq. 14, or $|\delta_j|$);
  $\mathrm{rank}(j) = 1$ for the highest priority, equal priorities ranked by slot (lowest first).
  Only the *order* matters, so priorities may be negative (eq. 14 adds the raw reward).
* eq. (12), `rank_probabilities`: with $D_j = 1/\mathrm{rank}(j)$,

  $$
  P(j) = \frac{D_j^\alpha}{\sum_k D_k^\alpha}
  $$

  (the paper prints $D_j$ without the exponent in the numerator; then $P$ would not
  sum to one. This is Schaul et al.'s form.)
* stratified sampling: the cumulative distribution over ranks is cut into ``batch_size`` segments of
  equal probability and one uniform is drawn in each (`stratified_uniforms`); the rank it falls on is
  the first whose cumulative probability exceeds it (`inverse_cdf`).
* eq. (13), `importance_weights`: $W_j = (S \cdot P(j))^{-\beta}$, divided by the
  largest weight of the minibatch so that $W_j \in (0, 1]$ (as Schaul et al. do; the paper
  leaves it unnormalised). $S$ is the number of stored transitions. $\beta$ is
  annealed from $\beta_0$ to 1 over training (`beta_by_step`).
* a new transition gets the maximum priority seen so far (one floating-point step above it, so that
  the newest is strictly first): every transition is ranked first when it arrives and is replayed
  at least once; from then on it ranks by the priority written back.
* a slot drawn twice in one batch gets the **mean** of its copies' new priorities
  (`merge_duplicates`): the copies differ only by the target-policy noise of eq. 8-9, so their mean
  is the better estimate; the maximum would push the most-replayed slots (the top ranks, the ones
  drawn twice) further up on noise alone.
* when the buffer is full the oldest transition is overwritten (a ring).

Two samplers draw exactly the same batches:

* `SortedRankReplay`, the textbook: sort every priority before each batch, then read the drawn
  ranks off the sorted list. Simple, exact, and $O(S \log S)$ per batch.
* `RankBasedReplay`, the one training uses: the same order, kept up to date by
  `dnper_edu.rank_order.RankOrder` for the few priorities that change between batches (a data
  structure, as a sum tree is for proportional PER). Exact too: a test draws identical batches from
  both.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
import torch

from .errors import CheckpointError
from .rank_order import RankOrder, sorted_order


class Batch(NamedTuple):
    """A minibatch: tensors for the update, plus where each sample came from.

    ``weights``, ``ranks`` and ``probabilities`` are ``None`` for uniform replay.
    """

    obs: torch.Tensor  # (B, obs_dim)
    action: torch.Tensor  # (B, act_dim)
    reward: torch.Tensor  # (B,)
    next_obs: torch.Tensor  # (B, obs_dim)
    terminated: torch.Tensor  # (B,)
    indices: np.ndarray  # (B,) buffer slots
    weights: torch.Tensor | None = None  # (B,) W_j of eq. 13
    ranks: np.ndarray | None = None  # (B,) rank(j), 1 = highest priority
    probabilities: np.ndarray | None = None  # (B,) P(j) of eq. 12
    uniforms: np.ndarray | None = None  # (B,) the draw u of each segment (rank-based replay)


def rank_weights(n: int, alpha: float) -> np.ndarray:
    r"""The numerator of eq. (12) for every rank: $D_k^\alpha = k^{-\alpha}$, $k = 1..n$, shape ``(n,)``."""
    return np.arange(1, n + 1, dtype=np.float64) ** -alpha


def rank_tables(n: int, alpha: float) -> tuple[np.ndarray, np.ndarray]:
    r"""Eq. (12)'s two tables for up to $n$ stored: $D_k^\alpha = k^{-\alpha}$ (`rank_weights`) and the
    cumulative sums $\sum_{i \le k} i^{-\alpha}$, each of shape ``(n,)``. With $S$ stored, the normaliser of
    eq. (12) is the cumulative sum at $S$; the samplers keep both tables for their capacity."""
    d_alpha = rank_weights(n, alpha)
    return d_alpha, np.cumsum(d_alpha)


def rank_probabilities(
    n: int, alpha: float, ranks: np.ndarray | None = None, tables: tuple[np.ndarray, np.ndarray] | None = None
) -> np.ndarray:
    r"""Eq. (12): the probability of drawing the transition of each rank, for $n$ stored.

    $$
    P(\mathrm{rank}\ k) = \frac{k^{-\alpha}}{\sum_{i=1}^{n} i^{-\alpha}}, \quad k = 1..n
    $$

    Args:
        n: the number of stored transitions $S$.
        alpha: the exponent $\alpha$.
        ranks: the ranks (1-based) to return $P$ for; ``None`` means all of $1..n$.
        tables: `rank_tables` for $\alpha$ and at least $n$ ranks, if already built (the samplers keep them).

    Returns:
        $P$ of each requested rank: for ``ranks=None`` shape ``(n,)`` (entry ``k - 1`` for rank ``k``; the
        entries sum to 1), else the shape of ``ranks``.
    """
    d_alpha, cumulative = rank_tables(n, alpha) if tables is None else tables
    numerator = d_alpha[:n] if ranks is None else d_alpha[np.asarray(ranks) - 1]
    return numerator / cumulative[n - 1]


def importance_weights(probabilities: np.ndarray, n: int, beta: float) -> np.ndarray:
    r"""Eq. (13), normalised by the minibatch maximum:

    $$
    W_j = \frac{(S \cdot P(j))^{-\beta}}{\max_{k \in \text{batch}} (S \cdot P(k))^{-\beta}}
    $$

    Args:
        probabilities: $P(j)$ of the sampled transitions, shape ``(B,)``.
        n: $S$, the number of stored transitions.
        beta: correction strength $\beta \in [0, 1]$.

    Returns:
        $W_j \in (0, 1]$, shape ``(B,)``.
    """
    weights = (n * probabilities) ** -beta
    return weights / weights.max()


def stratified_uniforms(batch_size: int, rng: np.random.Generator) -> np.ndarray:
    r"""$u_k \sim \mathcal{U}[k/M, (k+1)/M)$ for $k = 0..M-1$: one uniform in each of $M$ equal segments."""
    return (np.arange(batch_size) + rng.random(batch_size)) / batch_size


def inverse_cdf(cumulative: np.ndarray, u: np.ndarray) -> np.ndarray:
    r"""The 0-based rank at each cumulative probability $u \in [0, 1)$: the first rank whose
    cumulative weight exceeds $u \cdot \sum_k D_k^\alpha$."""
    rank_index = np.searchsorted(cumulative, u * cumulative[-1], side="right")
    return np.minimum(rank_index, cumulative.shape[0] - 1)


def merge_duplicates(indices: np.ndarray, priorities: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Each slot once (sorted), with the mean of the new priorities of its copies in the batch."""
    by_slot = indices.argsort(kind="stable")  # (stable: the copies of a slot keep their order)
    slots, values = indices[by_slot], priorities[by_slot]
    repeat = slots[1:] == slots[:-1]  # a copy of the slot just before it
    if not repeat.any():
        return slots, values
    first = np.empty(slots.shape[0], dtype=bool)  # each slot's first copy
    first[0] = True
    np.logical_not(repeat, out=first[1:])
    starts = np.flatnonzero(first)
    counts = np.empty_like(starts)
    counts[:-1] = starts[1:] - starts[:-1]
    counts[-1] = slots.shape[0] - starts[-1]
    return slots[starts], np.add.reduceat(values, starts) / counts


def beta_by_step(step: int, total_steps: int, beta0: float) -> float:
    r"""Linear annealing of $\beta$ from $\beta_0$ at step 0 to 1 at ``total_steps``."""
    fraction = min(1.0, step / max(1, total_steps))
    return beta0 + fraction * (1.0 - beta0)


class UniformReplay:
    """Experience replay of Section II: a ring buffer of $(s, a, r, s', d)$, sampled uniformly."""

    prioritized = False

    def __init__(self, capacity: int, obs_dim: int, act_dim: int, seed: int | None = None) -> None:
        self.capacity = int(capacity)
        self.obs_dim = int(obs_dim)
        self.act_dim = int(act_dim)
        # one row per transition, [s | a | r | s' | d]: a minibatch is a single gather
        o, a = self.obs_dim, self.act_dim
        self.data = np.zeros((self.capacity, 2 * o + a + 2), dtype=np.float32)
        self._columns = {
            "obs": slice(0, o),
            "action": slice(o, o + a),
            "reward": o + a,
            "next_obs": slice(o + a + 1, 2 * o + a + 1),
            "terminated": 2 * o + a + 1,
        }
        self.rng = np.random.default_rng(seed)
        self.size = 0  # number of stored transitions, S
        self.pos = 0  # the slot the next transition is written to
        self.last_indices: np.ndarray | None = None

    def __len__(self) -> int:
        return self.size

    # views of the storage by field, shape (capacity, ...)
    obs = property(lambda self: self.data[:, self._columns["obs"]])
    action = property(lambda self: self.data[:, self._columns["action"]])
    reward = property(lambda self: self.data[:, self._columns["reward"]])
    next_obs = property(lambda self: self.data[:, self._columns["next_obs"]])
    terminated = property(lambda self: self.data[:, self._columns["terminated"]])

    def add(
        self, obs: np.ndarray, action: np.ndarray, reward: float, next_obs: np.ndarray, terminated: bool
    ) -> int:
        """Store one transition, overwriting the oldest when full; returns its slot."""
        slot = self.pos
        row, c = self.data[slot], self._columns
        row[c["obs"]] = obs
        row[c["action"]] = action
        row[c["reward"]] = reward
        row[c["next_obs"]] = next_obs
        row[c["terminated"]] = float(terminated)
        self.pos = (self.pos + 1) % self.capacity
        self.size = min(self.size + 1, self.capacity)
        return slot

    def _gather(self, indices: np.ndarray, **extra) -> Batch:
        self.last_indices = indices
        rows, c, tensor = self.data[indices], self._columns, torch.from_numpy
        return Batch(
            obs=tensor(rows[:, c["obs"]]),
            action=tensor(rows[:, c["action"]]),
            reward=tensor(rows[:, c["reward"]]),
            next_obs=tensor(rows[:, c["next_obs"]]),
            terminated=tensor(rows[:, c["terminated"]]),
            indices=indices,
            **extra,
        )

    def sample(self, batch_size: int, beta: float = 1.0) -> Batch:
        """Draw ``batch_size`` slots uniformly with replacement (``beta`` is ignored)."""
        if self.size == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        return self._gather(self.rng.integers(0, self.size, size=batch_size))

    def update_priorities(self, indices: np.ndarray, priorities: np.ndarray) -> None:
        """Uniform replay has no priorities; kept so every buffer has the same interface."""

    def probabilities(self) -> np.ndarray:
        """$P(j) = 1/S$ for every stored slot."""
        return np.full(self.size, 1.0 / max(1, self.size))

    # -- checkpointing -------------------------------------------------------------------------
    def state_dict(self) -> dict:
        return {
            "data": torch.from_numpy(self.data[: self.size].copy()),
            "size": self.size,
            "pos": self.pos,
            "rng": self.rng.bit_generator.state,
        }

    def load_state_dict(self, state: dict) -> None:
        size, pos = int(state["size"]), int(state["pos"])
        data = state["data"].numpy()
        if size > self.capacity or data.shape != (size, self.data.shape[1]):
            raise CheckpointError(f"checkpoint holds {tuple(data.shape)} transitions, this buffer takes "
                                  f"up to ({self.capacity}, {self.data.shape[1]})")
        if not (pos == size < self.capacity or (size == self.capacity and 0 <= pos < size)):
            raise CheckpointError(f"checkpoint's ring of {size} transitions (next slot {pos}) does not fit a "
                                  f"buffer of {self.capacity}: a ring that has wrapped resumes only in a buffer of "
                                  "its own size")
        self.data[:size] = data
        self.size, self.pos = size, pos
        self.rng.bit_generator.state = state["rng"]
        self.last_indices = None  # a batch drawn before the load is not one of this buffer's now


class SortedRankReplay(UniformReplay):
    r"""Rank-based prioritized replay, the textbook way: sort, then draw (the reference).

    Before every batch, sort the stored slots by priority (rank 1 first), draw one rank per segment
    (eq. 12), read the slots at those ranks off the sorted list and weight them (eq. 13).

    Args:
        capacity: the buffer size (the paper's $S$ at capacity: 10 000).
        obs_dim: size of an observation.
        act_dim: number of action dimensions.
        alpha: prioritisation exponent $\alpha$ of eq. (12); 0 is uniform over ranks.
        seed: seed of the sampler's random generator.
    """

    prioritized = True
    sampler = "sorted"

    def __init__(
        self, capacity: int, obs_dim: int, act_dim: int, alpha: float = 0.7, seed: int | None = None
    ) -> None:
        super().__init__(capacity, obs_dim, act_dim, seed)
        self.priority = np.zeros(self.capacity, dtype=np.float64)
        self.max_priority = 1.0  # the largest priority ever stored (new transitions go just above it)
        self.set_alpha(alpha)
        self.last_weights: np.ndarray | None = None
        self.last_ranks: np.ndarray | None = None
        self.last_probabilities: np.ndarray | None = None
        self.last_uniforms: np.ndarray | None = None  # the u of each segment, for a viewer of the draw

    def set_alpha(self, alpha: float) -> None:
        r"""A new $\alpha$ from the next batch on (eq. 12's tables are rebuilt)."""
        self.alpha = float(alpha)
        self.tables = rank_tables(self.capacity, self.alpha)  # k^-alpha and its cumulative sums, k = 1..capacity

    def add(
        self, obs: np.ndarray, action: np.ndarray, reward: float, next_obs: np.ndarray, terminated: bool
    ) -> int:
        """Store a transition at the maximum priority (strictly first); returns its slot."""
        slot = super().add(obs, action, reward, next_obs, terminated)
        self.max_priority = math.nextafter(self.max_priority, math.inf)  # = np.nextafter, on a Python float
        self._store(np.array([slot]), np.array([self.max_priority]))  # (over the overwritten transition's)
        return slot

    def sample(self, batch_size: int, beta: float = 1.0) -> Batch:
        r"""Draw one rank in each of ``batch_size`` equal-probability segments (eq. 12) and weight
        the samples by eq. (13)."""
        n = self.size
        if n == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        u, ranks, probabilities, indices = self._draw(batch_size)
        weights = importance_weights(probabilities, n, beta)  # eq. (13)
        self.last_uniforms = u
        self.last_weights, self.last_ranks, self.last_probabilities = weights, ranks, probabilities
        return self._gather(
            indices,
            weights=torch.from_numpy(weights.astype(np.float32)),
            ranks=ranks,
            probabilities=probabilities,
            uniforms=u,
        )

    def _draw(self, batch_size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        r"""The draw of eq. (12): the uniform $u$ of each segment, the rank (1 = highest priority) it
        falls on, that rank's probability $P$ and the slot that holds the rank, each of shape ``(M,)``."""
        u = stratified_uniforms(batch_size, self.rng)  # one per segment
        rank_index = inverse_cdf(self.tables[1][: self.size], u)
        ranks = rank_index + 1
        probabilities = rank_probabilities(self.size, self.alpha, ranks, self.tables)  # eq. (12)
        return u, ranks, probabilities, self.sorted_slots()[rank_index]

    def update_priorities(self, indices: np.ndarray, priorities: np.ndarray) -> None:
        r"""Write the new priorities (eq. 14 or $|\delta|$) of the sampled slots; a slot drawn
        several times gets the mean of its copies (`merge_duplicates`). Refused, the buffer keeping its
        priorities, if a priority is NaN or infinite (`FloatingPointError`) or a slot is not stored."""
        slots = np.array(indices, dtype=np.int64)
        priorities = np.array(priorities, dtype=np.float64)
        assert slots.shape == priorities.shape and slots.ndim == 1, "one priority per sampled index, shape (B,)"
        if not np.isfinite(priorities).all():
            raise FloatingPointError("priority is NaN or infinite; the buffer keeps its previous priorities")
        if slots.shape[0] and (slots.min() < 0 or slots.max() >= self.size):
            raise IndexError(f"update_priorities: slots must be stored ones, 0 to {self.size - 1}; "
                             f"got {slots.min()} to {slots.max()}")
        if slots.shape[0]:
            self.max_priority = max(self.max_priority, self._store(*merge_duplicates(slots, priorities)))

    # -- the order over ranks: what the fast sampler replaces ---------------------------------
    def sorted_slots(self) -> np.ndarray:
        """Stored slots from rank 1 (highest priority) to rank S."""
        return sorted_order(self.priority, self.size)

    def _store(self, slots: np.ndarray, values: np.ndarray) -> float:
        """Write new priorities (``slots`` distinct) and return the largest; the sorted sampler needs no
        other bookkeeping."""
        self.priority[slots] = values
        return float(values.max())

    # -- what a viewer needs ----------------------------------------------------------------
    def priorities(self) -> np.ndarray:
        """Current priority of every stored slot, shape ``(S,)``."""
        return self.priority[: self.size].copy()

    def ranks(self) -> np.ndarray:
        """Current rank of every stored slot (1 = highest priority): the order the next batch is
        drawn from, shape ``(S,)``."""
        ranks = np.empty(self.size, dtype=np.int64)
        ranks[self.sorted_slots()] = np.arange(1, self.size + 1)
        return ranks

    def probabilities(self) -> np.ndarray:
        """$P(j)$ of eq. (12) for every stored slot under the current ranks, shape ``(S,)``."""
        return rank_probabilities(self.size, self.alpha, self.ranks(), self.tables)

    # -- checkpointing -------------------------------------------------------------------------
    def state_dict(self) -> dict:
        state = super().state_dict()
        state.update(
            priority=torch.from_numpy(self.priority[: self.size].copy()),
            max_priority=self.max_priority,
            sampler="exact",  # both samplers draw the same batches from the same state
        )
        return state

    def load_state_dict(self, state: dict) -> None:
        if state.get("sampler") != "exact":
            raise CheckpointError(
                "this checkpoint's replay buffer was written by the approximate rank sampler of dnper-edu 0.1 "
                "and cannot be resumed exactly; start the run again"
            )
        priority = state["priority"].numpy()
        if priority.shape != (int(state["size"]),):
            raise CheckpointError(f"checkpoint holds {priority.shape} priorities for {int(state['size'])} transitions")
        super().load_state_dict(state)
        self.priority[: self.size] = priority
        self.max_priority = float(state["max_priority"])


class RankBasedReplay(SortedRankReplay):
    r"""Rank-based prioritized replay as training uses it: `SortedRankReplay`'s batches, without
    sorting before each one.

    A `dnper_edu.rank_order.RankOrder` keeps the exact order of the priorities up to date as they are
    written (the new transition, the batch written back), so a batch costs about $O(\sqrt{S})$ instead of
    $O(S \log S)$; it draws in one compiled call the numbers `SortedRankReplay._draw` computes, to the bit
    (tests compare them). Same arguments as `SortedRankReplay`.
    """

    sampler = "indexed"

    def __init__(
        self, capacity: int, obs_dim: int, act_dim: int, alpha: float = 0.7, seed: int | None = None
    ) -> None:
        super().__init__(capacity, obs_dim, act_dim, alpha, seed)
        self._order = RankOrder(self.priority)

    def _draw(self, batch_size: int) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        d_alpha, cumulative = self.tables
        return self._order.draw(self.rng.random(batch_size), cumulative, d_alpha)

    def sorted_slots(self) -> np.ndarray:
        return self._order.order()

    def _store(self, slots: np.ndarray, values: np.ndarray) -> float:
        return self._order.assign(slots, values, self.size)  # writes priority[slots] and keeps the order

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        self._order.rebuild(self.size)
