r"""Which slot has rank $k$? The exact order of the priorities, kept up to date without sorting.

Rank-based replay (eq. 12) draws *ranks*; a rank means nothing until it is turned into the slot that
holds it. The textbook way sorts every stored priority before every batch
(`dnper_edu.replay.SortedRankReplay`): exact, and $O(S \log S)$ per batch, about 0.2 ms at
$S = 10^4$ and 40 ms at $10^6$. Yet between two batches only 65 priorities change (one new
transition, 64 written back). `RankOrder` keeps the *same* order for about the price of those changes.

**The order.** Rank 1 is the highest priority; equal priorities are ordered by slot, lowest first,
so the order is one well-defined list for any priorities (the reference sorts by the same key):

$$
\text{key}(j) = (-p_j,\ j), \qquad \mathrm{rank}(j) = 1 + \#\{k : \text{key}(k) < \text{key}(j)\}.
$$

The key is stored as one complex number, $-p_j + j\,i$: NumPy orders complex numbers by their
real part, then their imaginary part, which is exactly this key. Every key is distinct (the slot
is part of it), so "where is this key" always has one answer.

**Two sorted lists.** The index holds

* the *base*: the keys of every stored slot at the last *fold*, sorted; an entry whose slot's
  priority changed since is stale (a *hole*), but stays where it is so that the base stays sorted;
* the *changes*: the current keys of the slots whose priority changed since the fold, sorted, each
  with $b_i$, the number of base entries (holes included) with a smaller key, and so
  $\ell_i = b_i - \#\{\text{holes before } b_i\}$ *live* base entries before it.

The true order is the merge of the base's live entries with the changes: change $i$ (0-based, in key
order) has $i$ changes and $\ell_i$ live base entries before it, so its place in the merged order is

$$
m_i = i + \ell_i .
$$

A drawn 0-based rank $r$ is either some $m_i$ (the slot of change $i$), or the $v$-th live base
entry with $v = r - \#\{i : m_i < r\}$, found by skipping the holes before it. Both are binary
searches over small arrays.

**Folding.** When there are more than about $3\sqrt{S}$ changes, they are merged into the base's
live entries in one linear pass (no sort), and the lists start afresh. A batch then costs about
$O(\sqrt{S})$ instead of $O(S \log S)$ (``benchmarks/sampler.py`` measures both).

**Finding old entries without a search.** The write-back changes the slots the last batch drew, and
the draw has just read their base entries: `slots_at` records each drawn key with its base position
(when the ranks come in order and the batch has at most 4 096 rows), so the write-back finds those
holes there. A fold or a rebuild moves every entry and clears the record; anything not in it (the
overwritten slot of a new transition) is found by a binary search.

**Why compiled loops.** Each step is a few loops over a few hundred numbers, written below as plain
Python and compiled by [Numba](https://numba.pydata.org) (`@njit`). The NumPy version of this
index needed dozens of small array operations per batch, each a few microseconds inside training,
and it folded at every batch, rewriting the whole base (``docs/performance.md``, items 8 and 9,
measures both). Compiled, the order costs a training step two calls. `RankOrder.defer_write_back` checks
and keeps the batch's write-back; `RankOrder.draw` stores what waited since the last batch (that
write-back and the new transition of `RankOrder.defer_one`), folds if the changes grew past the threshold (about every
sixth batch at $S = 10^4$), and draws: the uniforms, ranks and $P$ of eq. (12) as
`dnper_edu.replay.SortedRankReplay` computes them, and the slots. In training every call costs a few
microseconds before it does anything (its code and data are no longer in the processor's caches
after PyTorch's update), so two calls instead of a dozen is what pays.

A worked example: four stored slots with priorities $p = (5, 1, 3, 2)$ at the fold.

* base, as (slot: key) in key order: $0{:}\,{-5},\ 2{:}\,{-3},\ 3{:}\,{-2},\ 1{:}\,{-1}$. Then slot 3
  gets $p_3 = 4$: its base entry (index 2) becomes a hole, and it joins the changes with key $-4$;
  one base entry (slot 0) has a smaller key, so $b = 1$, $\ell = 1$ and $m = 0 + 1 = 1$. ($b$ is
  what is stored: a later hole before it, say slot 0's, would make $\ell = 0$ with $b$ still 1.)
* rank index 1 is $m_0$: slot 3 (rank 2). Rank index 2 is not a change: $v = 2 - 1 = 1$, the
  second live base entry, skipping the hole: slot 2. Rank index 3: $v = 2$, slot 1. The merged
  order is $[0, 3, 2, 1]$: the priorities $(5, 1, 3, 4)$ sorted.

The equivalence with sorting is tested on random sequences of adds, samples, priority updates,
overwrites, ties and checkpoints (``tests/test_rank_order.py``).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

WHICH, PENDING = 4, 5  # counts[4]: which of the two buffers holds the base; counts[5]: write-back rows waiting

# The loops below are compiled by Numba (machine code, cached in __pycache__ after the first use).
# Numba does not check indices: every public method of RankOrder checks what it is given (distinct
# slots within the capacity, ranks in range, matching lengths) before a loop relies on it.


@njit(cache=True, nogil=True, inline="always")
def _before(a: complex, b: complex) -> bool:
    """Key ``a`` comes before key ``b``: a smaller real part, or the same and a smaller imaginary part."""
    return a.real < b.real or (a.real == b.real and a.imag < b.imag)


@njit(cache=True, nogil=True)
def _count_before(keys: np.ndarray, n: int, key: complex) -> int:
    """How many of the sorted ``keys[:n]`` come before ``key`` (a binary search)."""
    lo, hi = 0, n
    while lo < hi:
        mid = (lo + hi) >> 1
        if _before(keys[mid], key):
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True, nogil=True)
def _count_before_each(keys: np.ndarray, n: int, queries: np.ndarray, out: np.ndarray) -> None:
    """`_count_before` for every query at once, one level of the binary search at a time: the reads of
    one level do not wait for each other, so the CPU fetches them from memory together."""
    out[:] = 0
    while n > 1:
        half = n >> 1
        for q in range(queries.shape[0]):
            if _before(keys[out[q] + half - 1], queries[q]):
                out[q] += half
        n -= half
    if n == 1:
        for q in range(queries.shape[0]):
            if _before(keys[out[q]], queries[q]):
                out[q] += 1


@njit(cache=True, nogil=True)
def _check_slots(mark, slots, capacity) -> None:
    """Refuse slots that repeat or lie outside the buffer: in the loops below they would corrupt memory,
    not just the order."""
    for t in range(slots.shape[0]):
        s = slots[t]
        if s < 0 or s >= capacity or mark[s]:
            for u in range(t):
                mark[slots[u]] = False
            raise ValueError("RankOrder: slots must be distinct stored slots")
        mark[s] = True
    for t in range(slots.shape[0]):
        mark[slots[t]] = False


@njit(cache=True, nogil=True)
def _change(base, changes, below, holes, is_change, mark, counts, drawn_key, drawn_at, slots, values, priority,
            store, check) -> tuple[int, float]:
    """Bring new priorities into the two lists. ``slots`` are distinct (checked first if ``check``).
    With ``store``, ``values`` are their new priorities, written into ``priority`` here; without,
    ``priority[slots]`` holds the new ones already and ``values`` are the old ones. Returns the number
    of changes and the largest new priority. ``counts`` = (base size, changes, holes, recorded draws,
    which buffer holds the base, write-back rows waiting)."""
    nb, nc, nh, nd = counts[0], counts[1], counts[2], counts[3]
    m = slots.shape[0]
    if check:
        _check_slots(mark, slots, priority.shape[0])
    new_key = np.empty(m, dtype=np.complex128)  # the slots' new keys, sorted
    new_hole = np.empty(m, dtype=np.int64)  # base positions of their old keys, sorted
    largest = -np.inf
    h = 0
    for t in range(m):
        s = slots[t]
        if store:
            old = priority[s]
            priority[s] = values[t]
        else:
            old = values[t]
        largest = max(largest, priority[s])
        key = complex(-priority[s], s)
        i = t
        while i > 0 and _before(key, new_key[i - 1]):  # insertion sort: a batch is small
            new_key[i] = new_key[i - 1]
            i -= 1
        new_key[i] = key
        if is_change[s] or s >= nb:  # no live base entry: a change already, or a slot filled since the fold
            continue
        key = complex(-old, s)
        q = _count_before(drawn_key, nd, key)  # a slot of the last batch is where its draw found it
        found = q < nd and drawn_key[q] == key and drawn_at[q] >= 0
        at = drawn_at[q] if found else _count_before(base, nb, key)
        i = h
        while i > 0 and new_hole[i - 1] > at:
            new_hole[i] = new_hole[i - 1]
            i -= 1
        new_hole[i] = at
        h += 1
    # 1. the new holes join the holes (both sorted: one merge, from the back)
    i, j, o = nh - 1, h - 1, nh + h - 1
    while j >= 0:
        if i >= 0 and holes[i] > new_hole[j]:
            holes[o] = holes[i]
            i -= 1
        else:
            holes[o] = new_hole[j]
            j -= 1
        o -= 1
    nh += h
    # 2. slots that were changes already leave the changes list ...
    for t in range(m):
        is_change[slots[t]] = False
    o = 0
    for i in range(nc):
        if is_change[int(changes[i].imag)]:
            changes[o] = changes[i]
            below[o] = below[i]
            o += 1
    nc = o
    # 3. ... and every slot joins it with its new key (one merge, from the back)
    for t in range(m):
        is_change[slots[t]] = True
    new_below = np.empty(m, dtype=np.int64)  # base entries before each new key (holes included)
    _count_before_each(base, nb, new_key, new_below)
    i, j, o = nc - 1, m - 1, nc + m - 1
    while j >= 0:
        if i >= 0 and _before(new_key[j], changes[i]):
            changes[o] = changes[i]
            below[o] = below[i]
            i -= 1
        else:
            changes[o] = new_key[j]
            below[o] = new_below[j]
            j -= 1
        o -= 1
    nc += m
    counts[1], counts[2] = nc, nh
    return nc, largest


@njit(cache=True, nogil=True)
def _drew(counts, drawn_key, slots) -> bool:
    """``slots`` are exactly the slots of the last recorded draw."""
    if slots.shape[0] != counts[3]:
        return False
    for t in range(slots.shape[0]):  # noqa: SIM110 (a loop: Numba compiles no generator into all())
        if slots[t] != int(drawn_key[t].imag):
            return False
    return True


@njit(cache=True, nogil=True)
def _take_write_back(counts, drawn_key, slots, values, pending_slots, pending_values) -> tuple[bool, float]:
    """Keep a batch's new priorities, drawn by rank (the copies of a slot are neighbours), to be stored
    with the next draw: if the slots are those of the last recorded draw, every value is finite and no
    slot has more than two copies. The two copies of a slot get their mean, $(v_1 + v_2) / 2$ in float64,
    which is what `dnper_edu.replay.merge_duplicates` computes for two. Returns (kept, largest new
    priority); nothing is kept if not."""
    m = slots.shape[0]
    if not _drew(counts, drawn_key, slots):  # (then the slots may repeat apart or lie anywhere: not here)
        return False, 0.0
    for t in range(m):
        if not np.isfinite(values[t]):
            return False, 0.0
    largest = -np.inf
    k = t = 0
    while t < m:
        s = slots[t]
        if t + 1 < m and slots[t + 1] == s:
            if t + 2 < m and slots[t + 2] == s:
                return False, 0.0
            value = (np.float64(values[t]) + np.float64(values[t + 1])) / 2.0
            t += 2
        else:
            value = np.float64(values[t])
            t += 1
        pending_slots[k], pending_values[k] = s, value
        largest = max(largest, value)
        k += 1
    counts[PENDING] = k
    return True, largest


@njit(cache=True, nogil=True)
def _store_pending(buffers, changes, below, holes, is_change, mark, counts, drawn_key, drawn_at, pending_slots,
                   pending_values, new_slot, new_value, priority, fold_factor, size) -> None:
    r"""Store what waits: the write-back kept by `_take_write_back` (its slots come from the recorded draw,
    each once: distinct stored slots, no check needed), then a new transition's priority (``new_slot``
    ``-1``: none); fold if the changes outnumber ``fold_factor`` $\sqrt{S}$."""
    base = buffers[counts[WHICH]]
    k = counts[PENDING]
    if k:
        counts[PENDING] = 0
        _change(base, changes, below, holes, is_change, mark, counts, drawn_key, drawn_at, pending_slots[:k],
                pending_values[:k], priority, True, False)
    if new_slot >= 0:
        _change(base, changes, below, holes, is_change, mark, counts, drawn_key, drawn_at,
                np.full(1, new_slot, dtype=np.int64), np.full(1, new_value, dtype=np.float64), priority, True, False)
    if _fold_due(counts[1], fold_factor, size):
        _fold_over(buffers, changes, below, holes, is_change, counts)


@njit(cache=True, nogil=True, inline="always")
def _fold_due(n_changes, fold_factor, size) -> bool:
    r"""The changes are folded into the base when there are more than ``fold_factor`` $\sqrt{S}$."""
    return n_changes > fold_factor * math.sqrt(size)


@njit(cache=True, nogil=True)
def _fold_over(buffers, changes, below, holes, is_change, counts) -> None:
    """`_fold` from the buffer that holds the base into the other one, which holds it from then on."""
    which = counts[WHICH]
    _fold(buffers[which], buffers[1 - which], changes, below, holes, is_change, counts)
    counts[WHICH] = 1 - which


@njit(cache=True, nogil=True)
def _fold(base, out, changes, below, holes, is_change, counts) -> None:
    """Merge the changes into the base's live entries, into ``out``: one pass, copying the stretches
    between holes and insertion points."""
    nb, nc, nh = counts[0], counts[1], counts[2]
    i = o = hp = c = 0
    while True:
        stop = nb
        if hp < nh and holes[hp] < stop:
            stop = holes[hp]
        if c < nc and below[c] < stop:
            stop = below[c]
        n = stop - i
        out[o:o + n] = base[i:stop]
        o += n
        i = stop
        while c < nc and below[c] == i:  # change c goes just before base entry below[c]
            out[o] = changes[c]
            is_change[int(changes[c].imag)] = False
            o += 1
            c += 1
        if i == nb:
            break
        if hp < nh and holes[hp] == i:
            hp += 1
            i += 1
    counts[0], counts[1], counts[2], counts[3] = o, 0, 0, 0


@njit(cache=True, nogil=True)
def _slots_at(base, changes, below, holes, counts, rank_index, slots, drawn_key, drawn_at) -> None:
    """The slots at 0-based ranks ``rank_index`` in the merge of the base's live entries and the changes."""
    nb, nc, nh = counts[0], counts[1], counts[2]
    size = nb - nh + nc
    counts[3] = 0  # (no record until the whole draw is done: a rank out of range below leaves none)
    merged = np.empty(nc, dtype=np.int64)  # m_i = i + l_i, with l_i the live base entries before change i
    hp = 0
    for i in range(nc):
        while hp < nh and holes[hp] < below[i]:
            hp += 1
        merged[i] = i + below[i] - hp
    record = rank_index.shape[0] <= drawn_key.shape[0]
    for t in range(rank_index.shape[0]):
        r = rank_index[t]
        if r < 0 or r >= size:
            raise IndexError("rank index out of range: 0 to S - 1 are stored")
        lo, hi = 0, nc  # j = changes ranked before r
        while lo < hi:
            mid = (lo + hi) >> 1
            if merged[mid] < r:
                lo = mid + 1
            else:
                hi = mid
        if lo < nc and merged[lo] == r:
            key, at = changes[lo], -1
        else:
            v = r - lo  # the v-th live base entry sits after the holes before it
            a, b = 0, nh
            while a < b:
                mid = (a + b) >> 1
                if holes[mid] - mid <= v:
                    a = mid + 1
                else:
                    b = mid
            at = v + a
            key = base[at]
        slots[t] = int(key.imag)
        if record:
            if t and _before(key, drawn_key[t - 1]):  # ranks not in order: keep no record
                record = False
            drawn_key[t], drawn_at[t] = key, at
    counts[3] = rank_index.shape[0] if record else 0


