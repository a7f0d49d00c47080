r"""The one training loop: environment $\leftrightarrow$ agent $\leftrightarrow$ buffer.

The CLI, the notebooks and the terminal app all run `Trainer`. It follows the paper's
Table I: act with exploration noise (eq. 1), store the transition, and once ``learning_starts``
steps have filled the buffer with random-action data, perform one update per environment step.

The loop reports what happens through **events** (`dnper_edu.events`: `EpisodeEnd`, `UpdateLog`,
`UpdateTrace`, `Evaluation`, `Checkpointed`, `Paused`, `Finished`, `EnvStep`) to any number of observers
(callables taking an event); the run folder's logs are one of them (`dnper_edu.runs.RunLog`). It never
draws or prints anything itself. A `dnper_edu.control.Control` lets another thread pause it, step it
one update at a time, or stop it.

Determinism: given the seed, the environment's reset seeds, the warm-up actions, the exploration
noise, the network initialisation, the replay sampler and the target noise each come from their own
generator, an independent child of the run's seed (`dnper_edu.seeding`), so the same seed gives
the same episode returns, run after run, and different seeds share no stream.

Global state: the loop sets torch's thread count and flushes denormal floats while it runs (both
measured to matter, see docs/performance.md) and restores the caller's values when it returns; it
never reseeds torch's or numpy's global generators.
"""

from __future__ import annotations

import time
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import torch

from . import portable, seeding
from .algorithms import Agent, AlgoSpec, make_replay, resolve_spec
from .checkpoint import restore_trainer, resume_trainer, trainer_state
from .config import Config
from .control import Control
from .envs import EnvInfo, env_info, make_env
from .errors import ConfigError, NumericalError
from .evaluation import evaluate
from .events import (
    Checkpointed,
    EnvStep,
    EpisodeEnd,
    Evaluation,
    Event,
    Finished,
    Observer,
    Paused,
    UpdateLog,
    UpdateTrace,
)
from .noise import make_noise
from .provenance import platform_record
from .replay import beta_by_step
from .runs import RunDir, RunLog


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


def kernels_recorded(config: Config) -> Config:
    """``config`` with the kernels this process really uses: torch chose them when it loaded, so a
    ``portable`` setting it cannot honour is an error (with what to do), and portable kernels that the
    environment chose are recorded."""
    if portable.active() == config.portable:
        return config
    if config.portable:
        raise ConfigError("portable is set, but this process chose its kernels when torch loaded: run "
                          "with dnper-edu train --portable (or call dnper_edu.portable.enable() before "
                          "importing torch)")
    return config.replace(portable=True)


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
        config = kernels_recorded(config)
        self.spec: AlgoSpec = resolve_spec(config)
        # every choice the algorithm makes is written out (config.json then says what ran: td3 with rank
        # replay records priority td)
        config = config.replace(replay=self.spec.replay, priority=self.spec.priority,
                                actor_objective=self.spec.actor_objective, policy_delay=self.spec.policy_delay)
        self.config = config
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
        self.run_dir = self.log = None
        if run_dir is not None:  # created only now that the config and environment passed their checks
            self.run_dir = RunDir(run_dir)
            self.run_dir.create(config)
            self.log = RunLog(self.run_dir)

        self.step = self.episode = self.episode_length = 0
        self.episode_return = 0.0
        self.episode_actions: list[np.ndarray] = []
        self.episode_returns: list[float] = []
        self.episode_end_steps: list[int] = []  # the step at which each episode ended
        self.best_return = -np.inf
        self.last_eval: Evaluation | None = None
        self._elapsed_before = 0.0  # wall time of earlier sessions of this run (resume)
        self._t0 = time.perf_counter()
        self._obs: np.ndarray | None = None
        self._last_metrics: dict[str, Any] = {}

    @classmethod
    def resume(
        cls, run_dir: str | Path, observers: Iterable[Observer] = (), control: Control | None = None,
        total_steps: int | None = None,
    ) -> Trainer:
        """Continue the run in ``run_dir`` from its last checkpoint (optionally to a new total)."""
        return resume_trainer(cls, run_dir, observers, control, total_steps)

    def emit(self, event: Event) -> None:
        """Send ``event`` to the run folder's logs and to every observer."""
        if self.log is not None:
            self.log(event)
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
        if self.log is not None:
            self.log.open()
        if self.run_dir is not None:  # where this session trains (platform.json; threads set just now)
            self.run_dir.record_platform(platform_record(), self.step)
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
            if self.log is not None:
                self.log.close()
            raise
        final = None
        if self.step >= cfg.total_steps:
            final = self.evaluate()
        elif reason == "done":
            reason = "partial"
        if reason == "stopped" or self.step >= cfg.total_steps:
            self.save_checkpoint()
        self.emit(Finished(self.step, reason, self.wall_time))
        if self.log is not None:
            self.log.close()
        return TrainResult(self.step, self.episode, reason, final, list(self.episode_returns))

    # -- checkpoints ------------------------------------------------------------------------
    def save_checkpoint(self) -> Path | None:
        """Write the whole training state to the run folder (atomically); emit `Checkpointed`."""
        if self.run_dir is None:
            return None
        self.log.open()
        path = self.run_dir.save_checkpoint(self.state_dict())
        self.emit(Checkpointed(self.step, path))
        return path

    def state_dict(self) -> dict[str, Any]:
        """Everything a checkpoint holds (`dnper_edu.checkpoint.trainer_state`)."""
        return trainer_state(self)

    def load_state_dict(self, state: dict[str, Any]) -> None:
        """Continue from a checkpoint's state (`dnper_edu.checkpoint.restore_trainer`)."""
        restore_trainer(self, state)


def train(config: Config, run_dir: str | Path | None = None, observers: Iterable[Observer] = ()) -> TrainResult:
    """Train with ``config`` from scratch (the one-call API used by the CLI and the notebooks)."""
    return Trainer(config, run_dir, observers).run()
