r"""Which slot has rank $k$? The exact order of the priorities, kept up to date without sorting.

Rank-based replay (eq. 12) draws *ranks*; a rank means nothing until it is turned into the slot that
holds it. The textbook way sorts every stored priority before every batch
(`dnper_edu.replay.SortedRankReplay`): exact, and $O(S \log S)$ per batch. Yet between two batches only
65 priorities change (one new transition, 64 written back). `RankOrder` keeps the *same* order for
about the price of those changes, as a sum tree does for proportional PER: it is the replay buffer's
data structure, not an equation.

**The order.** Rank 1 is the highest priority; equal priorities are ordered by slot, lowest first,
so the order is one well-defined list for any priorities (the textbook sorts by the same key):

$$
\text{key}(j) = (-p_j,\ j), \qquad \mathrm{rank}(j) = 1 + \#\{k : \text{key}(k) < \text{key}(j)\}.
$$

The key is stored as one complex number, $-p_j + j\,i$, compared by real part, then imaginary part
(`_before`). Every key is distinct (the slot is part of it).

**Two sorted lists.** The order is kept as

* the *base*: the keys of every stored slot at the last *fold*, sorted; an entry whose slot's
  priority changed since is stale (a *hole*), but stays where it is so that the base stays sorted;
* the *changes*: the current keys of the slots whose priority changed since the fold, sorted, each
  with $b_i$, the number of base entries (holes included) with a smaller key.

Change $i$ (0-based, in key order) has $i$ changes and $\ell_i = b_i - \#\{\text{holes before } b_i\}$
live base entries before it, so its place in the true order is $m_i = i + \ell_i$. A drawn 0-based rank
$r$ is either some $m_i$ (the slot of change $i$), or the $v$-th live base entry with
$v = r - \#\{i : m_i < r\}$, found by skipping the holes before it. Both are binary searches over small
arrays (`_count`, the one binary search here).

**Folding.** When there are more than $3\sqrt{S}$ changes, they are merged into the base's live entries
in one linear pass (no sort), and the lists start afresh. A batch then costs about $O(\sqrt{S})$.

A worked example: four stored slots with priorities $p = (5, 1, 3, 2)$ at the fold.

* base, as (slot: key) in key order: $0{:}\,{-5},\ 2{:}\,{-3},\ 3{:}\,{-2},\ 1{:}\,{-1}$. Then slot 3
  gets $p_3 = 4$: its base entry (index 2) becomes a hole, and it joins the changes with key $-4$;
  one base entry (slot 0) has a smaller key, so $b = 1$, $\ell = 1$ and $m = 0 + 1 = 1$.
* rank index 1 is $m_0$: slot 3 (rank 2). Rank index 2 is not a change: $v = 2 - 1 = 1$, the
  second live base entry, skipping the hole: slot 2. Rank index 3: $v = 2$, slot 1. The merged
  order is $[0, 3, 2, 1]$: the priorities $(5, 1, 3, 4)$ sorted.

The loops are plain Python compiled by [Numba](https://numba.pydata.org) (``@njit``); the equivalence
with sorting is tested on random sequences of adds, draws, write-backs, overwrites, ties and checkpoints
(``tests/test_rank_order.py``). Numba does not check indices: every method of `RankOrder` checks what
it is given before a loop relies on it.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True, inline="always")
def _before(a, b) -> bool:
    """``a`` comes before ``b``: a smaller real part, or the same and a smaller imaginary part (for real
    numbers: ``a < b``)."""
    return a.real < b.real or (a.real == b.real and a.imag < b.imag)


@njit(cache=True, nogil=True)
def _count(values, n, x, strict, lo=0) -> int:
    """How many of the sorted ``values[:n]`` come before ``x`` (``strict``) or not after it, knowing that
    at least ``lo`` do: a binary search."""
    hi = n
    while lo < hi:
        mid = (lo + hi) >> 1
        if _before(values[mid], x) if strict else not _before(x, values[mid]):
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True, nogil=True)
def _change(base, nb, changes, below, nc, holes, nh, is_change, mark, slots, values, priority):
    """Store new priorities ``values`` of distinct ``slots`` (refused if not: they would corrupt memory,
    not just the order) in ``priority``, and bring them into the two lists. Returns the new numbers of
    changes and holes, and the largest new priority."""
    m = slots.shape[0]
    for t in range(m):  # distinct stored slots only
        s = slots[t]
        if s < 0 or s >= priority.shape[0] or mark[s]:
            for u in range(t):
                mark[slots[u]] = False
            raise ValueError("RankOrder: slots must be distinct stored slots")
        mark[s] = True
    for t in range(m):
        mark[slots[t]] = False
    new_key = np.empty(m, dtype=np.complex128)  # the slots' new keys, sorted
    new_hole = np.empty(m, dtype=np.int64)  # base positions of their old keys, sorted
    largest, h = -np.inf, 0
    for t in range(m):
        s = slots[t]
        old, priority[s] = priority[s], values[t]
        largest = max(largest, values[t])
        key, i = complex(-values[t], s), t
        while i > 0 and _before(key, new_key[i - 1]):  # insertion sort: a batch is small
            new_key[i] = new_key[i - 1]
            i -= 1
        new_key[i] = key
        if is_change[s] or s >= nb:  # no live base entry: a change already, or a slot filled since the fold
            continue
        at, i = _count(base, nb, complex(-old, s), True), h
        while i > 0 and new_hole[i - 1] > at:
            new_hole[i] = new_hole[i - 1]
            i -= 1
        new_hole[i] = at
        h += 1
    # 1. the new holes join the holes (both sorted: one merge, from the back)
    i, j, o = nh - 1, h - 1, nh + h - 1
    while j >= 0:
        if i >= 0 and holes[i] > new_hole[j]:
            holes[o], i = holes[i], i - 1
        else:
            holes[o], j = new_hole[j], j - 1
        o -= 1
    nh += h
    # 2. slots that were changes already leave the changes list ...
    for t in range(m):
        is_change[slots[t]] = False
    o = 0
    for i in range(nc):
        if is_change[int(changes[i].imag)]:
            changes[o], below[o] = changes[i], below[i]
            o += 1
    nc = o
    # 3. ... and every slot joins it with its new key (one merge, from the back)
    for t in range(m):
        is_change[slots[t]] = True
    i, j, o = nc - 1, m - 1, nc + m - 1
    while j >= 0:
        if i >= 0 and _before(new_key[j], changes[i]):
            changes[o], below[o], i = changes[i], below[i], i - 1
        else:
            changes[o], below[o], j = new_key[j], _count(base, nb, new_key[j], True), j - 1
        o -= 1
    return nc + m, nh, largest


@njit(cache=True, nogil=True)
def _fold(base, nb, changes, below, nc, holes, nh, is_change, out) -> int:
    """Merge the changes into the base's live entries, into ``out``: one pass, copying the stretches
    between holes and insertion points. Returns the new base's size."""
    i = o = hp = c = 0
    while True:
        stop = nb
        if hp < nh and holes[hp] < stop:
            stop = holes[hp]
        if c < nc and below[c] < stop:
            stop = below[c]
        out[o:o + stop - i] = base[i:stop]
        o += stop - i
        i = stop
        while c < nc and below[c] == i:  # change c goes just before base entry below[c]
            out[o] = changes[c]
            is_change[int(changes[c].imag)] = False
            o, c = o + 1, c + 1
        if i == nb:
            return o
        if hp < nh and holes[hp] == i:
            hp, i = hp + 1, i + 1


