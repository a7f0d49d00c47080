r"""PPO from Stable-Baselines3, written into dnper-edu's run-folder format.

The paper also compares DNPER-DDPG with PPO (Schulman et al., 2017). We do not rebuild PPO: it
comes from Stable-Baselines3 (the optional ``compare`` extra) with SB3's own defaults, except the
settings the paper says all its algorithms share (discount factor, hidden sizes). The run folder
gets ``episodes.csv`` and ``eval.csv`` as any other run (``updates.csv`` stays empty), a
``config.json`` holding only the settings PPO uses (`PPO_SETTINGS`; none of DDPG's replay, noise or
learning rates), ``sb3.json`` with what SB3 actually ran (its version and every hyperparameter, read
back from the model), and a checkpoint holding only the policy's weights, so that ``dnper-edu eval``
and ``plot`` work on it and loading it never runs code. A PPO run cannot be resumed half-way.
"""

from __future__ import annotations

import contextlib
import json
import random
import time
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import numpy as np
import torch

from ..config import Config
from ..envs import make_env
from ..errors import require_extra
from ..evaluation import evaluate
from ..provenance import platform_record
from ..runs import RunDir
from ..training import torch_settings

PPO_SETTINGS = ("algo", "env_id", "seed", "total_steps", "gamma", "hidden_sizes", "eval_every", "eval_episodes",
                "log_every", "checkpoint_every", "threads", "portable")
"""The `Config` fields a PPO run uses; its config.json holds only these."""

SB3_HYPERPARAMETERS = ("learning_rate", "n_steps", "batch_size", "n_epochs", "gamma", "gae_lambda", "clip_range",
                       "clip_range_vf", "normalize_advantage", "ent_coef", "vf_coef", "max_grad_norm", "use_sde",
                       "sde_sample_freq", "target_kl")


def sb3_record(model: Any) -> dict[str, Any]:
    """What SB3 ran: its version, the PPO hyperparameters read back from ``model`` and its policy's shape."""
    import stable_baselines3

    def plain(value: Any) -> Any:
        if callable(value):  # SB3 wraps constants in schedules: record the value at the start
            value = value(1.0)
        return value if isinstance(value, (bool, int, float, str, type(None))) else repr(value)

    policy = model.policy
    return {
        "stable_baselines3": stable_baselines3.__version__,
        "algorithm": type(model).__name__,
        "hyperparameters": {name: plain(getattr(model, name)) for name in SB3_HYPERPARAMETERS},
        "policy": {"class": type(policy).__name__, "net_arch": model.policy_kwargs.get("net_arch"),
                   "activation_fn": policy.activation_fn.__name__, "ortho_init": policy.ortho_init,
                   "log_std_init": getattr(policy, "log_std_init", None),
                   "optimizer": policy.optimizer_class.__name__},
    }


def _ppo_class() -> Any:
    require_extra("stable_baselines3")
    from stable_baselines3 import PPO

    return PPO


def make_ppo(config: Config, env: Any) -> Any:
    """SB3 PPO with its defaults, the run's seed, discount factor and hidden sizes (and rollouts no
    longer than the whole budget, so that a small budget is not overshot)."""
    n_steps = min(2048, config.total_steps)
    return _ppo_class()(
        "MlpPolicy", env, gamma=config.gamma, seed=config.seed, device="cpu", verbose=0,
        n_steps=n_steps, batch_size=min(64, n_steps), policy_kwargs={"net_arch": list(config.hidden_sizes)},
    )


class PPOAgent:
    """A trained PPO policy behind the ``act(obs)`` interface that `evaluate` uses."""

    def __init__(self, model: Any) -> None:
        self.model = model

    def act(self, obs: np.ndarray, noise: np.ndarray | None = None) -> np.ndarray:
        action, _ = self.model.predict(obs, deterministic=True)
        return action


@contextlib.contextmanager
def global_random_state_kept() -> Iterator[None]:
    """Stable-Baselines3 seeds Python's, numpy's and torch's *global* generators; put them back after."""
    py, np_state, torch_state = random.getstate(), np.random.get_state(), torch.get_rng_state()
    try:
        yield
    finally:
        random.setstate(py)
        np.random.set_state(np_state)
        torch.set_rng_state(torch_state)


def train_ppo(config: Config, run_dir: str | Path) -> dict[str, Any]:
    """Train SB3 PPO for ``config.total_steps``; log episodes and evaluations like the Trainer does."""
    with global_random_state_kept(), torch_settings(config.threads, flush_denormal=False):
        return _train_ppo(config, run_dir)


def _train_ppo(config: Config, run_dir: str | Path) -> dict[str, Any]:
    require_extra("stable_baselines3")
    from stable_baselines3.common.callbacks import BaseCallback

    folder = RunDir(run_dir)
    env, eval_env = make_env(config.env_id), make_env(config.env_id)
    model = make_ppo(config, env)
    folder.create(config)
    (folder.path / "config.json").write_text(json.dumps({k: v for k, v in config.to_dict().items()
                                                         if k in PPO_SETTINGS}, indent=2) + "\n")
    (folder.path / "sb3.json").write_text(json.dumps(sb3_record(model), indent=2) + "\n")
    folder.record_platform(platform_record(), 0)
    logs = folder.open_logs()
    agent = PPOAgent(model)
    t0 = time.perf_counter()
    state = {"episode": 0, "ret": 0.0, "length": 0}

    def log_eval(step: int) -> None:
        returns = evaluate(agent, eval_env, config.eval_episodes, config.seed)
        logs["eval"].write({"step": step, "episode": state["episode"], "mean_return": float(returns.mean()),
                            "std_return": float(returns.std())})

    class Logger(BaseCallback):
        def _on_step(self) -> bool:
            state["ret"] += float(self.locals["rewards"][0])
            state["length"] += 1
            if self.locals["dones"][0]:
                state["episode"] += 1
                logs["episodes"].write({"episode": state["episode"], "step": self.num_timesteps,
                                        "return": state["ret"], "length": state["length"],
                                        "wall_time": round(time.perf_counter() - t0, 3)})
                state["ret"], state["length"] = 0.0, 0
            if config.eval_every and self.num_timesteps % config.eval_every == 0 \
                    and self.num_timesteps < config.total_steps:
                log_eval(self.num_timesteps)
            return self.num_timesteps < config.total_steps  # stop exactly at the budget

    model.learn(config.total_steps, callback=Logger())
    log_eval(config.total_steps)
    folder.save_checkpoint({
        "config": config.to_dict(),
        "ppo_policy": model.policy.state_dict(),
        "counters": {"step": config.total_steps, "episode": state["episode"],
                     "wall_time": time.perf_counter() - t0},
        "log_rows": {name: log.n_rows for name, log in logs.items()},
    })
    for log in logs.values():
        log.close()
    folder.unlock()
    return {"steps": config.total_steps, "episodes": state["episode"]}


def load_ppo_agent(config: Config, state: dict[str, Any]) -> tuple[PPOAgent, Any]:
    """Rebuild the PPO policy of a run folder from its weights (no SB3 pickle is ever loaded)."""
    env = make_env(config.env_id)
    with global_random_state_kept():
        model = make_ppo(config, env)
    model.policy.load_state_dict(state["ppo_policy"])
    return PPOAgent(model), env


def load_ppo_run(run_dir: str | Path) -> tuple[PPOAgent, Config, Any]:
    """The trained PPO agent of a run folder, its config and a fresh env (like `load_agent`)."""
    config, state = RunDir(run_dir).checkpoint_of_run()
    agent, env = load_ppo_agent(config, state)
    return agent, config, env
