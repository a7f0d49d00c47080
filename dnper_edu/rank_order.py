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
  with $\ell_i$, the number of *live* base entries with a smaller key.

The true order is the merge of the base's live entries with the changes: change $i$ (0-based, in key
order) has $i$ changes and $\ell_i$ live base entries before it, so its place in the merged order is

$$
m_i = i + \ell_i .
$$

(When a base entry becomes a hole, every change with a larger key loses one from its $\ell_i$.)

A drawn 0-based rank $r$ is either some $m_i$ (the slot of change $i$), or the $v$-th live base
entry with $v = r - \#\{i : m_i < r\}$, found by skipping the holes before it. Both are binary
searches over small arrays.

**Folding.** Merging the changes into the base's live entries is one linear pass (no sort). For
a small buffer (up to `RankOrder.direct_max` slots) that pass is cheaper than keeping two lists, so
the index folds at every batch and the base is always the whole order. For a large one it folds when
there are more than about $3\sqrt{S}$ changes: the work per batch is then about $O(\sqrt{S})$
instead of $O(S \log S)$ (``benchmarks/sampler.py`` measures both).

A worked example: four stored slots with priorities $p = (5, 1, 3, 2)$ at the fold.

* base, as (slot: key) in key order: $0{:}\,{-5},\ 2{:}\,{-3},\ 3{:}\,{-2},\ 1{:}\,{-1}$. Then slot 3
  gets $p_3 = 4$: its base entry (index 2) becomes a hole, and it joins the changes with key $-4$;
  one live base entry (slot 0) has a smaller key, so $\ell = 1$ and $m = 0 + 1 = 1$.
* rank index 1 is $m_0$: slot 3 (rank 2). Rank index 2 is not a change: $v = 2 - 1 = 1$, the
  second live base entry, skipping the hole: slot 2. Rank index 3: $v = 2$, slot 1. The merged
  order is $[0, 3, 2, 1]$: the priorities $(5, 1, 3, 4)$ sorted.

