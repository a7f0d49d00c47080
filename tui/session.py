r"""Training off the UI loop: a session runs the `dnper_edu.training.Trainer` in a thread
or in a child process, and talks to the UI only through

* the training loop's **events** (and a periodic `BufferSnapshot`, and at most ~20 `EnvStep`
  events a second for the agent's drawing), put on a queue that the UI drains a few times per second;
* a **control channel**: pause, resume, step one update, save a checkpoint, stop.

The two backends have the same interface; ``benchmarks/tui_overhead.py`` measures both. In the
process backend the child's standard error goes to a log file (``RUN_DIR/tui-training.log``, or a
temporary file without a run folder), so that a crash of the child cannot scribble over the screen
and the UI can show its last line.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue
import signal
import sys
import tempfile
import threading
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from dnper_edu.config import Config
from dnper_edu.control import Control
from dnper_edu.errors import DnperError
from dnper_edu.events import EnvStep, EpisodeEnd, Event, Finished, Paused, UpdateLog, UpdateTrace

if TYPE_CHECKING:  # (torch loads with these: the child reports its progress before it imports them)
    from dnper_edu.algorithms import AlgoSpec
    from dnper_edu.training import Trainer

SNAPSHOT_INTERVAL = 0.25  # seconds between buffer snapshots (the UI refreshes at about 4 Hz)
FRAME_INTERVAL = 0.05  # seconds between EnvStep events forwarded to the UI (the agent's drawing)


@dataclass(frozen=True)
class Progress:
    """What the session is doing before its trainer is built (imports, the environment, a checkpoint)."""

    message: str


@dataclass(frozen=True)
class Started:
    """The session's trainer is built: the run's settings, what its algorithm is made of, and the history
    so far (a resumed run's)."""

    config: Config
    spec: AlgoSpec
    step: int
    episode: int
    run_dir: str | None
    returns: tuple[tuple[int, float], ...]
    updates: tuple[dict[str, Any], ...] = ()  # the rows of updates.csv so far (a resumed run)
    evals: tuple[tuple[int, float, float], ...] = ()  # (step, mean, std) of eval.csv so far
    log_path: str | None = None  # where the training process writes its errors

    @property
    def prioritized(self) -> bool:
        return self.spec.replay == "rank"


@dataclass(frozen=True)
class BufferSnapshot:
    """The replay buffer as the viewer draws it (a copy, taken in the training thread)."""

    step: int
    episode: int
    updates: int
    wall_time: float
    size: int
    capacity: int
    pos: int
    beta: float
    priorities: np.ndarray | None  # (S,) for rank-based replay, else None
    last_indices: np.ndarray | None
    last_weights: np.ndarray | None
    last_ranks: np.ndarray | None


@dataclass(frozen=True)
class Failed:
    """Training stopped on an error; ``message`` is one line for the user."""

    message: str


def snapshot(trainer: Trainer) -> BufferSnapshot:
    buffer = trainer.buffer
    ranked = buffer.prioritized
    return BufferSnapshot(
        step=trainer.step,
        episode=trainer.episode,
        updates=trainer.agent.n_updates,
        wall_time=trainer.wall_time,
        size=buffer.size,
        capacity=buffer.capacity,
        pos=buffer.pos,
        beta=trainer.beta(),
        priorities=buffer.priorities() if ranked else None,
        last_indices=None if buffer.last_indices is None else buffer.last_indices.copy(),
        last_weights=None if not ranked or buffer.last_weights is None else buffer.last_weights.copy(),
        last_ranks=None if not ranked or buffer.last_ranks is None else buffer.last_ranks.copy(),
    )


@dataclass
class Forwarder:
    """Observer in the training thread: forwards events, adds a buffer snapshot now and then, and
    thins the per-step events out to about 20 a second."""

    trainer_ref: list[Trainer]
    out: Any
    _last: float = 0.0
    _last_frame: float = field(default=0.0)
    _frame: EnvStep | None = None  # the newest step, if not forwarded yet

    def __call__(self, event: Event) -> None:
        now = time.perf_counter()
        if isinstance(event, EnvStep):
            self._frame = event
            if now - self._last_frame >= FRAME_INTERVAL:
                self._last_frame = now
                self.out.put(event)
                self._frame = None
            return
        urgent = isinstance(event, (UpdateTrace, Paused, Finished))
        if urgent and self._frame is not None:  # the agent as it is now, when training stops or steps
            self.out.put(self._frame)
            self._frame = None
        self.out.put(event)
        due = isinstance(event, (UpdateLog, EpisodeEnd)) and now - self._last >= SNAPSHOT_INTERVAL
        if (urgent or due) and self.trainer_ref:
            self._last = now
            self.out.put(snapshot(self.trainer_ref[0]))


def build_trainer(config: Config | None, run_dir: str | None, resume: str | None, forwarder: Forwarder,
                  control: Control, total_steps: int | None = None) -> Trainer:
    from dnper_edu.training import Trainer

    if resume is not None:  # total_steps: a new length for the resumed run (None: its own)
        trainer = Trainer.resume(resume, observers=[forwarder], control=control, total_steps=total_steps)
    else:
        trainer = Trainer(config, run_dir, observers=[forwarder], control=control)
    trainer.step_events = True
    forwarder.trainer_ref.append(trainer)
    return trainer


def _history(trainer: Trainer) -> tuple[tuple[dict[str, Any], ...], tuple[tuple[int, float, float], ...]]:
    """The update rows and evaluations a resumed run has already written to its folder."""
    from dnper_edu.runs import read_csv

    if trainer.run_dir is None:
        return (), ()
    path = trainer.run_dir.path
    updates: tuple[dict[str, Any], ...] = ()
    evals: tuple[tuple[int, float, float], ...] = ()
    if (path / "updates.csv").exists():
        table = read_csv(path / "updates.csv")
        n = len(table.get("step", ()))
        updates = tuple({k: (None if v[i] != v[i] else float(v[i])) for k, v in table.items()} for i in range(n))
    if (path / "eval.csv").exists():
        table = read_csv(path / "eval.csv")
        evals = tuple(zip(table["step"].astype(int).tolist(), table["mean_return"].tolist(),
                          table["std_return"].tolist(), strict=True)) if "step" in table else ()
    return updates, evals


def started_event(trainer: Trainer, log_path: str | None = None) -> Started:
    returns = tuple(zip(trainer.episode_end_steps, trainer.episode_returns, strict=True))
    updates, evals = _history(trainer)
    return Started(trainer.config, trainer.spec, trainer.step, trainer.episode,
                   None if trainer.run_dir is None else str(trainer.run_dir.path), returns, updates, evals, log_path)


def _train(trainer: Trainer, out: Any, log_path: str | None = None) -> None:
    out.put(started_event(trainer, log_path))
    out.put(snapshot(trainer))
    try:
        trainer.run()
    except DnperError as err:
        out.put(Failed(str(err)))
    except Exception as err:  # a bug: keep the UI alive long enough to say so
        traceback.print_exc()
        out.put(Failed(f"{type(err).__name__}: {err}"))


class _Session:
    """What both backends share: the control channel, the worker's life, draining the events."""

    backend = ""
    control: Any
    events: Any
    log_path: str | None = None
    _worker: Any  # a threading.Thread or a multiprocessing Process

    def start(self) -> None:
        self._worker.start()

    def pause(self) -> None:
        self.control.pause()

    def resume(self) -> None:
        self.control.resume()

    def step(self) -> None:
        self.control.step()

    def checkpoint(self) -> None:
        self.control.request_checkpoint()

    def stop(self) -> None:
        self.control.stop()

    def join(self, timeout: float | None = None) -> bool:
        self._worker.join(timeout)
        return not self._worker.is_alive()

    def terminate(self) -> None:
        """End a training side that hangs (a child process can be ended; a thread cannot, and ends with the app)."""

    def abandon(self) -> None:
        """Give up a start that has nothing to save yet (before the trainer is built): stop at once."""
        self.control.stop()

    @property
    def alive(self) -> bool:
        return self._worker.is_alive()

    @property
    def exitcode(self) -> int | None:
        return getattr(self._worker, "exitcode", None)

    def last_log_line(self) -> str:
        """The last line the training side wrote to its error log ('' if none)."""
        if not self.log_path or not Path(self.log_path).exists():
            return ""
        lines = [ln.strip() for ln in Path(self.log_path).read_text(errors="replace").splitlines() if ln.strip()]
        return lines[-1] if lines else ""

    _kept: list[Any] | None = None  # read by `drain`, not yet handed to `poll`
    _kept_lock = threading.Lock()  # (one for every session: drain and poll are rare and short)

    def _read(self) -> list[Any]:
        items = []
        while True:
            try:
                items.append(self.events.get_nowait())
            except (queue.Empty, OSError, ValueError):
                return items

    def drain(self) -> None:
        """Read what the training side sent, so that its pipe cannot fill, and keep it for the next `poll`
        (the lifeline does this while the app's main thread may be stuck: the app must still see each event,
        a Finished above all, or it would take the ended child for a dead one)."""
        with self._kept_lock:
            self._kept = (self._kept or []) + self._read()

    def poll(self) -> list[Any]:
        """Everything the training side sent since the last poll (with what `drain` kept meanwhile)."""
        with self._kept_lock:
            items, self._kept = (self._kept or []) + self._read(), None
        return items


class ThreadSession(_Session):
    """Training in a thread of the UI's process (torch releases the GIL inside its kernels)."""

    backend = "thread"

    def __init__(self, config: Config | None = None, run_dir: str | None = None, resume: str | None = None,
                 paused: bool = False, trainer: Trainer | None = None, total_steps: int | None = None) -> None:
        self.events = queue.Queue()
        self.control = Control(paused=paused)
        forwarder = Forwarder([], self.events)
        if trainer is not None:  # an already built trainer (tests, notebooks)
            trainer.observers.append(forwarder)
            trainer.control = self.control
            trainer.step_events = True
            forwarder.trainer_ref.append(trainer)
            self.trainer = trainer
        else:
            self.trainer = build_trainer(config, run_dir, resume, forwarder, self.control, total_steps)
        self._worker = threading.Thread(target=_train, args=(self.trainer, self.events), daemon=True,
                                        name="dnper-training")


def _child(config_dict: dict | None, run_dir: str | None, resume: str | None, paused: bool,
           events: Any, commands: Any, log_path: str, total_steps: int | None = None) -> None:
    """The child process: errors to the log file, build the trainer, serve the control channel, train."""
    log = open(log_path, "a", buffering=1)  # noqa: SIM115 (the child's stderr until it ends)
    os.dup2(log.fileno(), 2)  # also what C code and a dying interpreter write
    sys.stderr = log
    control = Control(paused=paused)
    # the app decides when to stop: a hang-up or Ctrl+C of the terminal reaches it, and it tells us;
    # a SIGTERM sent to us directly stops training like the app's q (the checkpoint is written)
    if hasattr(signal, "SIGHUP"):  # (Windows has none)
        signal.signal(signal.SIGHUP, signal.SIG_IGN)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, lambda signum, frame: control.stop())
    from .lifeline import release_signals

    release_signals()  # the app blocked SIGTERM and SIGHUP for its threads (and so for us): take them here
    parent = os.getppid()

    def watch_parent() -> None:  # the app died without a word (SIGKILL): stop and save, do not train on alone
        while not control.stop_requested:
            if os.getppid() != parent:
                control.stop()
                return
            time.sleep(0.5)

    threading.Thread(target=watch_parent, daemon=True).start()
    forwarder = Forwarder([], events)
    events.put(Progress("importing torch, gymnasium and the training code"))
    import dnper_edu.training  # noqa: F401 (the long part of the start, reported before it)

    config = None if config_dict is None else Config.from_dict(config_dict)
    events.put(Progress(f"resuming {resume}: loading its checkpoint, replaying its episode" if resume else
                        f"building {config.env_id}, the networks and the replay buffer"))
    try:
        trainer = build_trainer(config, run_dir, resume, forwarder, control, total_steps)
    except DnperError as err:
        events.put(Failed(str(err)))
        return

    def serve() -> None:
        actions = {"pause": control.pause, "resume": control.resume, "step": control.step,
                   "checkpoint": control.request_checkpoint, "stop": control.stop}
        while True:
            command = commands.get()
            actions[command]()
            if command == "stop":
                return

    threading.Thread(target=serve, daemon=True).start()
    _train(trainer, events, log_path)
    # everything is on disk (the checkpoint came before Finished): hand over the last events and leave
    # at once, without the interpreter's slow teardown (torch, threads), so that q ends the app quickly
    events.close()
    events.join_thread()
    log.flush()
    os._exit(0)


