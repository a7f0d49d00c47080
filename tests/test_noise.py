"""Eq. (1): exploration noise."""

import numpy as np
import pytest

from dnper_edu.noise import GaussianNoise, OrnsteinUhlenbeckNoise, make_noise


def test_ou_mean_reversion_by_hand():
    # sigma = 0: x_{t+1} = x_t + theta (mu - x_t) dt. From x = 1, theta 0.15, dt 1: 0.85, 0.7225.
    noise = OrnsteinUhlenbeckNoise(1, theta=0.15, sigma=0.0, dt=1.0)
    noise.x = np.array([1.0])
    assert noise()[0] == pytest.approx(0.85)
    assert noise()[0] == pytest.approx(0.7225)


def test_ou_step_uses_sigma_sqrt_dt():
    # one step from x = mu = 0 is sigma * sqrt(dt) * eps, with eps the generator's first normal
    noise = OrnsteinUhlenbeckNoise(2, theta=0.15, sigma=0.3, dt=0.25, seed=7)
    eps = np.random.default_rng(7).standard_normal(2)
    np.testing.assert_allclose(noise(), 0.3 * 0.5 * eps)


def test_ou_reset_and_per_dimension():
    noise = OrnsteinUhlenbeckNoise(3, sigma=0.2, mu=0.5, seed=0)
    x = noise()
    assert x.shape == (3,)
    assert len(set(np.round(x, 12))) == 3  # independent per dimension
    noise.reset()
    np.testing.assert_array_equal(noise.x, [0.5, 0.5, 0.5])


def test_ou_stationary_std():
    # discrete OU with dt = 1: Var = sigma^2 / (1 - (1 - theta)^2)
    noise = OrnsteinUhlenbeckNoise(1, theta=0.15, sigma=0.2, seed=1)
    xs = np.array([noise()[0] for _ in range(60_000)])[1000:]
    assert xs.std() == pytest.approx(0.2 / np.sqrt(1 - 0.85**2), rel=0.08)


def test_seeded_and_resumable():
    a, b = OrnsteinUhlenbeckNoise(1, seed=3), OrnsteinUhlenbeckNoise(1, seed=3)
    assert [a()[0] for _ in range(5)] == [b()[0] for _ in range(5)]
    state = a.state_dict()
    expected = [a()[0] for _ in range(5)]
    b.load_state_dict(state)
    assert [b()[0] for _ in range(5)] == expected


def test_gaussian():
    noise = GaussianNoise(2, sigma=0.1, seed=0)
    xs = np.array([noise() for _ in range(20_000)])
    assert xs.shape == (20_000, 2)
    assert xs.std(axis=0) == pytest.approx([0.1, 0.1], rel=0.05)
    assert isinstance(make_noise("gaussian", 1, 0.1), GaussianNoise)
    with pytest.raises(ValueError, match="noise must be"):
        make_noise("pink", 1, 0.1)
