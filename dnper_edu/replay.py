r"""Experience replay: uniform (DDPG, TD3) and rank-based prioritized (PER-DDPG, DNPER-DDPG).

Rank-based prioritized replay (Schaul et al., 2016, Section 3.3), as DNPER-DDPG uses it:

* every stored transition $j$ has a priority $p_j$ (eq. 14, or $|\delta_j|$);
  $\mathrm{rank}(j) = 1$ for the highest priority. Only the *order* matters, so priorities
  may be negative (eq. 14 adds the raw reward).
* eq. (12), `rank_probabilities`: with $D_j = 1/\mathrm{rank}(j)$,

  $$
  P(j) = \frac{D_j^\alpha}{\sum_k D_k^\alpha}
  $$

  (the paper prints $D_j$ without the exponent in the numerator; then $P$ would not
  sum to one. This is Schaul et al.'s form.)
* stratified sampling: the cumulative distribution over ranks is cut into ``batch_size`` segments
  of equal probability and one rank is drawn in each (inverse CDF of a stratified uniform).
* eq. (13), `importance_weights`: $W_j = (S \cdot P(j))^{-\beta}$, divided by the
  largest weight of the minibatch so that $W_j \in (0, 1]$ (as Schaul et al. do; the paper
  leaves it unnormalised). $S$ is the number of stored transitions. $\beta$ is
  annealed from $\beta_0$ to 1 over training (`beta_by_step`).
* a new transition gets the current maximum priority (one floating-point step above it, so that
  the newest is strictly first): every transition is ranked first when it arrives and is soon
  replayed at least once.
* when the buffer is full the oldest transition is overwritten (a ring).

The normaliser $\sum_{k=1}^{S} k^{-\alpha}$ is a prefix sum, computed once for the
capacity, so the distribution is exact for every fill level $S$.

``refresh_every`` ($K$) chooses how often the order over ranks is recomputed. ``K = 1``
sorts before every batch: the exact sampler. ``K > 1`` keeps the order of the last sort for
up to $K$ batches (Schaul et al. re-sort only now and then too): transitions added since then
are placed first, newest first; the transitions they overwrote leave the order; priority updates
take effect at the next sort. The order a batch is drawn from is never more than $K$
batches old, and every stored transition always has exactly one rank.
"""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import torch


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


def rank_weights(n: int, alpha: float) -> np.ndarray:
    r"""The numerator of eq. (12) for every rank: $D_k^\alpha = k^{-\alpha}$, $k = 1..n$, shape ``(n,)``."""
    return np.arange(1, n + 1, dtype=np.float64) ** -alpha