@njit(cache=True, nogil=True)
def _slots_at(base, nb, changes, below, nc, holes, nh, rank_index, slots) -> None:
    """The slots at 0-based ranks ``rank_index`` in the merge of the base's live entries and the changes."""
    size = nb - nh + nc
    merged = np.empty(nc, dtype=np.int64)  # m_i = i + l_i, with l_i the live base entries before change i
    hp = 0
    for i in range(nc):
        while hp < nh and holes[hp] < below[i]:
            hp += 1
        merged[i] = i + below[i] - hp
    live_before = np.empty(nh, dtype=np.int64)  # hole k has holes[k] - k live base entries before it
    for k in range(nh):
        live_before[k] = holes[k] - k
    for t in range(rank_index.shape[0]):
        r = rank_index[t]
        if r < 0 or r >= size:
            raise IndexError("rank index out of range: 0 to S - 1 are stored")
        j = _count(merged, nc, r, True)  # changes ranked before r
        if j < nc and merged[j] == r:
            key = changes[j]
        else:  # the v-th live base entry sits after the holes before it
            v = r - j
            key = base[v + _count(live_before, nh, v, False)]
        slots[t] = int(key.imag)


@njit(cache=True, nogil=True)
def _draw(base, nb, changes, below, nc, holes, nh, cumulative, d_alpha, random):
    r"""One batch of eq. (12) over the $n$ stored: for each segment $k$ of $M$, $u_k = (k + \text{random}_k) / M$
    (`dnper_edu.replay.stratified_uniforms`), the 0-based rank where the cumulative distribution first
    exceeds $u_k$ (`dnper_edu.replay.inverse_cdf`), the rank (1-based), $P$ of eq. (12) from the table
    ``d_alpha`` $= k^{-\alpha}$ (`dnper_edu.replay.rank_probabilities`), and the slot that holds the rank.
    Every number is computed as those NumPy functions compute it, to the bit (a test compares them)."""
    m, n = random.shape[0], nb - nh + nc
    total = cumulative[n - 1]
    u = np.empty(m, dtype=np.float64)
    rank_index = np.empty(m, dtype=np.int64)
    ranks = np.empty(m, dtype=np.int64)
    probabilities = np.empty(m, dtype=np.float64)
    slots = np.empty(m, dtype=np.int64)
    lo = 0
    for t in range(m):
        u[t] = (t + random[t]) / m
        lo = _count(cumulative, n, u[t] * total, False, lo)  # (u grows with t: each search starts at the last)
        rank_index[t] = min(lo, n - 1)
        ranks[t] = rank_index[t] + 1
        probabilities[t] = d_alpha[rank_index[t]] / total
    _slots_at(base, nb, changes, below, nc, holes, nh, rank_index, slots)
    return u, ranks, probabilities, slots


