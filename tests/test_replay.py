"""Replay: uniform ER; rank-based PER with eq. (12) sampling and eq. (13) weights."""

import numpy as np
import pytest
from scipy import stats

from dnper_edu.replay import (
    RankBasedReplay,
    SortedRankReplay,
    UniformReplay,
    beta_by_step,
    importance_weights,
    rank_probabilities,
)


def fill(buffer, n, rewards=None):
    for i in range(n):
        r = 0.0 if rewards is None else rewards[i]
        buffer.add(np.full(3, i, np.float32), np.full(1, i, np.float32), r, np.full(3, i + 1, np.float32), False)


def test_rank_probabilities_eq12_by_hand():
    # D = 1, 1/2, 1/3 with alpha = 1: sum = 11/6, so P = 6/11, 3/11, 2/11
    np.testing.assert_allclose(rank_probabilities(3, 1.0), [6 / 11, 3 / 11, 2 / 11])
    np.testing.assert_allclose(rank_probabilities(4, 0.0), [0.25] * 4)  # alpha 0: uniform
    p = rank_probabilities(1000, 0.7)
    assert p.sum() == pytest.approx(1.0) and np.all(np.diff(p) < 0)
    # the sampler's form: P of a few ranks, from the tables it keeps for its capacity (here 5000)
    ranks = np.array([1, 7, 1000])
    assert (rank_probabilities(1000, 0.7, ranks) == p[ranks - 1]).all()
    from dnper_edu.replay import rank_tables

    assert (rank_probabilities(1000, 0.7, ranks, rank_tables(5000, 0.7)) == p[ranks - 1]).all()


def test_importance_weights_eq13_by_hand():
    # (3 * 6/11)^-1 = 11/18 and (3 * 2/11)^-1 = 11/6; divided by the max 11/6: 1/3 and 1
    w = importance_weights(np.array([6 / 11, 2 / 11]), n=3, beta=1.0)
    np.testing.assert_allclose(w, [1 / 3, 1.0])
    w = importance_weights(np.array([6 / 11, 2 / 11]), n=3, beta=0.5)
    np.testing.assert_allclose(w, [np.sqrt(1 / 3), 1.0])
    np.testing.assert_allclose(importance_weights(np.array([0.2, 0.7]), n=10, beta=0.0), [1.0, 1.0])


def test_beta_annealing():
    assert beta_by_step(0, 100, 0.5) == 0.5
    assert beta_by_step(50, 100, 0.5) == 0.75
    assert beta_by_step(100, 100, 0.5) == 1.0
    assert beta_by_step(500, 100, 0.5) == 1.0


def test_uniform_ring_buffer_and_shapes():
    buffer = UniformReplay(5, 3, 1, seed=0)
    fill(buffer, 7)  # slots 0 and 1 overwritten by transitions 5 and 6
    assert len(buffer) == 5 and buffer.pos == 2
    assert buffer.obs[0, 0] == 5 and buffer.obs[1, 0] == 6
    batch = buffer.sample(4)
    assert batch.obs.shape == (4, 3) and batch.action.shape == (4, 1)
    assert batch.reward.shape == (4,) and batch.terminated.shape == (4,) and batch.weights is None
    with pytest.raises(ValueError, match="empty"):
        UniformReplay(5, 3, 1).sample(2)


def test_ranks_follow_priorities_negative_allowed():
    buffer = RankBasedReplay(10, 3, 1, alpha=0.7, seed=0)
    fill(buffer, 4)
    buffer.update_priorities(np.array([0, 1, 2, 3]), np.array([-5.0, 2.0, -0.5, 7.0]))
    np.testing.assert_array_equal(buffer.ranks(), [4, 2, 3, 1])
    np.testing.assert_allclose(buffer.probabilities(), rank_probabilities(4, 0.7)[[3, 1, 2, 0]])


def test_new_transition_ranks_first_with_max_priority():
    buffer = RankBasedReplay(10, 3, 1, seed=0)
    fill(buffer, 3)
    buffer.update_priorities(np.array([0, 1, 2]), np.array([1.0, 4.0, -2.0]))
    buffer.sample(2)  # a sort: the max is now 4
    fill(buffer, 1)
    assert buffer.priority[3] == np.nextafter(4.0, np.inf)  # the max, one step above: strictly first
    assert buffer.ranks()[3] == 1
    fill(buffer, 1)
    np.testing.assert_array_equal(buffer.sorted_slots()[:3], [4, 3, 1])  # newest first