class ProcessSession(_Session):
    """Training in a child process: the UI and the training each get a core, no shared GIL."""

    backend = "process"

    def __init__(self, config: Config | None = None, run_dir: str | None = None, resume: str | None = None,
                 paused: bool = False, total_steps: int | None = None) -> None:
        ctx = mp.get_context("spawn")
        folder = resume or run_dir
        if folder is not None:
            Path(folder).mkdir(parents=True, exist_ok=True)
            self.log_path = str(Path(folder) / "tui-training.log")
        else:
            fd, self.log_path = tempfile.mkstemp(prefix="dnper-tui-", suffix=".log")
            os.close(fd)
        _quiet_resource_tracker(self.log_path)  # (before the queues: they start it)
        self.events = ctx.Queue()
        commands = ctx.Queue()
        self._worker = ctx.Process(
            target=_child, name="dnper-training", daemon=True,
            args=(None if config is None else config.to_dict(), run_dir, resume, paused, self.events, commands,
                  self.log_path, total_steps),
        )
        self.control = _RemoteControl(commands, paused)

    def terminate(self) -> None:
        """End the child now (it ends by itself right after Finished; this is for one that hangs)."""
        if self._worker.is_alive():
            self._worker.terminate()
            self._worker.join(timeout=5)

    def abandon(self) -> None:
        """End a child still importing or building (no step taken, nothing to save) without waiting for it."""
        self.control.stop()
        if self._worker.is_alive():
            self._worker.kill()
            self._worker.join(timeout=5)