class RankOrder:
    r"""The exact order of ``priority[:size]`` by key $(-p_j, j)$, updated incrementally.

    Args:
        priority: the buffer's priority of every slot, shape ``(capacity,)``; `assign` writes new ones there.
        fold_factor: the changes are folded into the base when there are more than
            ``fold_factor * sqrt(S)`` of them. Only speed depends on it.
    """

    def __init__(self, priority: np.ndarray, fold_factor: float = 3.0) -> None:
        assert priority.ndim == 1 and priority.dtype == np.float64, "priority must be a float64 array (capacity,)"
        self.priority = priority
        self.capacity = capacity = priority.shape[0]
        self.fold_factor = float(fold_factor)
        self.size = 0
        self._base = np.zeros(capacity, dtype=np.complex128)  # every key at the last fold, sorted
        self._spare = np.zeros(capacity, dtype=np.complex128)  # where the next fold writes the new base
        self._changes = np.zeros(capacity, dtype=np.complex128)  # current keys of the changes, sorted
        self._below = np.zeros(capacity, dtype=np.int64)  # base entries (holes too) before each change
        self._holes = np.zeros(capacity, dtype=np.int64)  # base positions of stale entries, sorted
        self._is_change = np.zeros(capacity, dtype=np.bool_)
        self._mark = np.zeros(capacity, dtype=np.bool_)  # scratch: the slots of one call, to refuse repeats
        self._nb = self._nc = self._nh = 0  # sizes of the base, the changes, the holes

    def key(self, slots: np.ndarray, priorities: np.ndarray) -> np.ndarray:
        r"""The sort key $-p_j + j\,i$ of each slot."""
        return slots * 1j - priorities

    @property
    def base(self) -> np.ndarray:
        """The base: every key at the last fold, sorted (stale ones included)."""
        return self._base[: self._nb]

    @property
    def changes(self) -> np.ndarray:
        """The current keys of the slots changed since the fold, sorted."""
        return self._changes[: self._nc]

    @property
    def holes(self) -> np.ndarray:
        """The base positions of stale entries, sorted."""
        return self._holes[: self._nh]

    def _lists(self) -> tuple:
        return (self._base, self._nb, self._changes, self._below, self._nc, self._holes, self._nh)

    def assign(self, slots: np.ndarray, priorities: np.ndarray, size: int) -> float:
        """Store ``priorities`` (float64) for the distinct ``slots`` (int64) in the priority array and bring
        them into the order; ``size`` is the number of stored slots $S$ now (always ``0 .. size - 1``, as a
        ring buffer fills them). Returns the largest of ``priorities``."""
        if slots.shape != priorities.shape or slots.ndim != 1:
            raise ValueError(f"RankOrder: one priority per slot, shape (B,): {slots.shape} and {priorities.shape}")
        self.size = int(size)
        self._nc, self._nh, largest = _change(*self._lists(), self._is_change, self._mark, slots, priorities,
                                              self.priority)
        if self._nc > self.fold_factor * math.sqrt(self.size):
            self._fold()
        return largest

    def rebuild(self, size: int) -> None:
        """Sort everything afresh (after loading a checkpoint): the base is then the whole order."""
        self.size = int(size)
        self._is_change[:] = False
        self._base[: self.size] = np.sort(self.key(np.arange(self.size), self.priority[: self.size]))
        self._nb, self._nc, self._nh = self.size, 0, 0

    def _fold(self) -> None:
        self._nb = _fold(*self._lists(), self._is_change, self._spare)
        self._base, self._spare = self._spare, self._base
        self._nc = self._nh = 0

    # -- answering ------------------------------------------------------------------------------
    def slots_at(self, rank_index: np.ndarray) -> np.ndarray:
        """The slots at 0-based ranks ``rank_index`` (rank 1 is index 0) under the current priorities."""
        slots = np.empty(rank_index.shape[0], dtype=np.int64)
        _slots_at(*self._lists(), np.asarray(rank_index, dtype=np.int64), slots)
        return slots

    def draw(
        self, random: np.ndarray, cumulative: np.ndarray, d_alpha: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        r"""One batch of eq. (12) over the ``size`` stored: ``(u, ranks, probabilities, slots)``, each of shape
        ``(M,)`` for ``random`` of shape ``(M,)`` (the generator's uniforms in $[0, 1)$), exactly as
        `dnper_edu.replay.SortedRankReplay` draws them from the same uniforms. ``cumulative`` and ``d_alpha``
        are $\sum_{i \le k} i^{-\alpha}$ and $k^{-\alpha}$ for $k = 1 ..$ capacity (`dnper_edu.replay.rank_tables`)."""
        if not 0 < self.size <= min(cumulative.shape[0], d_alpha.shape[0]) or random.ndim != 1:
            raise ValueError(f"RankOrder.draw: {self.size} stored, tables of {cumulative.shape[0]} and "
                             f"{d_alpha.shape[0]} ranks, uniforms of shape {random.shape}")
        return _draw(*self._lists(), cumulative, d_alpha, random)

    def order(self) -> np.ndarray:
        """Every stored slot from rank 1 to rank $S$ (folds the changes in first)."""
        if self._nc or self._nh:
            self._fold()
        return self.base.imag.astype(np.int64)


def sorted_order(priority: np.ndarray, size: int) -> np.ndarray:
    r"""The textbook order: slots $0..S-1$ sorted by key $(-p_j, j)$, rank 1 first."""
    return np.lexsort((np.arange(size), -priority[:size]))
