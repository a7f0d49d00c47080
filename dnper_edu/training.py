r"""The one training loop: environment $\leftrightarrow$ agent $\leftrightarrow$ buffer.

The CLI, the notebooks and the terminal app all run `Trainer`. It follows the paper's
Table I: act with exploration noise (eq. 1), store the transition, and once ``learning_starts``
steps have filled the buffer with random-action data, perform one update per environment step.

The loop reports what happens through **events** (`EpisodeEnd`, `UpdateLog`,
`UpdateTrace`, `Evaluation`, `Checkpointed`, `Paused`, `Finished`) to any number
of observers (callables taking an event). It never draws or prints anything itself. A
`Control` lets another thread pause it, step it one update at a time, or stop it.

Determinism: given the seed, the environment's reset seeds, the warm-up actions, the exploration
noise, the network initialisation, the replay sampler and the target noise each come from their own
generator, an independent child of the run's seed (`dnper_edu.seeding`), so the same seed gives
the same episode returns, run after run, and different seeds share no stream.

Global state: the loop sets torch's thread count and flushes denormal floats while it runs (both
measured to matter, see docs/performance.md) and restores the caller's values when it returns; it
never reseeds torch's or numpy's global generators.
"""

from __future__ import annotations

import random
import threading
import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from . import seeding
from .algorithms import Agent, AlgoSpec, make_replay, resolve_spec
from .config import Config
from .envs import EnvInfo, env_info, make_env
from .errors import CheckpointError, NumericalError
from .evaluation import evaluate
from .noise import make_noise
from .replay import beta_by_step
from .runs import RunDir


# -- events ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class EpisodeEnd:
    step: int
    episode: int
    ret: float
    length: int
    wall_time: float


@dataclass(frozen=True)
class UpdateLog:
    step: int
    update: int
    metrics: dict[str, float]


@dataclass(frozen=True)
class UpdateTrace:
    step: int
    trace: dict[str, Any]


@dataclass(frozen=True)
class Evaluation:
    step: int
    episode: int
    mean_return: float
    std_return: float
    returns: tuple[float, ...]


@dataclass(frozen=True)
class Checkpointed:
    step: int
    path: Path


@dataclass(frozen=True)
class Paused:
    """The loop is waiting for a resume or a step (sent once each time it starts waiting)."""

    step: int
    updates: int


@dataclass(frozen=True)
class EnvStep:
    """One environment step: what the agent saw and did (sent only if ``Trainer.step_events``)."""

    step: int
    episode: int
    obs: np.ndarray
    action: np.ndarray
    reward: float


@dataclass(frozen=True)
class Finished:
    step: int
    reason: str  # "done" (total_steps reached), "partial" (run(steps=...) ended), "stopped", "error"
    wall_time: float


Event = EpisodeEnd | UpdateLog | UpdateTrace | Evaluation | Checkpointed | Paused | Finished | EnvStep
Observer = Callable[[Event], None]


# -- control channel ---------------------------------------------------------------------------
class Control:
    """Thread-safe pause / resume / step-one-update / stop, for a UI driving the loop."""

    def __init__(self, paused: bool = False) -> None:
        self._cond = threading.Condition()
        self.state = "paused" if paused else "running"  # running | paused | stepping
        self.stop_requested = False
        self.checkpoint_requested = False

    @property
    def paused(self) -> bool:
        return self.state == "paused"

    def pause(self) -> None:
        with self._cond:
            if self.state == "running":
                self.state = "paused"

    def resume(self) -> None:
        with self._cond:
            self.state = "running"
            self._cond.notify_all()

    def toggle(self) -> None:
        if self.state == "running":
            self.pause()
        else:
            self.resume()

    def step(self) -> None:
        """When paused, let the loop run until exactly one more update has happened."""
        with self._cond:
            if self.state == "paused":
                self.state = "stepping"
                self._cond.notify_all()

    def stop(self) -> None:
        with self._cond:
            self.stop_requested = True
            self._cond.notify_all()

    def request_checkpoint(self) -> None:
        """Ask the loop to write a checkpoint at its next safe point (also while paused)."""
        with self._cond:
            self.checkpoint_requested = True
            self._cond.notify_all()

    def take_checkpoint_request(self) -> bool:
        with self._cond:
            requested, self.checkpoint_requested = self.checkpoint_requested, False
            return requested

    def gate(self) -> bool:
        """Called by the loop before every env step: wait while paused; False once stop was asked."""
        with self._cond:
            while self.state == "paused" and not self.stop_requested and not self.checkpoint_requested:
                self._cond.wait(timeout=0.1)
            return not self.stop_requested

    def update_done(self) -> None:
        with self._cond:
            if self.state == "stepping":
                self.state = "paused"