def test_ring_overwrite_keeps_priorities_consistent():
    buffer = RankBasedReplay(4, 3, 1, seed=0)
    fill(buffer, 4)
    buffer.update_priorities(np.arange(4), np.array([1.0, 2.0, 3.0, 4.0]))
    fill(buffer, 1)  # overwrites slot 0
    assert buffer.pos == 1 and len(buffer) == 4
    assert buffer.priority[0] == pytest.approx(4.0) and buffer.ranks()[0] == 1


def test_stratified_one_draw_per_segment():
    buffer = RankBasedReplay(1000, 3, 1, alpha=0.7, seed=0)
    fill(buffer, 1000)
    batch = buffer.sample(64)
    cdf = np.concatenate([[0.0], np.cumsum(rank_probabilities(1000, 0.7))])
    lo, hi = cdf[batch.ranks - 1], cdf[batch.ranks]  # the CDF interval of each drawn rank
    segment = np.arange(64)
    # draw i comes from segment [i/64, (i+1)/64): its rank's interval overlaps that segment
    assert np.all(lo <= (segment + 1) / 64 + 1e-12) and np.all(hi >= segment / 64 - 1e-12)
    assert np.all(np.diff(batch.ranks) >= 0)


def test_draw_frequencies_match_eq12():
    n, alpha, batch_size, draws = 20, 0.7, 8, 25_000
    buffer = RankBasedReplay(n, 3, 1, alpha=alpha, seed=123)
    fill(buffer, n)
    priorities = np.random.default_rng(0).normal(size=n)  # some negative
    buffer.update_priorities(np.arange(n), priorities)
    counts = np.zeros(n)
    for _ in range(draws):
        batch = buffer.sample(batch_size)
        np.add.at(counts, batch.indices, 1)
    expected = buffer.probabilities() * draws * batch_size
    # stratification makes draws *less* variable than multinomial; a chi-square test is conservative
    chi2 = ((counts - expected) ** 2 / expected).sum()
    assert stats.chi2.sf(chi2, df=n - 1) > 0.01
    np.testing.assert_allclose(counts / counts.sum(), buffer.probabilities(), atol=0.004)


def test_batch_weights_match_eq13():
    buffer = RankBasedReplay(500, 3, 1, alpha=0.7, seed=1)
    fill(buffer, 300)
    buffer.update_priorities(np.arange(300), np.random.default_rng(1).normal(size=300))
    batch = buffer.sample(32, beta=0.6)
    p = rank_probabilities(300, 0.7)[batch.ranks - 1]
    np.testing.assert_allclose(batch.probabilities, p)
    np.testing.assert_allclose(batch.weights.numpy(), importance_weights(p, 300, 0.6), rtol=1e-6)
    assert batch.weights.shape == (32,) and batch.weights.max().item() == pytest.approx(1.0)
    # the sampled slots really have the ranks reported
    np.testing.assert_array_equal(buffer.ranks()[batch.indices], batch.ranks)
    np.testing.assert_array_equal(buffer.last_indices, batch.indices)


@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
@pytest.mark.parametrize("at", [0, 1, 2])
def test_non_finite_priorities_are_refused(bad, at):
    buffer = RankBasedReplay(10, 3, 1, seed=0)
    fill(buffer, 3)
    before = buffer.priorities()
    priorities = np.array([1.0, -2.0, 0.5])
    priorities[at] = bad
    with pytest.raises(FloatingPointError):
        buffer.update_priorities(np.array([0, 1, 2]), priorities)
    np.testing.assert_array_equal(buffer.priorities(), before)  # nothing written


def test_state_dict_round_trip():
    buffer = RankBasedReplay(20, 3, 1, seed=0)
    fill(buffer, 25)
    buffer.update_priorities(np.arange(20), np.linspace(-1, 1, 20))
    state = buffer.state_dict()
    other = RankBasedReplay(20, 3, 1, seed=99)
    other.load_state_dict(state)
    a, b = buffer.sample(8), other.sample(8)
    np.testing.assert_array_equal(a.indices, b.indices)
    np.testing.assert_array_equal(a.obs.numpy(), b.obs.numpy())


@pytest.mark.parametrize("read", ["priority", "max_priority", "priorities", "ranks", "probabilities", "state_dict",
                                  "sample", "add"])
def test_a_write_back_is_seen_by_every_read(read):
    """The fast buffer stores a write-back with the next draw, or at a read before it: every read must see it."""
    buffers = [SortedRankReplay(8, 3, 1, seed=0), RankBasedReplay(8, 3, 1, seed=0)]
    seen = []
    for buffer in buffers:
        fill(buffer, 8)
        batch = buffer.sample(4)
        values = np.array([50.0, -3.0, 7.0, 0.5])
        buffer.update_priorities(batch.indices, values)
        values[:] = np.nan  # the caller's array changing afterwards must not matter
        if read == "sample":
            seen.append(buffer.sample(4).indices.tolist())
        elif read == "add":
            seen.append([buffer.add(np.zeros(3), np.zeros(1), 0.0, np.zeros(3), False), buffer.max_priority])
        elif read == "state_dict":
            state = buffer.state_dict()
            seen.append([state["priority"].tolist(), state["max_priority"]])
        else:
            value = getattr(buffer, read)
            seen.append(np.asarray(value() if callable(value) else value).tolist())
        assert buffers[0].max_priority >= 50.0
    assert seen[0] == seen[1]


