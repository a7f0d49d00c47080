"""Actor with per-dimension bounds; K critics in one batched module."""

import numpy as np
import pytest
import torch

from dnper_edu.networks import Actor, Critics


def test_actor_scales_each_dimension_to_its_own_bounds():
    low, high = np.array([-2.0, 0.0, 10.0]), np.array([2.0, 1.0, 30.0])
    actor = Actor(4, low, high, (16,))
    torch.testing.assert_close(actor.action_scale, torch.tensor([2.0, 0.5, 10.0]))
    torch.testing.assert_close(actor.action_bias, torch.tensor([0.0, 0.5, 20.0]))
    with torch.no_grad():
        for p in actor.net.parameters():
            p.mul_(1000.0)  # saturate tanh: outputs reach the bounds of *each* dimension
        a = actor(torch.randn(256, 4))
    assert a.shape == (256, 3)
    for d in range(3):
        assert a[:, d].min() >= low[d] - 1e-5 and a[:, d].max() <= high[d] + 1e-5
        assert a[:, d].max() > high[d] - 1e-3 or a[:, d].min() < low[d] + 1e-3


def test_critics_shapes_and_independent_members():
    torch.manual_seed(0)
    critics = Critics(3, 2, n_critics=2, hidden_sizes=(8, 8))
    s, a = torch.randn(5, 3), torch.randn(5, 2)
    q = critics(s, a)
    assert q.shape == (2, 5)
    assert not torch.allclose(q[0], q[1])  # two networks with their own initial weights
    per_critic = critics(s, a.expand(2, 5, 2))  # one action per critic gives the same answer
    torch.testing.assert_close(per_critic, q)


def test_critic_member_equals_a_plain_mlp():
    critics = Critics(3, 1, n_critics=2, hidden_sizes=(4,))
    s, a = torch.randn(6, 3), torch.randn(6, 1)
    w0, b0 = critics.layers[0].weight[1], critics.layers[0].bias[1]
    w1, b1 = critics.layers[1].weight[1], critics.layers[1].bias[1]
    x = torch.cat([s, a], dim=1)
    expected = (torch.relu(x @ w0 + b0) @ w1 + b1).squeeze(-1)
    torch.testing.assert_close(critics(s, a)[1], expected)


def test_critic_shape_errors():
    critics = Critics(3, 1, n_critics=2, hidden_sizes=(4,))
    with pytest.raises(AssertionError, match="obs must be"):
        critics(torch.randn(5, 4), torch.randn(5, 1))
    with pytest.raises(AssertionError, match="action must be"):
        critics(torch.randn(5, 3), torch.randn(5, 2))
