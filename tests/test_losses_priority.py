"""Eq. (2), (4) and (14)."""

import pytest
import torch

from dnper_edu.losses import actor_loss, critic_loss
from dnper_edu.priority import dnper_priority, td_priority

T = torch.tensor


def test_critic_loss_by_hand():
    # sample 1: (2-1)^2 + (2-3)^2 = 2 ; sample 2: (1-2)^2 + (1-0)^2 = 2
    q, y = T([[1.0, 2.0], [3.0, 0.0]]), T([2.0, 1.0])
    assert critic_loss(q, y).item() == pytest.approx(2.0)
    assert critic_loss(q, y, T([1.0, 0.5])).item() == pytest.approx((2.0 + 1.0) / 2)
    assert critic_loss(q[:1], y).item() == pytest.approx((1.0 + 1.0) / 2)  # eq. (2) exactly, one critic


def test_critic_loss_shapes():
    with pytest.raises(AssertionError):
        critic_loss(T([[1.0, 2.0]]), T([[1.0], [2.0]]))
    with pytest.raises(AssertionError):
        critic_loss(T([[1.0, 2.0]]), T([1.0, 2.0]), T([[1.0], [1.0]]))


def test_actor_loss_min_or_q1():
    q_pi = T([[1.0, 4.0], [2.0, 3.0]])
    assert actor_loss(q_pi, "min").item() == pytest.approx(-2.0)  # mean(min) = mean(1, 3)
    assert actor_loss(q_pi, "q1").item() == pytest.approx(-2.5)
    with pytest.raises(ValueError, match="actor_objective"):
        actor_loss(q_pi, "max")


def test_dnper_priority_eq14_by_hand():
    delta, r = T([2.5, 3.0]), T([-1.0, 0.5])
    torch.testing.assert_close(dnper_priority(delta, r, 0.01), T([1.51, 3.51]))
    # Pendulum: a small TD error plus a large negative reward is a negative priority
    assert dnper_priority(T([0.3]), T([-9.0]), 1e-6).item() < 0


def test_td_priority():
    torch.testing.assert_close(td_priority(T([0.0, 2.0]), 1e-3), T([1e-3, 2.001]))
    with pytest.raises(AssertionError):
        dnper_priority(T([1.0, 2.0]), T([[1.0], [2.0]]), 0.0)


def test_eq10_and_eq14_on_numpy_views_are_the_tensors_numbers_bit_for_bit():
    """Training computes eq. 10 and 14 on NumPy views of the tensors: the same float32 bits."""
    from dnper_edu.targets import td_error

    gen = torch.Generator().manual_seed(3)
    y, q = torch.randn(2, 257, generator=gen) * 40, torch.randn(2, 257, generator=gen) * 40
    reward = torch.randn(257, generator=gen) * 7
    for eps in (1e-6, 0.01, 0.0):
        as_tensors = dnper_priority(td_error(y, q), reward, eps)
        on_views = dnper_priority(td_error(y.numpy(), q.numpy()), reward.numpy(), eps)
        assert on_views.dtype == as_tensors.numpy().dtype == "float32"
        assert (on_views.view("uint32") == as_tensors.numpy().view("uint32")).all()
        assert (td_priority(td_error(y[:1].numpy(), q[:1].numpy()), eps).view("uint32")
                == td_priority(td_error(y[:1], q[:1]), eps).numpy().view("uint32")).all()
    # the check can fail: a float64 computation is a different number
    wrong = dnper_priority(td_error(y.double().numpy(), q.double().numpy()), reward.double().numpy(), 1e-6)
    assert not (wrong.astype("float32") == dnper_priority(td_error(y, q), reward, 1e-6).numpy()).all()