def test_two_write_backs_before_a_read_both_count():
    ref, fast = SortedRankReplay(8, 3, 1, seed=0), RankBasedReplay(8, 3, 1, seed=0)
    for buffer in (ref, fast):
        fill(buffer, 8)
        buffer.update_priorities(np.array([0, 1]), np.array([9.0, 8.0]))
        buffer.update_priorities(np.array([1, 2]), np.array([-1.0, 30.0]))
    np.testing.assert_array_equal(ref.priorities(), fast.priorities())
    assert fast.priorities()[[0, 1, 2]].tolist() == [9.0, -1.0, 30.0]


def _both():
    buffers = SortedRankReplay(8, 3, 1, seed=0), RankBasedReplay(8, 3, 1, seed=0)
    for buffer in buffers:
        fill(buffer, 8)
    return buffers


def test_a_refused_checkpoint_keeps_a_pending_write_back():
    for buffer in _both():
        bad = buffer.state_dict()
        bad["sampler"] = "approximate"
        buffer.update_priorities(np.array([0, 1]), np.array([50.0, -3.0]))
        with pytest.raises(Exception, match="approximate rank sampler"):
            buffer.load_state_dict(bad)
        assert buffer.priorities()[:2].tolist() == [50.0, -3.0] and buffer.max_priority == 50.0


def test_the_callers_arrays_may_change_after_the_write_back():
    seen = []
    for buffer in _both():
        batch = buffer.sample(3)
        indices, values = batch.indices, np.array([50.0, 40.0, 30.0])
        buffer.update_priorities(indices, values)
        indices[:] = 5
        values[:] = 0.0
        seen.append(buffer.priorities().tolist())
    assert seen[0] == seen[1]


def test_setting_max_priority_after_a_write_back():
    for buffer in _both():
        buffer.update_priorities(np.array([0]), np.array([50.0]))
        buffer.max_priority = 2.0
        assert buffer.max_priority == 2.0


@pytest.mark.parametrize("slots", [[0, 99], [-1, 0], [0, 8]])
def test_slots_that_are_not_stored_are_refused_at_the_call(slots):
    for buffer in _both():
        before = buffer.priorities()
        with pytest.raises(IndexError, match="slots must be stored ones, 0 to 7"):
            buffer.update_priorities(np.array(slots), np.array([5.0, 6.0]))
        buffer.add(np.zeros(3), np.zeros(1), 0.0, np.zeros(3), False)  # still usable
        buffer.sample(4)
        np.testing.assert_array_equal(buffer.priorities()[1:], before[1:])


def test_an_empty_write_back_changes_nothing():
    for buffer in _both():
        before = buffer.priorities()
        buffer.update_priorities(np.zeros(0, dtype=np.int64), np.zeros(0))
        np.testing.assert_array_equal(buffer.priorities(), before)


@pytest.mark.parametrize("capacity, alpha", [(10_000, 0.7), (777, 0.33), (64, 1.0)])
def test_the_compiled_draw_reads_eq12_as_rank_probabilities_computes_it(capacity, alpha):
    """The compiled draw divides the same table entries as `rank_probabilities`: the same numbers, in a
    buffer filling up and in a full one, and a new alpha is a new table."""
    from dnper_edu.replay import RankBasedReplay, rank_probabilities

    buffer = RankBasedReplay(capacity, 1, 1, alpha=alpha, seed=0)
    rng = np.random.default_rng(1)
    for i in range(capacity + 50):
        buffer.add(np.zeros(1), np.zeros(1), float(i), np.zeros(1), False)
        if i % 7 == 0 or i >= capacity:
            n = len(buffer)
            batch = buffer.sample(32)
            assert (batch.probabilities == rank_probabilities(n, alpha, batch.ranks)).all()
            buffer.update_priorities(batch.indices, rng.normal(size=32))
    buffer.set_alpha(alpha / 2)
    batch = buffer.sample(32)
    assert (batch.probabilities == rank_probabilities(capacity, alpha / 2, batch.ranks)).all()
    assert not np.allclose(batch.probabilities, rank_probabilities(capacity, alpha, batch.ranks))
