"""The fast rank sampler draws exactly the batches of the textbook one (sort, then draw)."""

import io

import numpy as np
import pytest
import torch
from hypothesis import given, settings
from hypothesis import strategies as st

from dnper_edu.errors import CheckpointError
from dnper_edu.rank_order import RankOrder, sorted_order
from dnper_edu.replay import RankBasedReplay, SortedRankReplay

# tied values (0, 1, -1) and negative ones on purpose: eq. 14 priorities can be both
priority_values = st.one_of(
    st.sampled_from([0.0, -0.0, 1.0, -1.0, 2.5]),
    st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False),
)
operation = st.one_of(
    st.tuples(st.just("add"), st.integers(1, 9)),
    st.tuples(st.just("sample"), st.integers(1, 12), st.floats(0.0, 1.0), st.lists(priority_values, min_size=1)),
    st.tuples(st.just("checkpoint")),
)


def add(buffer, i):
    buffer.add(np.full(2, i, np.float32), np.zeros(1, np.float32), float(-i), np.full(2, i + 1, np.float32), False)


def reload(buffer, cls, **kw):
    """A fresh buffer of ``cls`` loaded from ``buffer``'s checkpoint, through torch.save as on disk."""
    f = io.BytesIO()
    torch.save(buffer.state_dict(), f)
    f.seek(0)
    other = cls(buffer.capacity, 2, 1, alpha=buffer.alpha, seed=12345, **kw)
    other.load_state_dict(torch.load(f, weights_only=True))
    return other


def first_difference(ops, capacity, alpha, seed, fast_factory):
    """Run the same operations on the reference and on a fast buffer; describe the first batch that differs."""
    ref = SortedRankReplay(capacity, 2, 1, alpha=alpha, seed=seed)
    fast = fast_factory(capacity, alpha, seed)
    added = 0
    for n, op in enumerate(ops):
        if op[0] == "add":
            for _ in range(op[1]):
                add(ref, added)
                add(fast, added)
                added += 1
        elif op[0] == "sample" and len(ref):
            a, b = ref.sample(op[1], op[2]), fast.sample(op[1], op[2])
            for field in ("indices", "ranks", "probabilities", "uniforms"):
                if not np.array_equal(getattr(a, field), getattr(b, field)):
                    return f"op {n}: {field} {getattr(a, field)} != {getattr(b, field)}"
            if not torch.equal(a.weights, b.weights) or not torch.equal(a.obs, b.obs):
                return f"op {n}: weights or observations differ"
            # a batch writes back one value per row; rows of one slot get the same or different values
            values = np.resize(np.asarray(op[3], dtype=np.float64), a.indices.shape)
            ref.update_priorities(a.indices, values)
            fast.update_priorities(b.indices, values)
        elif op[0] == "checkpoint" and len(ref):
            ref = reload(ref, SortedRankReplay)
            fast = reload(fast, type(fast))
    if len(ref) and not np.array_equal(ref.ranks(), fast.ranks()):
        return "final ranks differ"
    return None


def assert_same_state(fast, ref, batch_size):
    """The same priorities, the same ranks, and the same next batch."""
    np.testing.assert_array_equal(fast.priorities(), ref.priorities())
    np.testing.assert_array_equal(fast.ranks(), ref.ranks())
    np.testing.assert_array_equal(fast.sample(batch_size).indices, ref.sample(batch_size).indices)


def worked_example():
    """The docstring's four slots, priorities (5, 1, 3, 2), in a fresh order."""
    priority = np.array([5.0, 1.0, 3.0, 2.0])
    order = RankOrder(priority)
    order.rebuild(4)
    return priority, order


def fast_buffer(fold_factor):
    def factory(capacity, alpha, seed):
        buffer = RankBasedReplay(capacity, 2, 1, alpha=alpha, seed=seed)
        buffer._order.fold_factor = fold_factor
        return buffer

    return factory


