"""Property-based tests of the rank-based buffer (hypothesis): invariants under any operations."""

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from dnper_edu.replay import RankBasedReplay

priority_values = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)
operation = st.one_of(
    st.tuples(st.just("add"), st.integers(1, 7)),
    st.tuples(st.just("sample"), st.integers(1, 9), st.floats(0.0, 1.0)),
    st.tuples(st.just("update"), st.lists(priority_values, min_size=1, max_size=9)),
)


@settings(max_examples=300, deadline=None)
@given(
    capacity=st.integers(1, 12),
    alpha=st.floats(0.0, 2.0),
    fold_factor=st.sampled_from([0.0, 3.0, 1e9]),
    ops=st.lists(operation, max_size=40),
)
def test_invariants(capacity, alpha, fold_factor, ops):
    buffer = RankBasedReplay(capacity, 2, 1, alpha=alpha, seed=0)
    buffer._order.fold_factor = fold_factor
    added = 0
    for op in ops:
        if op[0] == "add":
            for _ in range(op[1]):
                buffer.add(np.full(2, added, np.float32), np.zeros(1, np.float32), -1.0, np.zeros(2, np.float32), False)
                added += 1
        elif op[0] == "sample" and len(buffer) > 0:
            batch = buffer.sample(op[1], beta=op[2])
            assert batch.indices.shape == (op[1],)
            assert np.all((batch.indices >= 0) & (batch.indices < len(buffer)))
            w = batch.weights.numpy()
            assert np.all(w > 0) and np.all(w <= 1.0 + 1e-6) and np.isclose(w.max(), 1.0)
            assert np.all(batch.probabilities > 0)
        elif op[0] == "update" and buffer.last_indices is not None:
            idx = buffer.last_indices
            values = np.resize(np.asarray(op[1], dtype=np.float64), idx.shape)
            buffer.update_priorities(idx, values)

        assert len(buffer) == min(added, capacity)
        assert buffer.pos == added % capacity
        if len(buffer):
            # every stored slot is sampleable: ranks 1..S map onto all stored slots, after overwrites too
            # (read first: the reads below fold the two lists into one, this one reads both as they are)
            every_rank = buffer._order.slots_at(np.arange(len(buffer)))
            assert sorted(every_rank.tolist()) == list(range(len(buffer)))
        if len(buffer) and op[0] != "add":  # (the full order, folded, after a draw or a write-back)
            p = buffer.probabilities()
            assert p.shape == (len(buffer),) and np.all(p > 0) and np.isclose(p.sum(), 1.0)
            assert sorted(buffer.ranks().tolist()) == list(range(1, len(buffer) + 1))
            assert np.all(np.isfinite(buffer.priorities()))