def rank_probabilities(
    n: int, alpha: float, ranks: np.ndarray | None = None, normaliser: float | None = None
) -> np.ndarray:
    r"""Eq. (12): the probability of drawing the transition of each rank, for $n$ stored.

    $$
    P(\mathrm{rank}\ k) = \frac{k^{-\alpha}}{\sum_{i=1}^{n} i^{-\alpha}}, \quad k = 1..n
    $$

    Args:
        n: the number of stored transitions $S$.
        alpha: the exponent $\alpha$.
        ranks: the ranks (1-based) to return $P$ for; ``None`` means all of $1..n$.
        normaliser: $\sum_{i=1}^{n} i^{-\alpha}$ if already known (the sampler keeps it as a prefix sum).

    Returns:
        $P$ of each requested rank; for ``ranks=None`` shape ``(n,)``, entry ``k - 1`` for rank ``k``,
        summing to 1.
    """
    d_alpha = rank_weights(n, alpha) if ranks is None else np.asarray(ranks, dtype=np.float64) ** -alpha
    if normaliser is None:
        normaliser = d_alpha.sum() if ranks is None else float(rank_weights(n, alpha).sum())
    return d_alpha / normaliser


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
        rows, c = torch.from_numpy(self.data[indices]), self._columns
        return Batch(
            obs=rows[:, c["obs"]],
            action=rows[:, c["action"]],
            reward=rows[:, c["reward"]],
            next_obs=rows[:, c["next_obs"]],
            terminated=rows[:, c["terminated"]],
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
        size = int(state["size"])
        data = state["data"].numpy()
        if size > self.capacity or data.shape != (size, self.data.shape[1]):
            raise ValueError(f"checkpoint holds {tuple(data.shape)} transitions, this buffer takes "
                             f"up to ({self.capacity}, {self.data.shape[1]})")
        self.data[:size] = data
        self.size, self.pos = size, int(state["pos"])
        self.rng.bit_generator.state = state["rng"]


class RankBasedReplay(UniformReplay):
    r"""Rank-based prioritized replay: eq. (12) sampling, eq. (13) weights.

    Args:
        capacity: the buffer size (the paper's $S$ at capacity: 10 000).
        obs_dim: size of an observation.
        act_dim: number of action dimensions.
        alpha: prioritisation exponent $\alpha$ of eq. (12); 0 is uniform over ranks.
        refresh_every: $K$, how many batches an order over ranks is reused (1 = exact).
        seed: seed of the sampler's random generator.
    """

    prioritized = True

    def __init__(
        self,
        capacity: int,
        obs_dim: int,
        act_dim: int,
        alpha: float = 0.7,
        refresh_every: int = 1,
        seed: int | None = None,
    ) -> None:
        super().__init__(capacity, obs_dim, act_dim, seed)
        self.alpha = float(alpha)
        self.refresh_every = int(refresh_every)
        self.priority = np.zeros(self.capacity, dtype=np.float64)
        self.max_priority = 1.0  # the largest priority stored (new transitions go just above it)
        # prefix sums H[k-1] = sum_{i<=k} i^-alpha: the unnormalised CDF of eq. (12) at every size
        self._cum_d_alpha = np.cumsum(rank_weights(self.capacity, self.alpha))
        self._order = np.zeros(0, dtype=np.int64)  # slots by rank at the last sort
        self._position = np.full(self.capacity, -1, dtype=np.int64)  # slot -> index in _order
        self._new_since_sort: list[int] = []  # slots added since the last sort, oldest first
        self._removed: list[int] = []  # indices in _order whose transition was overwritten since
        self._samples_since_sort = 0
        self.last_weights: np.ndarray | None = None
        self.last_ranks: np.ndarray | None = None
        self.last_probabilities: np.ndarray | None = None

    def add(
        self, obs: np.ndarray, action: np.ndarray, reward: float, next_obs: np.ndarray, terminated: bool
    ) -> int:
        slot = super().add(obs, action, reward, next_obs, terminated)
        if self._position[slot] >= 0:  # the overwritten transition leaves the last sort's order
            self._removed.append(int(self._position[slot]))
            self._position[slot] = -1
        self.max_priority = float(np.nextafter(self.max_priority, np.inf))  # newest strictly first
        self.priority[slot] = self.max_priority
        self._new_since_sort.append(slot)
        return slot

    def sorted_slots(self) -> np.ndarray:
        """Stored slots from rank 1 (highest priority) to rank S."""
        return np.argsort(-self.priority[: self.size])

    def _sort(self) -> None:
        self._order = self.sorted_slots()
        self._position[self._order] = np.arange(self._order.shape[0])
        self._new_since_sort = []
        self._removed = []
        self._samples_since_sort = 0
        self.max_priority = float(self.priority[: self.size].max())

    def _slots_of_ranks(self, rank_index: np.ndarray) -> np.ndarray:
        """Slots at 0-based ranks: new transitions first (newest first), then the last sort's
        order without the transitions overwritten since."""
        if not self._new_since_sort:
            return self._order[rank_index]
        recent = np.asarray(self._new_since_sort[::-1], dtype=np.int64)
        m = recent.shape[0]
        k = np.maximum(rank_index - m, 0)  # index into the order with the removed entries skipped
        if self._removed:
            removed = np.sort(np.asarray(self._removed, dtype=np.int64))
            # the k-th entry not removed sits at k + #{i : removed_i - i <= k}
            k = k + np.searchsorted(removed - np.arange(removed.shape[0]), k, side="right")
        k = np.minimum(k, self._order.shape[0] - 1)  # (np.where evaluates both branches)
        return np.where(rank_index < m, recent[np.minimum(rank_index, m - 1)], self._order[k])

    def sample(self, batch_size: int, beta: float = 1.0) -> Batch:
        r"""Draw one rank in each of ``batch_size`` equal-probability segments (eq. 12) and weight
        the samples by eq. (13)."""
        n = self.size
        if n == 0:
            raise ValueError("cannot sample from an empty replay buffer")
        due = self._samples_since_sort % self.refresh_every == 0
        if due or self._order.shape[0] == 0 or len(self._new_since_sort) >= n:
            self._sort()
        self._samples_since_sort += 1
        cum = self._cum_d_alpha[:n]
        total = cum[-1]
        u = (np.arange(batch_size) + self.rng.random(batch_size)) / batch_size  # one per segment
        rank_index = np.minimum(np.searchsorted(cum, u * total, side="right"), n - 1)
        ranks = rank_index + 1
        probabilities = rank_probabilities(n, self.alpha, ranks, normaliser=total)  # eq. (12)
        weights = importance_weights(probabilities, n, beta)  # eq. (13)
        indices = self._slots_of_ranks(rank_index)
        self.last_weights, self.last_ranks, self.last_probabilities = weights, ranks, probabilities
        return self._gather(
            indices,
            weights=torch.from_numpy(weights.astype(np.float32)),
            ranks=ranks,
            probabilities=probabilities,
        )

    def update_priorities(self, indices: np.ndarray, priorities: np.ndarray) -> None:
        """Write the new priorities (eq. 14 or $|\\delta|$) of the sampled slots."""
        priorities = np.asarray(priorities, dtype=np.float64)
        assert indices.shape == priorities.shape, "one priority per sampled index"
        if not np.all(np.isfinite(priorities)):
            raise FloatingPointError("priority is NaN or infinite; the buffer keeps its previous priorities")
        self.priority[indices] = priorities
        self.max_priority = max(self.max_priority, float(priorities.max()))

    # -- what a viewer needs ----------------------------------------------------------------
    def priorities(self) -> np.ndarray:
        """Current priority of every stored slot, shape ``(S,)``."""
        return self.priority[: self.size].copy()

    def ranks(self) -> np.ndarray:
        """Current exact rank of every stored slot (1 = highest priority), shape ``(S,)``."""
        ranks = np.empty(self.size, dtype=np.int64)
        ranks[self.sorted_slots()] = np.arange(1, self.size + 1)
        return ranks

    def probabilities(self) -> np.ndarray:
        """$P(j)$ of eq. (12) for every stored slot under the current exact ranks, shape ``(S,)``."""
        return rank_probabilities(self.size, self.alpha)[self.ranks() - 1]

    # -- checkpointing -------------------------------------------------------------------------
    def state_dict(self) -> dict:
        state = super().state_dict()
        n = self.size
        state.update(
            priority=torch.from_numpy(self.priority[:n].copy()),
            max_priority=self.max_priority,
            order=torch.from_numpy(self._order.copy()),
            new_since_sort=list(self._new_since_sort),
            removed=list(self._removed),
            samples_since_sort=self._samples_since_sort,
        )
        return state

    def load_state_dict(self, state: dict) -> None:
        super().load_state_dict(state)
        n = self.size
        self.priority[:n] = state["priority"].numpy()
        self.max_priority = float(state["max_priority"])
        self._order = state["order"].numpy().copy()
        self._position[:] = -1
        self._position[self._order] = np.arange(self._order.shape[0])
        self._new_since_sort = [int(s) for s in state["new_since_sort"]]
        self._removed = [int(i) for i in state["removed"]]
        for slot in self._new_since_sort:
            self._position[slot] = -1
        self._samples_since_sort = int(state["samples_since_sort"])