@settings(max_examples=400, deadline=None)
@given(
    capacity=st.integers(1, 40),
    alpha=st.floats(0.0, 2.0),
    seed=st.integers(0, 2**32 - 1),
    # a tiny fold_factor folds at almost every change, a huge one only when the whole order is read
    fold_factor=st.sampled_from([0.0, 0.3, 1.0, 3.0, 1e9]),
    ops=st.lists(operation, max_size=60),
)
def test_fast_sampler_draws_the_reference_batches(capacity, alpha, seed, fold_factor, ops):
    assert first_difference(ops, capacity, alpha, seed, fast_buffer(fold_factor)) is None


class StaleAfterReplay(RankBasedReplay):
    """A wrong fast sampler: it hears about new transitions but not about priorities written back,
    so a new transition stays at the top after its replay."""

    def update_priorities(self, indices, priorities):
        from dnper_edu.replay import merge_duplicates

        slots, values = merge_duplicates(np.asarray(indices), np.asarray(priorities, dtype=np.float64))
        self.priority[slots] = values  # written, but the order never hears of it


def test_a_wrong_fast_sampler_fails_the_equivalence_check():
    rng = np.random.default_rng(0)
    ops = [("add", 10)] + [("sample", 4, 0.5, list(rng.normal(size=4))) for _ in range(5)]

    def wrong(capacity, alpha, seed):
        return StaleAfterReplay(capacity, 2, 1, alpha=alpha, seed=seed)

    assert first_difference(ops, 10, 0.7, 0, fast_buffer(3.0)) is None
    assert first_difference(ops, 10, 0.7, 0, wrong) is not None


def test_rank_order_worked_example_of_the_docstring():
    priority, order = worked_example()
    np.testing.assert_array_equal(order.slots_at(np.arange(4)), [0, 2, 3, 1])
    order.assign(np.array([3]), np.array([4.0]), 4)
    assert priority[3] == 4.0
    np.testing.assert_array_equal(order.slots_at(np.arange(4)), [0, 3, 2, 1])  # (5, 1, 3, 4) sorted
    assert order.holes.tolist() == [2] and order.changes.tolist() == [-4 + 3j]  # two lists, not folded
    np.testing.assert_array_equal(order.order(), sorted_order(priority, 4))


@settings(max_examples=200, deadline=None)
@given(real=st.lists(st.sampled_from([-2.0, -1.0, 0.0, 1.0, 3.5]), min_size=0, max_size=300),
       queries=st.lists(st.tuples(st.sampled_from([-3.0, -2.0, -1.0, 0.0, 1.0, 3.5, 9.0]), st.integers(-1, 301)),
                        min_size=1, max_size=70))
def test_the_one_binary_search_is_searchsorted(real, queries):
    """`_count` on complex keys (strict: what comes before) and on real numbers (not strict: what is at most)."""
    from dnper_edu.rank_order import _count

    keys = np.sort(np.asarray(real) + 1j * np.arange(len(real)))  # distinct keys, many tied real parts
    for r, i in queries:
        assert _count(keys, keys.shape[0], complex(r, i), True) == keys.searchsorted(complex(r, i))
    values = np.sort(np.asarray(real))
    for r, _ in queries:
        assert _count(values, values.shape[0], r, False) == values.searchsorted(r, side="right")
        assert _count(values, values.shape[0], r, True) == values.searchsorted(r, side="left")


def test_ties_rank_by_slot_lowest_first():
    buffer = SortedRankReplay(5, 2, 1, seed=0)
    for i in range(5):
        add(buffer, i)
    buffer.update_priorities(np.arange(5), np.array([1.0, 2.0, 1.0, 2.0, 1.0]))
    np.testing.assert_array_equal(buffer.sorted_slots(), [1, 3, 0, 2, 4])
    np.testing.assert_array_equal(buffer.ranks(), [3, 1, 4, 2, 5])


