r"""A trainer's checkpoint: what it holds, how a run continues from it, exactly as if it had never stopped.

A checkpoint (``checkpoint.pt`` in the run folder, written by `dnper_edu.runs.RunDir.save_checkpoint`)
holds the networks, their targets and optimisers, the replay buffer with its priorities, the noise
process, every random generator, the counters, and the actions of the episode in progress. Resuming
rebuilds the trainer from the run's config, loads all of that, and replays the episode in progress in the
environment (whose state cannot be saved) up to the same point, so that the next step is the one the
run would have taken.
"""

from __future__ import annotations

import random
import time
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import torch

from .errors import CheckpointError
from .runs import RunDir, RunLog

if TYPE_CHECKING:
    from .control import Control
    from .events import Observer
    from .training import Trainer


def trainer_state(trainer: Trainer) -> dict[str, Any]:
    """Everything the checkpoint of ``trainer`` holds."""
    t = trainer
    return {
        "config": t.config.to_dict(),
        "agent": t.agent.state_dict(),
        "buffer": t.buffer.state_dict(),
        "noise": t.noise.state_dict(),
        "rng": t.rng.bit_generator.state,
        "torch_rng": torch.get_rng_state(),
        "python_rng": random.getstate(),  # unused by the library; kept so observers' draws resume too
        "counters": {
            "step": t.step, "episode": t.episode,
            "episode_return": t.episode_return, "episode_length": t.episode_length,
            "best_return": float(t.best_return), "wall_time": t.wall_time,
        },
        "episode_actions": torch.as_tensor(np.asarray(t.episode_actions, dtype=np.float32).reshape(-1, t.info.act_dim)),
        "episode_returns": list(t.episode_returns),
        "episode_end_steps": list(t.episode_end_steps),
        "log_rows": {} if t.log is None else t.log.rows(),
    }


def restore_trainer(trainer: Trainer, state: dict[str, Any]) -> None:
    """Load a checkpoint's state into a trainer built from the same config, and replay the episode in
    progress to where the checkpoint left it."""
    t = trainer
    t.agent.load_state_dict(state["agent"])
    t.buffer.load_state_dict(state["buffer"])
    t.noise.load_state_dict(state["noise"])
    t.rng.bit_generator.state = state["rng"]
    torch.set_rng_state(state["torch_rng"])
    version, internal, gauss = state["python_rng"]
    random.setstate((version, tuple(internal), gauss))
    c = state["counters"]
    t.step, t.episode = int(c["step"]), int(c["episode"])
    t.best_return = float(c["best_return"])
    t._elapsed_before = float(c["wall_time"])
    t._t0 = time.perf_counter()
    t.episode_returns = [float(r) for r in state["episode_returns"]]
    t.episode_end_steps = [int(s) for s in state["episode_end_steps"]]
    # bring the environment back to the same point of the same episode by replaying it
    noise_state = t.noise.state_dict()
    t._reset_episode()
    t.noise.load_state_dict(noise_state)
    for action in state["episode_actions"].numpy():
        t._obs, reward, _, _, _ = t.env.step(action)
        t.episode_actions.append(action)
        t.episode_length += 1
        t.episode_return += float(reward)
    if abs(t.episode_return - float(c["episode_return"])) > 1e-6:
        raise CheckpointError("the environment did not replay to the checkpointed state")


def resume_trainer(
    cls: type[Trainer], run_dir: str | Path, observers: Iterable[Observer], control: Control | None,
    total_steps: int | None,
) -> Trainer:
    """The trainer of the run in ``run_dir``, at its last checkpoint (``total_steps``: a new length)."""
    folder = RunDir(run_dir)
    folder.config()  # a folder that is not a run is refused before anything is written to it
    folder.lock()  # first: another trainer may be writing this folder right now
    try:
        config, state = folder.resumable(total_steps)
        trainer = cls(config, None, observers, control)
        trainer.run_dir, trainer.log = folder, RunLog(folder)
        folder.remove_stale_temporaries()
        restore_trainer(trainer, state)
        folder.truncate_logs(state["log_rows"])
        return trainer
    except BaseException:
        folder.unlock()
        raise
