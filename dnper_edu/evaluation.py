r"""Deterministic evaluation: the actor $\mu(s)$ without exploration noise.

Every evaluation of a run starts its episodes from the same states (seeds derived from the run's
seed), so that successive evaluation points differ only by what the agent learnt.
"""

from __future__ import annotations

from pathlib import Path

import gymnasium as gym
import numpy as np

from .algorithms import Agent, resolve_spec
from .config import Config
from .envs import env_info, make_env
from .errors import CheckpointError
from .runs import RunDir
from .seeding import episode_seed


def evaluation_seed(run_seed: int, episode: int) -> int:
    """The reset seed of evaluation episode ``episode`` of a run with seed ``run_seed``."""
    return episode_seed(run_seed, "evaluation", episode)


def evaluate(agent: Agent, env: gym.Env, episodes: int, run_seed: int) -> np.ndarray:
    """Undiscounted returns of ``episodes`` deterministic episodes, shape ``(episodes,)``."""
    returns = np.zeros(episodes)
    for i in range(episodes):
        obs, _ = env.reset(seed=evaluation_seed(run_seed, i))
        done = False
        while not done:
            obs, reward, terminated, truncated, _ = env.step(agent.act(obs))
            returns[i] += float(reward)
            done = terminated or truncated
    return returns


def load_agent(run_dir: str | Path) -> tuple[Agent, Config, gym.Env]:
    """The trained agent of a run folder (from its checkpoint), its config and a fresh env."""
    folder = RunDir(run_dir)
    config, state = folder.checkpoint_of_run()
    if config.algo == "ppo":
        raise CheckpointError(
            f"{folder.path} is a PPO run (Stable-Baselines3): load it with dnper_edu.study.sb3.load_ppo_run"
        )
    env = make_env(config.env_id)
    info = env_info(config.env_id, env)
    agent = Agent(resolve_spec(config), config, info.obs_dim, info.action_low, info.action_high)
    try:
        agent.load_state_dict(state["agent"])
    except (KeyError, RuntimeError) as err:
        first = str(err).splitlines()[0][:100]
        raise CheckpointError(f"{folder.checkpoint_path} does not match this run's networks ({first})") from None
    return agent, config, env