@pytest.mark.parametrize("cls", [SortedRankReplay, RankBasedReplay])
def test_a_slot_drawn_twice_gets_the_mean_of_its_copies(cls):
    buffer = cls(4, 2, 1, seed=0)
    for i in range(4):
        add(buffer, i)
    buffer.update_priorities(np.array([2, 0, 2, 2]), np.array([1.0, 5.0, 2.0, 6.0]))
    assert buffer.priority[2] == 3.0 and buffer.priority[0] == 5.0  # (1 + 2 + 6) / 3; a single copy stays
    assert buffer.max_priority == 5.0


def test_a_replayed_transition_ranks_by_its_written_priority():
    buffer = RankBasedReplay(6, 2, 1, alpha=0.7, seed=0)
    for i in range(5):
        add(buffer, i)
    buffer.update_priorities(np.arange(5), np.array([5.0, 4.0, 3.0, 2.0, 1.0]))
    add(buffer, 5)  # new: the maximum priority, rank 1
    assert buffer.ranks()[5] == 1 and buffer._order.slots_at(np.array([0]))[0] == 5
    buffer.update_priorities(np.array([5]), np.array([2.5]))  # replayed: its priority is written back
    assert buffer.ranks()[5] == 4  # after 5, 4, 3
    np.testing.assert_array_equal(buffer._order.slots_at(np.arange(6)), [0, 1, 2, 5, 3, 4])


def test_old_checkpoints_of_the_approximate_sampler_are_refused_in_one_line():
    buffer = RankBasedReplay(4, 2, 1, seed=0)
    add(buffer, 0)
    state = buffer.state_dict()
    del state["sampler"]  # what dnper-edu 0.1 wrote (it had "order", "new_since_sort", ...)
    with pytest.raises(CheckpointError, match=r"approximate rank sampler .* cannot be resumed exactly"):
        RankBasedReplay(4, 2, 1, seed=0).load_state_dict(state)


def test_the_write_back_stores_the_reference_numbers_to_the_bit():
    """Copies of a slot get the mean that merge_duplicates computes, in both samplers; signed zeros and
    float32 input included."""
    rng = np.random.default_rng(7)
    for capacity, batch in [(3, 12), (50, 64), (200, 16)]:
        ref, fast = SortedRankReplay(capacity, 2, 1, seed=1), RankBasedReplay(capacity, 2, 1, seed=1)
        for i in range(capacity):
            add(ref, i)
            add(fast, i)
        for _ in range(40):
            a, b = ref.sample(batch, 0.4), fast.sample(batch, 0.4)
            np.testing.assert_array_equal(a.indices, b.indices)
            values = rng.choice([0.0, -0.0, 1e-30, -3.25], size=batch) + rng.normal(size=batch) * (rng.random() < 0.5)
            values = values.astype(np.float32)
            ref.update_priorities(a.indices, values)
            fast.update_priorities(b.indices, values)
            assert ref.priority[:capacity].tobytes() == fast.priority[:capacity].tobytes()
            assert ref.max_priority == fast.max_priority


def test_a_write_back_keeps_its_values_if_the_caller_changes_the_arrays_afterwards():
    ref, fast = SortedRankReplay(20, 2, 1, seed=0), RankBasedReplay(20, 2, 1, seed=0)
    for i in range(20):
        add(ref, i)
        add(fast, i)
    a, b = ref.sample(8), fast.sample(8)
    priorities = np.arange(8, dtype=np.float32)
    ref.update_priorities(a.indices, priorities.copy())
    fast.update_priorities(b.indices, priorities)
    priorities[:] = -99.0  # the caller reuses its arrays
    b.indices[:] = 0
    np.testing.assert_array_equal(fast.priorities(), ref.priorities())


def test_a_rank_out_of_range_is_an_index_error():
    priority = np.array([5.0, 1.0, 3.0])
    order = RankOrder(priority)
    order.rebuild(3)
    with pytest.raises(IndexError, match="rank index out of range"):
        order.slots_at(np.array([3]))