The equivalence with sorting is tested on random sequences of adds, samples, priority updates,
overwrites, ties and checkpoints (``tests/test_rank_order.py``).
"""

from __future__ import annotations

import math

import numpy as np


class RankOrder:
    r"""The exact order of ``priority[:size]`` by key $(-p_j, j)$, updated incrementally.

    Args:
        priority: the buffer's priority of every slot, shape ``(capacity,)``. The index reads it (never
            writes it): the buffer writes new priorities there, then calls `changed`.
        fold_factor: with more than `direct_max` stored, the changes are folded into the base when
            there are more than ``fold_factor * sqrt(S)`` of them. Only speed depends on it.
        direct_max: up to this many stored slots, fold at every batch.
    """

    def __init__(self, priority: np.ndarray, fold_factor: float = 3.0, direct_max: int = 32_768) -> None:
        assert priority.ndim == 1 and priority.dtype == np.float64, "priority must be a float64 array (capacity,)"
        self.priority = priority
        self.capacity = priority.shape[0]
        self.fold_factor = float(fold_factor)
        self.direct_max = int(direct_max)
        self.size = 0
        # the base: keys at the last fold, sorted, at the start of one buffer that every fold rewrites
        self._buffer = np.zeros(self.capacity, dtype=np.complex128)
        self._base = self._buffer[:0]
        self._is_change = np.zeros(self.capacity, dtype=bool)
        self._pending: list[tuple[np.ndarray, np.ndarray]] = []  # (slots, old priorities) not yet merged
        self._set_base(self._base)

    def key(self, slots: np.ndarray, priorities: np.ndarray) -> np.ndarray:
        r"""The sort key $-p_j + j\,i$ of each slot (complex numbers sort by real part, then imaginary)."""
        return slots * 1j - priorities

    # -- telling the index what changed ----------------------------------------------------------
    def changed(self, slots: np.ndarray, old_priorities: np.ndarray, size: int) -> None:
        """``slots`` (distinct, an int array) now hold new priorities; ``old_priorities`` (same shape)
        are the ones they held before; ``size`` is the number of stored slots $S$ now. The stored slots
        are always ``0 .. size - 1``, as in a ring buffer that fills its slots in order."""
        self._pending.append((slots, old_priorities))
        self.size = size
        if len(self._pending) > 1024:  # many adds and no batch yet: merge them now
            self._sync()

    def rebuild(self, size: int) -> None:
        """Sort everything afresh (after loading a checkpoint): the base is then the whole order."""
        self.size = int(size)
        self._pending = []
        self._is_change[:] = False
        base = self._buffer[: self.size]
        base[:] = np.sort(self.key(np.arange(self.size), self.priority[: self.size]))
        self._set_base(base)

    # -- answering ------------------------------------------------------------------------------
    def slots_at(self, rank_index: np.ndarray) -> np.ndarray:
        """The slots at 0-based ranks ``rank_index`` (rank 1 is index 0) under the current priorities."""
        self._sync()
        r = rank_index
        nc, nb = self._changes.shape[0], self._base.shape[0]
        if nc == 0:  # the base is the whole order
            self._drawn = (self._base[r], r)
            return self._drawn[0].imag.astype(np.int64)
        if nb == 0:
            return self._changes[r].imag.astype(np.int64)
        merged = np.arange(nc) + self._live_before  # m_i
        j = merged.searchsorted(r)  # changes ranked before r
        jc = np.minimum(j, nc - 1)
        is_change = merged[jc] == r
        v = r - j  # the v-th live base entry ...
        t = v + self._holes_shift.searchsorted(v, side="right")  # ... sits after the holes before it
        t = np.minimum(t, nb - 1)
        from_base = self._base[t]
        self._drawn = (from_base, t)  # where these keys sit in the base (rows drawn from the changes never match)
        return np.where(is_change, self._changes[jc], from_base).imag.astype(np.int64)

    def order(self) -> np.ndarray:
        """Every stored slot from rank 1 to rank $S$ (folds the changes in first)."""
        self._sync(fold=True)
        return self._base.imag.astype(np.int64)

    # -- keeping the two lists ------------------------------------------------------------------
    def _sync(self, fold: bool = False) -> None:
        """Bring the pending changes in: into the changes list, or straight into the base."""
        if not self._pending:
            if fold and self._changes.shape[0]:
                self._fold(self._changes, self._holes)
            return
        slots, old = self._take_pending()
        old_key = self.key(slots, old)
        new_key = np.sort(self.key(slots, self.priority[slots]))
        changes, live_before = self._changes, self._live_before
        # 1. slots that were already changes leave that list (they come back with their new key)
        if changes.shape[0]:
            again = self._is_change[slots]
            if again.any():
                keep = np.ones(changes.shape[0], dtype=bool)
                keep[changes.searchsorted(old_key[again])] = False
                changes, live_before = changes[keep], live_before[keep]
                old_key = old_key[~again]
        # 2. the other slots' base entries, found by their old key, become holes
        new_holes, hole_keys = self._find_in_base(old_key)
        holes = self._holes
        if new_holes.shape[0]:
            holes = _merge_sorted(holes, new_holes) if holes.shape[0] else new_holes
        # 3. everything is folded into the base now, or the changed slots join the changes list
        n_changes = changes.shape[0] + new_key.shape[0]
        if fold or self.size <= self.direct_max or n_changes > self.fold_factor * math.sqrt(self.size):
            if changes.shape[0]:
                new_key = np.sort(np.concatenate((changes, new_key)))
            self._fold(new_key, holes)
            return
        self._holes, self._holes_shift = holes, holes - np.arange(holes.shape[0])
        if hole_keys.shape[0] and changes.shape[0]:  # changes after a new hole: one live entry fewer before
            drop = np.bincount(changes.searchsorted(hole_keys, side="right"), minlength=changes.shape[0] + 1)
            live_before = live_before - np.cumsum(drop[:-1])
        self._is_change[slots] = True
        b = self._base.searchsorted(new_key)
        where = changes.searchsorted(new_key) + np.arange(new_key.shape[0])
        keep = np.ones(n_changes, dtype=bool)
        keep[where] = False
        self._changes = _place(changes, new_key, where, keep)
        self._live_before = _place(live_before, b - holes.searchsorted(b), where, keep)

    def _take_pending(self) -> tuple[np.ndarray, np.ndarray]:
        """The pending slots, each once, with the priority it had before its *first* pending change."""
        pending, self._pending = self._pending, []
        if len(pending) == 1:
            return pending[0]
        if len(pending) == 2 and pending[1][0].shape[0] == 1:  # a batch written back, then one add
            (slots, old), (added, added_old) = pending
            if added[0] in slots:  # the added slot was in the batch: its first old priority stays
                return slots, old
            return np.concatenate((slots, added)), np.concatenate((old, added_old))
        slots = np.concatenate([s for s, _ in pending])
        old = np.concatenate([o for _, o in pending])
        by_slot = slots.argsort(kind="stable")
        slots, old = slots[by_slot], old[by_slot]
        first = np.empty(slots.shape[0], dtype=bool)
        first[:1] = True
        np.not_equal(slots[1:], slots[:-1], out=first[1:])
        return slots[first], old[first]

    def _find_in_base(self, old_key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Where these (old) keys sit in the base, sorted, and the keys found. The base holds slots
        ``0 .. nb - 1``, the ones stored at the fold (a ring fills its slots in order), so a slot from
        ``nb`` on, filled since, has no base entry and is dropped before the search; every other old
        key is in the base, exactly."""
        base, nb = self._base, self._base.shape[0]
        if nb == 0 or old_key.shape[0] == 0:
            return _EMPTY_INT, old_key[:0]
        if self.size > nb:  # slots nb.. were filled after the fold (a ring fills in order): no base entry
            old_key = old_key[old_key.imag < nb]
        old_key = np.sort(old_key)  # sorted keys: the binary searches share their first steps
        if self._drawn is not None and nb > self.direct_max:
            # in a large base a binary search is mostly cache misses: the keys of the last batch are
            # where its draw found them
            drawn_key, drawn_at = self._drawn
            i = np.minimum(drawn_key.searchsorted(old_key), drawn_key.shape[0] - 1)
            hit = drawn_key[i] == old_key
            at = drawn_at[i]
            if not hit.all():
                at[~hit] = base.searchsorted(old_key[~hit])
        else:
            at = base.searchsorted(old_key)
        return at, old_key

    def _fold(self, changes: np.ndarray, holes: np.ndarray) -> None:
        """Merge the (sorted) changes into the base without its ``holes``: one linear pass, no sort."""
        base = self._base
        b = base.searchsorted(changes)
        where = np.arange(changes.shape[0]) + b - holes.searchsorted(b)  # m_i
        n = base.shape[0] - holes.shape[0] + changes.shape[0]
        live = np.ones(base.shape[0], dtype=bool)
        live[holes] = False
        kept = base[live]  # a copy: the fold writes the merged order over the base's own buffer
        out = self._buffer[:n]
        from_base = np.ones(n, dtype=bool)
        from_base[where] = False
        out[from_base] = kept
        out[where] = changes
        if self._changes.shape[0]:
            self._is_change[self._changes.imag.astype(np.int64)] = False
        self._set_base(out)

    def _set_base(self, base: np.ndarray) -> None:
        self._base = base
        self._drawn: tuple[np.ndarray, np.ndarray] | None = None  # the last batch's base keys and indices
        self._holes = self._holes_shift = _EMPTY_INT  # base indices of stale entries, sorted
        self._changes = _EMPTY_KEY  # current keys of the changes, sorted
        self._live_before = _EMPTY_INT  # l_i: live base entries with a smaller key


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
        if self.width:  # padded, so that every stretch can be read as one row
            self._padded = np.concatenate((cumulative, np.full(self.width, np.inf)))
            self._columns = np.arange(self.width)

    def count_at_most(self, u: np.ndarray) -> np.ndarray:
        r"""$\#\{k : \text{cumulative}_k \le u \cdot \text{total}\}$ for each $u \in [0, 1)$."""
        x = u * self.total
        if not self.width:
            return self.cumulative.searchsorted(x, side="right")
        start = self.table[np.minimum((u * self.grid).astype(np.int64), self.grid - 1)]
        return start + (self._padded[start[:, None] + self._columns] <= x[:, None]).sum(axis=1)


_EMPTY_INT = np.zeros(0, dtype=np.int64)
_EMPTY_KEY = np.zeros(0, dtype=np.complex128)


def sorted_order(priority: np.ndarray, size: int) -> np.ndarray:
    r"""The textbook order: slots $0..S-1$ sorted by key $(-p_j, j)$, rank 1 first."""
    return np.lexsort((np.arange(size), -priority[:size]))


def _place(old: np.ndarray, new: np.ndarray, where: np.ndarray, keep: np.ndarray) -> np.ndarray:
    """A new array with ``new`` at positions ``where`` and ``old`` (in order) everywhere else."""
    out = np.empty(keep.shape[0], dtype=old.dtype)
    out[where] = new
    out[keep] = old
    return out


def _merge_sorted(old: np.ndarray, new: np.ndarray) -> np.ndarray:
    """The sorted union of two sorted arrays of distinct values."""
    where = old.searchsorted(new) + np.arange(new.shape[0])
    keep = np.ones(old.shape[0] + new.shape[0], dtype=bool)
    keep[where] = False
    return _place(old, new, where, keep)