@njit(cache=True, nogil=True)
def _count_at_most(cumulative, n, x, lo) -> int:
    """``searchsorted(cumulative[:n], x, side="right")``, knowing that the answer is at least ``lo``."""
    hi = n
    while lo < hi:
        mid = (lo + hi) >> 1
        if cumulative[mid] <= x:
            lo = mid + 1
        else:
            hi = mid
    return lo


@njit(cache=True, nogil=True)
def _count_at_most_on_grid(padded, table, grid, width, u, x) -> int:
    r"""`InverseCDF.count_at_most` of one $u$: the table's answer at the grid point below $u$, plus the
    cumulative values $\le x$ in the ``width`` after it."""
    start = table[min(int(u * grid), grid - 1)]
    count = start
    for k in range(width):
        if padded[start + k] <= x:
            count += 1
    return count


@njit(cache=True, nogil=True)
def _draw(buffers, changes, below, holes, is_change, mark, counts, drawn_key, drawn_at, pending_slots,
          pending_values, new_slot, new_value, priority, fold_factor, size, cumulative, d_alpha, padded, table,
          grid, width, random):
    r"""One batch of rank-based replay, after storing what waits (`_store_pending`): for each segment $k$
    of $M$, $u_k = (k + \text{random}_k) / M$ (`dnper_edu.replay.stratified_uniforms`), its 0-based rank
    (`dnper_edu.replay.inverse_cdf`, through the grid of `InverseCDF` if ``width`` > 0), the rank
    (1-based), $P$ of eq. (12) from the table ``d_alpha`` $= k^{-\alpha}$, and the slot that holds the rank
    (`_slots_at`). Every number is computed as the NumPy functions compute it, to the bit (a test
    compares them)."""
    _store_pending(buffers, changes, below, holes, is_change, mark, counts, drawn_key, drawn_at, pending_slots,
                   pending_values, new_slot, new_value, priority, fold_factor, size)
    m = random.shape[0]
    n = size
    total = cumulative[n - 1]
    u = np.empty(m, dtype=np.float64)
    rank_index = np.empty(m, dtype=np.int64)
    ranks = np.empty(m, dtype=np.int64)
    probabilities = np.empty(m, dtype=np.float64)
    slots = np.empty(m, dtype=np.int64)
    lo = 0
    for t in range(m):
        u[t] = (t + random[t]) / m
        x = u[t] * total
        if width > 0:
            found = _count_at_most_on_grid(padded, table, grid, width, u[t], x)
        else:  # (u grows with t, so each search starts where the last one ended)
            lo = found = _count_at_most(cumulative, n, x, lo)
        rank_index[t] = min(found, n - 1)
        ranks[t] = rank_index[t] + 1
        probabilities[t] = d_alpha[rank_index[t]] / total
    _slots_at(buffers[counts[WHICH]], changes, below, holes, counts, rank_index, slots, drawn_key, drawn_at)
    return u, ranks, probabilities, slots