def episode_seed(run_seed: int, episode: int) -> int:
    """The reset seed of training episode ``episode`` (so an episode can be replayed on resume)."""
    return seeding.episode_seed(run_seed, "episodes", episode)


def flush_denormal_enabled() -> bool:
    """Whether this thread flushes denormal floats to zero (torch can set it, not report it)."""
    return bool((torch.full((1,), 1e-38) * 0.01).item() == 0.0)


class torch_settings:
    """Set torch's thread count and denormal flushing for a block; restore the caller's on exit."""

    def __init__(self, threads: int, flush_denormal: bool = True) -> None:
        self.threads, self.flush_denormal = threads, flush_denormal

    def __enter__(self) -> torch_settings:
        self._threads, self._flush = torch.get_num_threads(), flush_denormal_enabled()
        torch.set_num_threads(self.threads)
        torch.set_flush_denormal(self.flush_denormal)
        return self

    def __exit__(self, *exc: Any) -> None:
        torch.set_num_threads(self._threads)
        torch.set_flush_denormal(self._flush)


@dataclass
class TrainResult:
    """What `Trainer.run` returns."""

    steps: int
    episodes: int
    reason: str
    final_eval: Evaluation | None
    episode_returns: list[float] = field(default_factory=list)


class Trainer:
    r"""Trains one agent on one environment, emitting events.

    Args:
        config: every setting of the run.
        run_dir: where to write logs and checkpoints (``None``: keep nothing on disk).
        observers: callables receiving every event.
        control: optional pause / step / stop channel.
    """

    def __init__(
        self,
        config: Config,
        run_dir: str | Path | None = None,
        observers: Iterable[Observer] = (),
        control: Control | None = None,
    ) -> None:
        if config.beta_steps is None:  # beta's horizon is fixed now, and recorded in config.json
            config = config.replace(beta_steps=config.total_steps)
        self.config = config
        self.spec: AlgoSpec = resolve_spec(config)
        self.env = make_env(config.env_id)
        self.eval_env = make_env(config.env_id)
        self.info: EnvInfo = env_info(config.env_id, self.env)
        self.agent = Agent(self.spec, config, self.info.obs_dim, self.info.action_low, self.info.action_high)
        self.buffer = make_replay(
            self.spec, config, self.info.obs_dim, self.info.act_dim, seed=seeding.seed_sequence(config.seed, "replay")
        )
        self.noise = make_noise(
            config.noise, self.info.act_dim, config.noise_sigma, config.ou_theta, config.ou_dt,
            seed=seeding.seed_sequence(config.seed, "exploration"),
        )
        self.rng = seeding.numpy_generator(config.seed, "warmup")  # warm-up actions
        self.observers: list[Observer] = list(observers)
        self.control = control
        self.step_events = False  # emit an EnvStep event after every environment step (a live view of the agent)
        self.run_dir = None
        if run_dir is not None:  # created only now that the config and environment passed their checks
            self.run_dir = RunDir(run_dir)
            self.run_dir.create(config)
        self._logs: dict[str, Any] = {}

        self.step = 0
        self.episode = 0
        self.episode_return = 0.0
        self.episode_length = 0
        self.episode_actions: list[np.ndarray] = []
        self.episode_returns: list[float] = []
        self.episode_end_steps: list[int] = []  # the step at which each episode ended
        self.best_return = -np.inf
        self.last_eval: Evaluation | None = None
        self._elapsed_before = 0.0  # wall time of earlier sessions of this run (resume)
        self._t0 = time.perf_counter()
        self._obs: np.ndarray | None = None
        self._last_metrics: dict[str, Any] = {}

    # -- the run folder --------------------------------------------------------------------
    @classmethod
    def resume(
        cls, run_dir: str | Path, observers: Iterable[Observer] = (), control: Control | None = None,
        total_steps: int | None = None,
    ) -> Trainer:
        """Continue the run in ``run_dir`` from its last checkpoint (optionally to a new total)."""
        folder = RunDir(run_dir)
        folder.config()  # a folder that is not a run is refused before anything is written to it
        folder.lock()  # first: another trainer may be writing this folder right now
        try:
            return cls._resume(folder, observers, control, total_steps)
        except BaseException:
            folder.unlock()
            raise

    @classmethod
    def _resume(
        cls, folder: RunDir, observers: Iterable[Observer], control: Control | None, total_steps: int | None
    ) -> Trainer:
        config = folder.config()
        if config.algo == "ppo":
            raise CheckpointError(f"{folder.path} is a PPO run (Stable-Baselines3): it cannot be resumed, only redone")
        state = folder.load_checkpoint()
        saved = state.get("config", {})
        for key in ("algo", "env_id"):
            if saved.get(key) != getattr(config, key):
                raise CheckpointError(
                    f"{folder.checkpoint_path} was written by a {key} {saved.get(key)!r} run, "
                    f"but {folder.path / 'config.json'} says {getattr(config, key)!r}"
                )
        if total_steps is not None and total_steps != config.total_steps:
            # beta keeps the horizon fixed when the run started (config.beta_steps)
            config = config.replace(total_steps=total_steps)
            config.save(folder.path / "config.json")
        trainer = cls(config, None, observers, control)
        trainer.run_dir = folder
        folder.remove_stale_temporaries()
        trainer.load_state_dict(state)
        folder.truncate_logs(state["log_rows"])
        return trainer

    def _open_logs(self) -> None:
        if self.run_dir is None or self._logs:
            return
        self._logs = self.run_dir.open_logs()

    def _log(self, event: Event) -> None:
        if not self._logs:
            return
        if isinstance(event, EpisodeEnd):
            self._logs["episodes"].write(
                {"episode": event.episode, "step": event.step, "return": event.ret,
                 "length": event.length, "wall_time": round(event.wall_time, 3)}
            )
        elif isinstance(event, UpdateLog):
            self._logs["updates"].write({"step": event.step, "update": event.update, **event.metrics})
        elif isinstance(event, Evaluation):
            self._logs["eval"].write(
                {"step": event.step, "episode": event.episode, "mean_return": event.mean_return,
                 "std_return": event.std_return}
            )

    def emit(self, event: Event) -> None:
        self._log(event)
        for observer in self.observers:
            observer(event)

    @property
    def wall_time(self) -> float:
        return self._elapsed_before + time.perf_counter() - self._t0

    # -- one environment step ---------------------------------------------------------------
    def _reset_episode(self) -> None:
        self._obs, _ = self.env.reset(seed=episode_seed(self.config.seed, self.episode))
        self.noise.reset()
        self.episode_return = 0.0
        self.episode_length = 0
        self.episode_actions = []

    def env_step(self) -> None:
        """Act (eq. 1), step the environment, store the transition; handle an episode's end."""
        if self._obs is None:
            self._reset_episode()
        low, high = self.info.action_low, self.info.action_high
        if self.step < self.config.learning_starts:
            action = self.rng.uniform(low, high).astype(np.float32)
        else:
            action = self.agent.act(self._obs, self.noise())
        next_obs, reward, terminated, truncated, _ = self.env.step(action)
        self.buffer.add(self._obs, action, float(reward), next_obs, terminated)
        if self.step_events:
            self.emit(EnvStep(self.step + 1, self.episode, next_obs, action, float(reward)))
        self.episode_actions.append(action)
        self.episode_return += float(reward)
        self.episode_length += 1
        self.step += 1
        self._obs = next_obs
        if terminated or truncated:
            self.episode += 1
            self.episode_returns.append(self.episode_return)
            self.episode_end_steps.append(self.step)
            self.best_return = max(self.best_return, self.episode_return)
            self.emit(EpisodeEnd(self.step, self.episode, self.episode_return, self.episode_length, self.wall_time))
            self._reset_episode()

    def update(self, trace: bool = False) -> dict[str, Any]:
        """One agent update (Table I's inner loop) with the current $\\beta$."""
        beta = self.beta()
        try:
            out = self.agent.update(self.buffer, beta, trace=trace)
        except NumericalError as err:
            kept = ""
            if self.run_dir is not None and self.run_dir.checkpoint_path.exists():
                kept = f"; the last good checkpoint is kept in {self.run_dir.path}"
            raise NumericalError(f"training stopped at step {self.step}: {err}{kept}") from None
        self._last_metrics = out
        if self.agent.n_updates % self.config.log_every == 0:
            self.emit(UpdateLog(self.step, self.agent.n_updates, self.update_metrics(beta)))
        if trace:
            self.emit(UpdateTrace(self.step, out["trace"]))
        return out

    def beta(self) -> float:
        r"""$\beta$ of eq. (13) now: annealed from $\beta_0$ to 1 over ``config.beta_steps``."""
        return beta_by_step(self.step, self.config.beta_steps or self.config.total_steps, self.config.beta0)

    def update_metrics(self, beta: float) -> dict[str, float]:
        """The row of updates.csv: this update's losses, Q means on its batch, priority stats."""
        out = self._last_metrics
        q_mean = out["q"].mean(dim=1).tolist()
        actor_loss = out.get("actor_loss")
        metrics: dict[str, float] = {
            "critic_loss": out["critic_loss"],
            "actor_loss": None if actor_loss is None else actor_loss.item(),
            "q1_mean": q_mean[0],
            "q2_mean": q_mean[1] if len(q_mean) > 1 else None,
            "q_gap": abs(q_mean[0] - q_mean[1]) if len(q_mean) > 1 else None,
            "beta": beta,
        }
        if self.buffer.prioritized:
            p = self.buffer.priority[: self.buffer.size]
            metrics.update(priority_min=float(p.min()), priority_mean=float(p.mean()), priority_max=float(p.max()))
        return metrics

    def evaluate(self) -> Evaluation:
        returns = evaluate(self.agent, self.eval_env, self.config.eval_episodes, self.config.seed)
        event = Evaluation(
            self.step, self.episode, float(returns.mean()), float(returns.std()), tuple(returns.tolist())
        )
        self.last_eval = event
        self.emit(event)
        return event

    # -- the loop ---------------------------------------------------------------------------
    def run(self, steps: int | None = None) -> TrainResult:
        """Train until ``total_steps`` (or for ``steps`` more steps), a stop request, or an error."""
        cfg = self.config
        if self.step >= cfg.total_steps:  # a finished run (resumed after its final checkpoint): nothing to add
            if self.run_dir is not None:
                self.run_dir.unlock()
            self.emit(Finished(self.step, "done", self.wall_time))
            return TrainResult(self.step, self.episode, "done", self.last_eval, list(self.episode_returns))
        if self.run_dir is not None:
            self.run_dir.lock()  # (a no-op if this trainer already holds it)
        # Tiny values in Adam's second moments are denormal floats, which this CPU handles several
        # times slower: flush them to zero while training (a per-thread processor setting, restored
        # on exit so that the caller's own numerics are left alone); see docs/performance.md.
        try:
            with torch_settings(cfg.threads, flush_denormal=True):
                return self._run(steps)
        finally:
            if self.run_dir is not None:
                self.run_dir.unlock()

    def _run(self, steps: int | None) -> TrainResult:
        cfg, control = self.config, self.control
        end = cfg.total_steps if steps is None else min(cfg.total_steps, self.step + steps)
        self._open_logs()
        self._t0 = time.perf_counter() - (self.wall_time - self._elapsed_before)
        reason = "done"
        try:
            announced = False
            while self.step < end:
                if control is not None:
                    if control.paused and not announced:
                        self.emit(Paused(self.step, self.agent.n_updates))
                        announced = True
                    if not control.gate():
                        reason = "stopped"
                        break
                    announced = control.paused  # still paused only if a checkpoint request woke the loop
                if control is not None and control.take_checkpoint_request():
                    self.save_checkpoint()
                    if control.paused:
                        continue
                self.env_step()
                if self.step >= cfg.learning_starts:
                    stepping = control is not None and control.state == "stepping"
                    self.update(trace=stepping)
                    if stepping:
                        control.update_done()
                if cfg.eval_every and self.step % cfg.eval_every == 0 and self.step < cfg.total_steps:
                    self.evaluate()
                if cfg.checkpoint_every and self.step % cfg.checkpoint_every == 0 and self.step < cfg.total_steps:
                    self.save_checkpoint()
        except BaseException:
            self.emit(Finished(self.step, "error", self.wall_time))
            self._close_logs()
            raise
        final = None
        if self.step >= cfg.total_steps:
            final = self.evaluate()
        elif reason == "done":
            reason = "partial"
        if reason == "stopped" or self.step >= cfg.total_steps:
            self.save_checkpoint()
        self.emit(Finished(self.step, reason, self.wall_time))
        self._close_logs()
        return TrainResult(self.step, self.episode, reason, final, list(self.episode_returns))

    def _close_logs(self) -> None:
        for log in self._logs.values():
            log.close()
        self._logs = {}

    # -- checkpoints ------------------------------------------------------------------------
    def save_checkpoint(self) -> Path | None:
        """Write the whole training state to the run folder (atomically); emit `Checkpointed`."""
        if self.run_dir is None:
            return None
        self._open_logs()
        path = self.run_dir.save_checkpoint(self.state_dict())
        self.emit(Checkpointed(self.step, path))
        return path

    def state_dict(self) -> dict[str, Any]:
        return {
            "config": self.config.to_dict(),
            "agent": self.agent.state_dict(),
            "buffer": self.buffer.state_dict(),
            "noise": self.noise.state_dict(),
            "rng": self.rng.bit_generator.state,
            "torch_rng": torch.get_rng_state(),
            "python_rng": random.getstate(),  # unused by the library; kept so observers' draws resume too
            "counters": {
                "step": self.step, "episode": self.episode,
                "episode_return": self.episode_return, "episode_length": self.episode_length,
                "best_return": float(self.best_return), "wall_time": self.wall_time,
            },
            "episode_actions": torch.as_tensor(
                np.asarray(self.episode_actions, dtype=np.float32).reshape(-1, self.info.act_dim)
            ),
            "episode_returns": list(self.episode_returns),
            "episode_end_steps": list(self.episode_end_steps),
            "log_rows": {name: log.n_rows for name, log in self._logs.items()},
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.agent.load_state_dict(state["agent"])
        self.buffer.load_state_dict(state["buffer"])
        self.noise.load_state_dict(state["noise"])
        self.rng.bit_generator.state = state["rng"]
        torch.set_rng_state(state["torch_rng"])
        version, internal, gauss = state["python_rng"]
        random.setstate((version, tuple(internal), gauss))
        c = state["counters"]
        self.step, self.episode = int(c["step"]), int(c["episode"])
        self.best_return = float(c["best_return"])
        self._elapsed_before = float(c["wall_time"])
        self._t0 = time.perf_counter()
        self.episode_returns = [float(r) for r in state["episode_returns"]]
        self.episode_end_steps = [int(s) for s in state["episode_end_steps"]]
        # bring the environment back to the same point of the same episode by replaying it
        noise_state = self.noise.state_dict()
        self._reset_episode()
        self.noise.load_state_dict(noise_state)
        for action in state["episode_actions"].numpy():
            self._obs, reward, _, _, _ = self.env.step(action)
            self.episode_actions.append(action)
            self.episode_length += 1
            self.episode_return += float(reward)
        if abs(self.episode_return - float(c["episode_return"])) > 1e-6:
            raise CheckpointError("the environment did not replay to the checkpointed state")


def train(config: Config, run_dir: str | Path | None = None, observers: Iterable[Observer] = ()) -> TrainResult:
    """Train with ``config`` from scratch (the one-call API used by the CLI and the notebooks)."""
    return Trainer(config, run_dir, observers).run()
