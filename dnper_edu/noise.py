r"""Exploration noise $\mathcal{N}_t$ of eq. (1).

The behaviour policy adds noise to the deterministic actor,

$$
a_t = \mu(s_t \mid \theta^\mu) + \mathcal{N}_t \qquad (1)
$$

The paper uses Ornstein-Uhlenbeck (OU) noise, following Lillicrap et al. (2016): a
mean-reverting random walk whose successive values are correlated, which helps inertial systems
such as the pendulum or the mountain car to commit to a direction for a while:

$$
x_{t+1} = x_t + \theta (\mu - x_t)\,\mathrm{d}t + \sigma \sqrt{\mathrm{d}t}\;\varepsilon_t,
\qquad \varepsilon_t \sim \mathcal{N}(0, I).
$$

Gaussian noise (independent $\sigma\varepsilon_t$ every step) is the common modern
alternative (TD3, RL Baselines3 Zoo). Both work per action dimension and in the actor's
*normalised* action space $[-1, 1]^d$; the agent scales them to the environment's bounds.
"""

from __future__ import annotations

import numpy as np


class OrnsteinUhlenbeckNoise:
    r"""Ornstein-Uhlenbeck process, one independent process per action dimension.

    Args:
        size: number of action dimensions $d$.
        theta: mean-reversion rate $\theta$ (Lillicrap et al.: 0.15).
        sigma: diffusion scale $\sigma$ (Lillicrap et al.: 0.2).
        dt: time step $\mathrm{d}t$.
        mu: long-run mean $\mu$ (0).
        seed: seed of this noise's own random generator.

    Call `reset` at the start of every episode (the paper's Table I: "Initialize a random
    noise $N_t$" inside the episode loop).
    """

    def __init__(
        self,
        size: int,
        theta: float = 0.15,
        sigma: float = 0.2,
        dt: float = 1.0,
        mu: float = 0.0,
        seed: int | None = None,
    ) -> None:
        self.size = int(size)
        self.theta = float(theta)
        self.sigma = float(sigma)
        self.dt = float(dt)
        self.mu = float(mu)
        self.rng = np.random.default_rng(seed)
        self.x = np.full(self.size, self.mu)

    def reset(self) -> None:
        r"""Start a new episode: $x_0 = \mu$."""
        self.x = np.full(self.size, self.mu)

    def __call__(self) -> np.ndarray:
        r"""Advance the process one step and return $x_{t+1}$, shape ``(d,)``."""
        epsilon = self.rng.standard_normal(self.size)
        self.x = (
            self.x + self.theta * (self.mu - self.x) * self.dt + self.sigma * np.sqrt(self.dt) * epsilon
        )
        return self.x.copy()

    def state_dict(self) -> dict:
        """Everything needed to continue the exact same noise sequence."""
        return {"x": self.x.tolist(), "rng": self.rng.bit_generator.state}

    def load_state_dict(self, state: dict) -> None:
        self.x = np.asarray(state["x"], dtype=np.float64)
        self.rng.bit_generator.state = state["rng"]


class GaussianNoise:
    r"""Independent Gaussian noise $\sigma\varepsilon_t$ per step and action dimension.

    Args:
        size: number of action dimensions $d$.
        sigma: standard deviation $\sigma$ in the normalised action space.
        seed: seed of this noise's own random generator.
    """

    def __init__(self, size: int, sigma: float = 0.1, seed: int | None = None) -> None:
        self.size = int(size)
        self.sigma = float(sigma)
        self.rng = np.random.default_rng(seed)

    def reset(self) -> None:
        """Gaussian noise has no memory; nothing to reset."""

    def __call__(self) -> np.ndarray:
        return self.sigma * self.rng.standard_normal(self.size)

    def state_dict(self) -> dict:
        return {"rng": self.rng.bit_generator.state}

    def load_state_dict(self, state: dict) -> None:
        self.rng.bit_generator.state = state["rng"]


def make_noise(
    kind: str,
    size: int,
    sigma: float,
    theta: float = 0.15,
    dt: float = 1.0,
    seed: int | None = None,
) -> OrnsteinUhlenbeckNoise | GaussianNoise:
    """Build the exploration noise named by the config's ``noise`` setting (``ou`` or ``gaussian``)."""
    if kind == "ou":
        return OrnsteinUhlenbeckNoise(size, theta=theta, sigma=sigma, dt=dt, seed=seed)
    if kind == "gaussian":
        return GaussianNoise(size, sigma=sigma, seed=seed)
    raise ValueError(f"noise must be 'ou' or 'gaussian', got {kind!r}")