class RankOrder:
    r"""The exact order of ``priority[:size]`` by key $(-p_j, j)$, updated incrementally.

    Args:
        priority: the buffer's priority of every slot, shape ``(capacity,)``. Either the buffer writes
            new priorities there and calls `changed`, or it hands them to `assign`, which writes them.
        fold_factor: the changes are folded into the base when there are more than
            ``fold_factor * sqrt(S)`` of them. Only speed depends on it.

    A write-back of the batch just drawn (`defer_write_back`) and a new transition (`defer_one`) may
    wait: `draw` stores them and draws in one compiled call, and every other method stores them first
    (`flush`; `changed`, whose caller has written the priorities already, refuses instead). The result
    is the same as storing each at once; only the number of calls differs.
    """

    def __init__(self, priority: np.ndarray, fold_factor: float = 3.0) -> None:
        assert priority.ndim == 1 and priority.dtype == np.float64, "priority must be a float64 array (capacity,)"
        self.priority = priority
        self.capacity = capacity = priority.shape[0]
        self.fold_factor = float(fold_factor)
        self.size = 0
        # the base lives in one of two buffers (counts[WHICH]); a fold writes the merged order into the other
        self._buffers = np.zeros((2, capacity), dtype=np.complex128)
        self._changes = np.zeros(capacity, dtype=np.complex128)  # current keys of the changes, sorted
        self._below = np.zeros(capacity, dtype=np.int64)  # base entries (holes too) before each change
        self._holes = np.zeros(capacity, dtype=np.int64)  # base positions of stale entries, sorted
        self._is_change = np.zeros(capacity, dtype=np.bool_)
        self._mark = np.zeros(capacity, dtype=np.bool_)  # scratch: the slots of one call, to refuse repeats
        # base size, changes, holes, recorded draws, which buffer holds the base, write-back rows waiting
        self._counts = np.zeros(6, dtype=np.int64)
        recorded = min(capacity, 4096)
        self._drawn_key = np.zeros(recorded, dtype=np.complex128)  # the last batch's keys ...
        self._drawn_at = np.zeros(recorded, dtype=np.int64)  # ... and base positions (-1: a change)
        self._pending_slots = np.zeros(recorded, dtype=np.int64)  # a write-back waiting for the next draw ...
        self._pending_values = np.zeros(recorded, dtype=np.float64)  # ... each slot once, copies averaged
        self._waiting = False  # a write-back or a new transition waits
        self._new_slot, self._new_value = -1, 0.0  # the new transition waiting (slot -1: none)

    def key(self, slots: np.ndarray, priorities: np.ndarray) -> np.ndarray:
        r"""The sort key $-p_j + j\,i$ of each slot (complex numbers sort by real part, then imaginary)."""
        return slots * 1j - priorities

    @property
    def base(self) -> np.ndarray:
        """The base: every key at the last fold, sorted (stale ones included)."""
        return self._buffers[self._counts[WHICH]][: self._counts[0]]

    @property
    def changes(self) -> np.ndarray:
        """The current keys of the slots changed since the fold, sorted."""
        return self._changes[: self._counts[1]]

    @property
    def holes(self) -> np.ndarray:
        """The base positions of stale entries, sorted."""
        return self._holes[: self._counts[2]]

    # -- telling the index what changed ----------------------------------------------------------
    def changed(self, slots: np.ndarray, old_priorities: np.ndarray, size: int) -> None:
        """``slots`` (distinct, an int64 array) now hold new priorities; ``old_priorities`` (float64,
        same shape) are the ones they held before; ``size`` is the number of stored slots $S$ now. The
        stored slots are always ``0 .. size - 1``, as in a ring buffer that fills its slots in order.
        Call `flush` before writing ``priority`` if something waits (`defer_write_back`, `defer_one`)."""
        if self._waiting:
            raise RuntimeError("RankOrder.changed: a deferred write-back or new transition waits; call flush() "
                               "before writing the priority array")
        self._after(size, *_change(*self._lists(), slots, old_priorities, self.priority, False, True))

    def assign(self, slots: np.ndarray, priorities: np.ndarray, size: int) -> float:
        """Store new ``priorities`` (float64) for ``slots`` (distinct, int64) in the priority array, and
        bring them into the order (`changed`, with the old priorities read as they are overwritten).
        Returns the largest of ``priorities``."""
        self.flush()
        return self._after(size, *_change(*self._lists(), slots, priorities, self.priority, True, True))

    def defer_write_back(self, slots: np.ndarray, priorities: np.ndarray) -> tuple[bool, float]:
        """`assign` for the write-back of the batch of the last `slots_at` or `draw`, stored with the next
        draw: the copies of a slot are neighbours, and two copies get their mean. Keeps nothing (and
        returns ``(False, 0.0)``) unless ``slots`` are exactly the slots that draw returned (and it was
        recorded: ranks in order, at most 4 096), every priority is finite and no slot has three copies
        or more; else returns ``(True, largest priority kept)``. The arrays are copied."""
        if priorities.shape != slots.shape or slots.ndim != 1:
            raise ValueError(f"RankOrder: one priority per slot, shape (B,): {slots.shape} and {priorities.shape}")
        self.flush()
        kept, largest = _take_write_back(self._counts, self._drawn_key, slots, priorities, self._pending_slots,
                                         self._pending_values)
        self._waiting = kept
        return kept, largest

    def defer_one(self, slot: int, priority: float, size: int) -> None:
        """`assign` for one slot (a new transition's priority), stored with the next draw or read."""
        if not 0 <= slot < min(size, self.capacity):
            raise ValueError(f"RankOrder: slot {slot} is not a stored slot (0 to {min(size, self.capacity) - 1})")
        if self._new_slot >= 0:  # (two in a row: the first goes in now)
            self.flush()
        self._new_slot, self._new_value = int(slot), float(priority)
        self.size = size
        self._waiting = True

    def flush(self) -> None:
        """Store what waits (a write-back, a new transition)."""
        if self._waiting:
            _store_pending(*self._state(), self._new_slot, self._new_value, self.priority, self.fold_factor,
                           self.size)
            self._waiting, self._new_slot = False, -1

    def _lists(self) -> tuple[np.ndarray, ...]:
        """The arrays of `_change`, with the buffer that holds the base."""
        return (self._buffers[self._counts[WHICH]], self._changes, self._below, self._holes, self._is_change,
                self._mark, self._counts, self._drawn_key, self._drawn_at)

    def _state(self) -> tuple[np.ndarray, ...]:
        """The arrays of `_store_pending` and `_draw`, with both buffers."""
        return (self._buffers, self._changes, self._below, self._holes, self._is_change, self._mark,
                self._counts, self._drawn_key, self._drawn_at, self._pending_slots, self._pending_values)

    def _after(self, size: int, n_changes: int, largest: float) -> float:
        self.size = size
        if _fold_due(n_changes, self.fold_factor, size):
            self._fold()
        return largest

    def rebuild(self, size: int) -> None:
        """Sort everything afresh (after loading a checkpoint): the base is then the whole order."""
        self._waiting, self._new_slot, self._counts[PENDING] = False, -1, 0  # (the buffer stored them first)
        self.size = int(size)
        self._is_change[:] = False
        base = self._buffers[self._counts[WHICH]]
        base[: self.size] = np.sort(self.key(np.arange(self.size), self.priority[: self.size]))
        self._counts[:4] = (self.size, 0, 0, 0)

    # -- answering ------------------------------------------------------------------------------
    def slots_at(self, rank_index: np.ndarray) -> np.ndarray:
        """The slots at 0-based ranks ``rank_index`` (rank 1 is index 0) under the current priorities."""
        self.flush()
        slots = np.empty(rank_index.shape[0], dtype=np.int64)
        _slots_at(self._buffers[self._counts[WHICH]], self._changes, self._below, self._holes, self._counts,
                  rank_index, slots, self._drawn_key, self._drawn_at)
        return slots

    def draw(
        self, random: np.ndarray, cumulative: np.ndarray, d_alpha: np.ndarray, grid: InverseCDF | None = None
    ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        r"""Store what waits, then draw one batch of eq. (12) over the ``size`` stored: returns
        ``(u, ranks, probabilities, slots)``, each of shape ``(M,)`` for ``random`` of shape ``(M,)``
        (the generator's uniforms in $[0, 1)$), exactly as `dnper_edu.replay.SortedRankReplay` draws
        them from the same uniforms. ``cumulative`` and ``d_alpha`` are $\sum_{i \le k} i^{-\alpha}$
        and $k^{-\alpha}$ for $k = 1 ..$ capacity; ``grid`` an `InverseCDF` of the full buffer's
        ``cumulative``, or ``None`` for binary searches."""
        if not 0 < self.size <= min(cumulative.shape[0], d_alpha.shape[0]) or random.ndim != 1:
            raise ValueError(f"RankOrder.draw: {self.size} stored, tables of {cumulative.shape[0]} and "
                             f"{d_alpha.shape[0]} ranks, uniforms of shape {random.shape}")
        padded, table, points, width = _NO_GRID if grid is None else (grid.padded, grid.table, grid.grid, grid.width)
        new_slot, self._waiting, self._new_slot = self._new_slot, False, -1  # (stored by the call, even if it raises)
        return _draw(*self._state(), new_slot, self._new_value, self.priority, self.fold_factor, self.size,
                     cumulative, d_alpha, padded, table, points, width, random)

    def order(self) -> np.ndarray:
        """Every stored slot from rank 1 to rank $S$ (folds the changes in first)."""
        self.flush()
        if self._counts[1] or self._counts[2]:
            self._fold()
        return self.base.imag.astype(np.int64)

    def _fold(self) -> None:
        _fold_over(self._buffers, self._changes, self._below, self._holes, self._is_change, self._counts)


_NO_GRID = (np.zeros(1), np.zeros(1, dtype=np.int64), 1, 0)  # (draws by binary search)


class InverseCDF:
    r"""``searchsorted(cumulative, u * total, "right")`` for a fixed increasing ``cumulative``, without a
    binary search over all of it (in a buffer of $10^6$ that search is mostly cache misses).

    A table, built once, holds the answer at every grid point $u = g/G$. Rounding is monotone, so
    the answer for any $u$ in $[g/G, (g+1)/G)$ lies between the table's entries $g$ and $g + 1$;
    counting the cumulative values $\le u \cdot \text{total}$ in that short stretch gives it exactly.
    Where the stretches are too long (a steep distribution), it falls back to the binary search.
    """

    def __init__(self, cumulative: np.ndarray, grid: int = 2**15, max_width: int = 64) -> None:
        self.grid = int(grid)
        self.total = cumulative[-1]
        points = (np.arange(self.grid + 1) / self.grid) * self.total  # exactly how a draw computes x
        self.table = cumulative.searchsorted(points, side="right")
        width = int(np.diff(self.table).max())
        self.cumulative = cumulative
        self.width = width if width <= max_width else 0
        # padded, so that every stretch can be read whole
        self.padded = np.concatenate((cumulative, np.full(self.width, np.inf))) if self.width else cumulative

    def count_at_most(self, u: np.ndarray) -> np.ndarray:
        r"""$\#\{k : \text{cumulative}_k \le u \cdot \text{total}\}$ for each $u \in [0, 1)$."""
        x = u * self.total
        if not self.width:
            return self.cumulative.searchsorted(x, side="right")
        return _count_at_most_on_grid_each(self.padded, self.table, self.grid, self.width, u, x)


@njit(cache=True, nogil=True)
def _count_at_most_on_grid_each(padded, table, grid, width, u, x) -> np.ndarray:
    out = np.empty(u.shape[0], dtype=np.int64)
    for t in range(u.shape[0]):
        out[t] = _count_at_most_on_grid(padded, table, grid, width, u[t], x[t])
    return out


def sorted_order(priority: np.ndarray, size: int) -> np.ndarray:
    r"""The textbook order: slots $0..S-1$ sorted by key $(-p_j, j)$, rank 1 first."""
    return np.lexsort((np.arange(size), -priority[:size]))