@pytest.mark.parametrize("change", ["shuffle", "out of range", "repeat"])
def test_a_batch_changed_by_the_caller_is_written_back_safely(change):
    """Slots changed in place between the draw and the write-back: stored as the reference stores them, or
    refused, and nothing is corrupted."""
    ref, fast = SortedRankReplay(30, 2, 1, seed=2), RankBasedReplay(30, 2, 1, seed=2)
    for i in range(30):
        add(ref, i)
        add(fast, i)
    a, b = ref.sample(16), fast.sample(16)
    values = np.linspace(-1.0, 2.0, 16).astype(np.float32)
    for batch in (a, b):
        if change == "shuffle":
            batch.indices[:] = batch.indices[::-1]
        elif change == "out of range":
            batch.indices[0] = -1
        else:
            batch.indices[::2] = batch.indices[1]
    if change == "out of range":
        for buffer, batch in ((ref, a), (fast, b)):
            with pytest.raises(IndexError, match="slots must be stored ones"):
                buffer.update_priorities(batch.indices, values)
    else:
        ref.update_priorities(a.indices, values)
        fast.update_priorities(b.indices, values)
    assert_same_state(fast, ref, 16)


def test_the_order_refuses_repeated_or_unknown_slots():
    priority, order = worked_example()
    for slots in ([1, 1], [4], [-1]):
        with pytest.raises(ValueError, match="distinct stored slots"):
            order.assign(np.array(slots), np.zeros(len(slots)), 4)
    np.testing.assert_array_equal(order.order(), sorted_order(priority, 4))  # nothing was changed


def test_a_batch_drawn_before_a_checkpoint_load_is_not_written_back_unchecked():
    big = RankBasedReplay(20, 2, 1, seed=0)
    for i in range(20):
        add(big, i)
    small = RankBasedReplay(20, 2, 1, seed=0)
    for i in range(5):
        add(small, i)
    batch = big.sample(8)
    f = io.BytesIO()
    torch.save(small.state_dict(), f)
    f.seek(0)
    big.load_state_dict(torch.load(f, weights_only=True))
    assert batch.indices.max() >= 5  # (seed 0 draws slots the loaded buffer does not hold)
    with pytest.raises(IndexError, match="slots must be stored ones"):
        big.update_priorities(batch.indices, np.full(8, 100.0))
    assert sorted(big.sorted_slots().tolist()) == [0, 1, 2, 3, 4]


def _filled_pair(capacity=8, seed=1):
    ref, fast = SortedRankReplay(capacity, 2, 1, seed=seed), RankBasedReplay(capacity, 2, 1, seed=seed)
    for buffer in (ref, fast):
        for i in range(capacity):
            add(buffer, i)
        buffer.update_priorities(np.arange(capacity), np.arange(capacity, dtype=np.float64))
    return ref, fast


def test_a_masked_array_write_back_is_stored_as_the_reference_stores_it():
    ref, fast = _filled_pair()
    for buffer in (ref, fast):
        batch = buffer.sample(4)
        buffer.update_priorities(batch.indices, np.ma.array([9.0, 8.0, 7.0, 6.0]))
    np.testing.assert_array_equal(fast.priorities(), ref.priorities())


@pytest.mark.parametrize("cls", [SortedRankReplay, RankBasedReplay])
def test_a_checkpoint_that_does_not_fit_is_refused_and_leaves_the_buffer_as_it_was(cls):
    small, big = cls(5, 2, 1, seed=0), cls(20, 2, 1, seed=0)
    for i in range(7):  # a ring of 5 that has wrapped: the next slot is 2
        add(small, i)
    for i in range(3):
        add(big, i)
    before = big.state_dict()
    with pytest.raises(CheckpointError, match="resumes only in a buffer of its own size"):
        big.load_state_dict(small.state_dict())
    bad = small.state_dict()
    bad["priority"] = bad["priority"][:3]
    with pytest.raises(CheckpointError, match="priorities for 5 transitions"):
        small.load_state_dict(bad)
    after = big.state_dict()
    assert after["size"] == before["size"] == 3 and after["pos"] == before["pos"] == 3
    assert torch.equal(after["priority"], before["priority"])
    assert sorted(big.ranks().tolist()) == [1, 2, 3]
