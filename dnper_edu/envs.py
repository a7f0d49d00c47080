r"""Creating and checking the environment.

DNPER-DDPG needs a continuous action space (a bounded `gymnasium.spaces.Box`) and a flat
vector observation. Anything else is refused with one line that says why and what to do.

The paper's environments were renamed by gymnasium 1.x: ``Pendulum-v0`` is ``Pendulum-v1`` and
``LunarLanderContinuous-v2`` is ``LunarLanderContinuous-v3``; ``MountainCarContinuous-v0`` stays.
"""

from __future__ import annotations

import difflib
from dataclasses import dataclass

import gymnasium as gym
import numpy as np

from .errors import EnvironmentSpecError

PAPER_RENAMES = {
    "Pendulum-v0": "Pendulum-v1",
    "LunarLanderContinuous-v2": "LunarLanderContinuous-v3",
}

#: the score that counts as solved (gymnasium's reward_threshold; -200 is the usual bar for Pendulum)
SOLVED_THRESHOLDS = {
    "Pendulum-v1": -200.0,
    "MountainCarContinuous-v0": 90.0,
    "LunarLanderContinuous-v3": 200.0,
}


@dataclass(frozen=True)
class EnvInfo:
    """What the agent needs to know about an environment."""

    env_id: str
    obs_dim: int
    act_dim: int
    action_low: np.ndarray
    action_high: np.ndarray
    max_episode_steps: int | None


def make_env(env_id: str) -> gym.Env:
    """Create ``env_id`` and check that DNPER-DDPG can train on it.

    Raises:
        EnvironmentSpecError: unknown id (with close matches), a missing extra such as Box2D,
            a discrete or unbounded action space, or an observation that is not a flat Box.
    """
    if env_id in PAPER_RENAMES:
        raise EnvironmentSpecError(
            f"env {env_id!r} is the paper's gym name; in gymnasium it is {PAPER_RENAMES[env_id]!r}"
        )
    try:
        env = gym.make(env_id)
    except gym.error.DependencyNotInstalled as err:
        hint = ' (install it with: pip install "dnper-edu[box2d]")' if "box2d" in str(err).lower() else ""
        raise EnvironmentSpecError(f"env {env_id!r} needs a package that is not installed{hint}") from None
    except gym.error.Error as err:
        if not isinstance(err, (gym.error.NameNotFound, gym.error.VersionNotFound, gym.error.NamespaceNotFound)):
            raise EnvironmentSpecError(f"env {env_id!r} could not be created: {err}") from None
        close = difflib.get_close_matches(env_id, list(gym.registry.keys()), n=3, cutoff=0.6)
        hint = f"; did you mean {', '.join(repr(c) for c in close)}?" if close else ""
        raise EnvironmentSpecError(f"unknown env {env_id!r}{hint}") from None
    except ImportError as err:
        raise EnvironmentSpecError(f"env {env_id!r} needs a package that is not installed: {err}") from None
    try:
        check_spaces(env_id, env)
    except EnvironmentSpecError:
        env.close()
        raise
    return env


def check_spaces(env_id: str, env: gym.Env) -> None:
    """Refuse action and observation spaces that DNPER-DDPG cannot handle."""
    act, obs = env.action_space, env.observation_space
    if not isinstance(act, gym.spaces.Box):
        raise EnvironmentSpecError(
            f"env {env_id!r} has a {type(act).__name__} action space; DNPER-DDPG needs continuous "
            "actions (a Box), e.g. Pendulum-v1, MountainCarContinuous-v0, LunarLanderContinuous-v3"
        )
    if len(act.shape) != 1 or not (np.all(np.isfinite(act.low)) and np.all(np.isfinite(act.high))):
        raise EnvironmentSpecError(
            f"env {env_id!r} needs a flat, bounded action Box; it has shape {act.shape}, "
            f"low {act.low}, high {act.high}"
        )
    if not isinstance(obs, gym.spaces.Box) or len(obs.shape) != 1:
        raise EnvironmentSpecError(
            f"env {env_id!r} has observation space {obs}; DNPER-DDPG needs a flat vector (a 1-d Box)"
        )


def env_info(env_id: str, env: gym.Env) -> EnvInfo:
    """The dimensions and per-dimension action bounds of a checked environment."""
    act = env.action_space
    return EnvInfo(
        env_id=env_id,
        obs_dim=int(env.observation_space.shape[0]),
        act_dim=int(act.shape[0]),
        action_low=np.asarray(act.low, dtype=np.float32),
        action_high=np.asarray(act.high, dtype=np.float32),
        max_episode_steps=env.spec.max_episode_steps if env.spec is not None else None,
    )
