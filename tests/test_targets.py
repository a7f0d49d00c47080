"""Eq. (3), (5)-(6), (8)-(11): targets, target-policy noise, TD errors, soft updates."""

import numpy as np
import pytest
import torch
from torch import nn

from dnper_edu.networks import Actor
from dnper_edu.targets import clipped_target, soft_update, target_actions, td_error, td_target

T = torch.tensor


def test_td_target_by_hand():
    # y_i = r + gamma (1 - d) Q'_i; sample 2 is terminal so its future is dropped
    r, d = T([1.0, -2.0]), T([0.0, 1.0])
    q_next = T([[10.0, 20.0], [5.0, 30.0]])
    y = td_target(r, q_next, d, gamma=0.9)
    torch.testing.assert_close(y, T([[10.0, -2.0], [5.5, -2.0]]))


def test_clipped_target_is_min_over_critics():
    y = T([[10.0, -2.0], [5.5, -3.0]])
    torch.testing.assert_close(clipped_target(y), T([5.5, -3.0]))
    torch.testing.assert_close(clipped_target(y[:1]), y[0])  # one critic: eq. (3) unchanged


def test_td_error_eq10_by_hand():
    # |10-8| + |5.5-6| = 2.5 ; |-2+1| + |-2+4| = 3
    y = T([[10.0, -2.0], [5.5, -2.0]])
    q = T([[8.0, -1.0], [6.0, -4.0]])
    torch.testing.assert_close(td_error(y, q), T([2.5, 3.0]))


def test_shapes_are_asserted():
    # a (B, 1) meeting a (B,) would silently broadcast to (B, B)
    with pytest.raises(AssertionError, match=r"\(B,\)"):
        td_target(T([[1.0], [2.0]]), T([[1.0, 2.0]]), T([0.0, 0.0]), 0.9)
    with pytest.raises(AssertionError):
        td_error(T([[1.0, 2.0]]), T([[1.0], [2.0]]))
    with pytest.raises(AssertionError):
        clipped_target(T([1.0, 2.0]))


def test_soft_update_corrected_eq5_6():
    source, target = nn.Linear(2, 1), nn.Linear(2, 1)
    nn.init.constant_(source.weight, 1.0), nn.init.constant_(source.bias, 1.0)
    nn.init.constant_(target.weight, 0.0), nn.init.constant_(target.bias, 0.0)
    soft_update(target, source, tau=0.1)
    torch.testing.assert_close(target.weight, torch.full((1, 2), 0.1))
    soft_update(target, source, tau=0.1)  # 0.1 * 1 + 0.9 * 0.1
    torch.testing.assert_close(target.bias, T([0.19]))
    torch.testing.assert_close(source.weight, torch.ones(1, 2))  # the source is untouched


def _actor():
    torch.manual_seed(0)
    return Actor(3, np.array([-2.0, 0.0]), np.array([2.0, 1.0]), (8,))


def test_target_actions_without_noise_is_mu_prime():
    actor, s = _actor(), torch.randn(5, 3)
    a = target_actions(actor, s, n_critics=2, noise_std=0.0, noise_clip=0.5, independent=True)
    assert a.shape == (2, 5, 2)
    torch.testing.assert_close(a[0], actor(s).detach())
    torch.testing.assert_close(a[1], a[0])


def test_target_noise_independent_or_shared_and_clipped():
    actor, s = _actor(), torch.randn(400, 3)
    g = torch.Generator().manual_seed(0)
    with torch.no_grad():
        mu = actor(s)
        ind = target_actions(actor, s, 2, noise_std=0.2, noise_clip=0.5, independent=True, generator=g)
        shared = target_actions(actor, s, 2, noise_std=0.2, noise_clip=0.5, independent=False, generator=g)
        huge = target_actions(actor, s, 2, noise_std=100.0, noise_clip=0.5, independent=True, generator=g)
    assert not torch.allclose(ind[0], ind[1])  # N_t1 != N_t2 (eq. 8-9)
    torch.testing.assert_close(shared[0], shared[1])  # TD3: one draw for both critics
    half = actor.action_scale
    assert torch.all((huge - mu).abs() <= 0.5 * half + 1e-6)  # |N| <= c * h, per dimension
    assert torch.all(huge >= torch.tensor([-2.0, 0.0]) - 1e-6)
    assert torch.all(huge <= torch.tensor([2.0, 1.0]) + 1e-6)
    # noise std in each dimension is sigma * half-range (before clipping, mostly unclipped at 0.2 / 0.5)
    spread = (ind[0] - mu).std(dim=0)
    assert spread[0] > 3 * spread[1]  # dimension 0 has half-range 2, dimension 1 has 0.5