def _quiet_resource_tracker(log_path: str) -> None:
    """multiprocessing's resource tracker, a process of its own started at the first queue, writes a warning
    about "leaked semaphores" to its standard error if the app is killed (kill -9): start it now with its
    standard error in the training log, so that the warning never lands on the terminal."""
    from multiprocessing import resource_tracker

    fd = os.open(log_path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o644)
    saved = os.dup(2)
    try:
        os.dup2(fd, 2)
        resource_tracker.ensure_running()
    finally:
        os.dup2(saved, 2)
        os.close(saved)
        os.close(fd)


class _RemoteControl(Control):
    """The UI side of a child's control channel: the same states as the child's `Control` (what the UI
    shows), and every request forwarded to the child, which acts on it."""

    def __init__(self, commands: Any, paused: bool) -> None:
        super().__init__(paused)
        self._commands = commands

    def pause(self) -> None:
        super().pause()
        self._commands.put("pause")

    def resume(self) -> None:
        super().resume()
        self._commands.put("resume")

    def step(self) -> None:
        if self.state == "paused":
            super().step()
            self._commands.put("step")

    def request_checkpoint(self) -> None:
        self._commands.put("checkpoint")

    def stop(self) -> None:
        super().stop()
        self._commands.put("stop")


def make_session(backend: str, **kwargs: Any) -> ThreadSession | ProcessSession:
    if backend == "thread":
        return ThreadSession(**kwargs)
    if backend == "process":
        return ProcessSession(**kwargs)
    raise ValueError(f"backend must be 'thread' or 'process', got {backend!r}")


__all__ = ["BufferSnapshot", "Failed", "ProcessSession", "Progress", "Started", "ThreadSession", "make_session",
           "snapshot"]
