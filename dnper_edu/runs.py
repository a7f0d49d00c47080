r"""A run's folder: its config, its logs, its checkpoint.

```text
runs/NAME/
  config.json      every setting of the run (dnper_edu.config.Config)
  episodes.csv     episode, step, return, length, wall_time          one row per training episode
  updates.csv      step, update, critic_loss, actor_loss, q1_mean,   one row every log_every updates
                   q2_mean, q_gap, priority_min, priority_mean,
                   priority_max, beta
  eval.csv         step, episode, mean_return, std_return            one row per evaluation
  checkpoint.pt    the latest checkpoint (networks, optimisers, buffer, noise, RNGs, counters)
  platform.json    where it was trained: one record per training session whose platform differs
                   from the one before (dnper_edu.provenance), with the step it started at
  .lock            held (an OS file lock) by the one process training the run; names its PID
```

The CSV files are append-only and flushed after every row. A checkpoint records how many rows each
file had, so resuming drops the rows written after it and no step appears twice. Checkpoints are
written atomically (temporary file, fsync, rename) and read with ``torch.load(weights_only=True)``:
loading one can never run code.

One process at a time trains a run folder: `RunDir.lock` takes an OS lock on ``.lock`` (the
`filelock` package: ``flock`` on Linux and macOS, ``msvcrt.locking`` on Windows), which the system
releases when the process ends however it ends, so a lock left by a dead process never blocks
anyone. A second trainer is refused with one line naming the process that holds the folder.

A folder that cannot be written (its parent missing, no permission, the disk full) is a
`dnper_edu.errors.RunFolderError` naming the folder and the reason; when writing a checkpoint
fails, the previous one is left untouched and the message says where it is.
"""

from __future__ import annotations

import contextlib
import csv
import errno
import json
import math
import os
import pickle
import tempfile
import time
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import filelock
import numpy as np
import torch

from .config import Config
from .errors import CheckpointError, ConfigError, RunFolderError
from .events import EpisodeEnd, Evaluation, UpdateLog

CHECKPOINT_FORMAT = "dnper-edu-checkpoint"
CHECKPOINT_VERSION = 3  # 2: the python RNG state; 3: exact rank sampler, independent per-role streams
CHECKPOINT_NAME = "checkpoint.pt"
PLATFORM_NAME = "platform.json"

COLUMNS = {
    "episodes": ("episode", "step", "return", "length", "wall_time"),
    "updates": (
        "step", "update", "critic_loss", "actor_loss", "q1_mean", "q2_mean", "q_gap",
        "priority_min", "priority_mean", "priority_max", "beta",
    ),
    "eval": ("step", "episode", "mean_return", "std_return"),
}


class CsvLog:
    """An append-only CSV file with a fixed header, flushed after every row."""

    def __init__(self, path: Path, columns: tuple[str, ...]) -> None:
        self.path = Path(path)
        self.columns = columns
        try:
            new = not self.path.exists() or self.path.stat().st_size == 0
            self._file = open(self.path, "a", newline="")  # noqa: SIM115 (kept open for the run)
            self._writer = csv.writer(self._file)
            if new:
                self._writer.writerow(columns)
                self._file.flush()
            self.n_rows = count_rows(self.path)
        except OSError as err:
            raise RunFolderError(f"cannot write a row of {self.path} ({_reason(err)})") from None

    def write(self, row: dict[str, Any]) -> None:
        try:
            self._writer.writerow([_fmt(row.get(c)) for c in self.columns])
            self._file.flush()
        except OSError as err:
            raise RunFolderError(f"cannot write a row of {self.path} ({_reason(err)})") from None
        self.n_rows += 1

    def close(self) -> None:
        self._file.close()


def _fmt(value: Any) -> str:
    if value is None:
        return ""
    if isinstance(value, float):
        return repr(value)
    return str(value)


def count_rows(path: Path) -> int:
    """Data rows in a CSV file (its header excluded)."""
    with open(path, newline="") as f:
        return max(0, sum(1 for _ in csv.reader(f)) - 1)


def truncate_rows(path: Path, n_rows: int) -> None:
    """Keep the header and the first ``n_rows`` data rows of a CSV file (drop a torn last line too)."""
    if not path.exists():
        return
    with open(path, newline="") as f:
        lines = f.read().splitlines(keepends=True)
    kept = lines[: n_rows + 1]
    if kept and not kept[-1].endswith("\n"):
        kept = kept[:-1]
    _atomic_write_bytes(path, "".join(kept).encode())


def read_csv(path: Path) -> dict[str, np.ndarray]:
    """A CSV log as one float array per column (empty cells are NaN)."""
    with open(path, newline="") as f:
        reader = csv.reader(f)
        header = next(reader, None)
        rows = [r for r in reader if len(r) == len(header or ())]
    if header is None:
        return {}
    return {
        name: np.array([float(r[i]) if r[i] != "" else math.nan for r in rows], dtype=np.float64)
        for i, name in enumerate(header)
    }


class RunDir:
    """The folder of one run: creates it, owns its logs, reads and writes its checkpoint."""

    def __init__(self, path: str | Path) -> None:
        self.path = Path(path)

    @property
    def checkpoint_path(self) -> Path:
        return self.path / CHECKPOINT_NAME

    def create(self, config: Config, overwrite: bool = False) -> None:
        """Start a new run folder; refuse to mix two runs in one folder."""
        if (self.path / "config.json").exists() and not overwrite:
            raise CheckpointError(
                f"{self.path} already holds a run; resume it with --resume {self.path}, "
                "or choose another --out"
            )
        try:
            self.path.mkdir(parents=True, exist_ok=True)
        except OSError as err:
            raise RunFolderError(f"cannot create the run folder {self.path} ({_reason(err)})") from None
        self.lock()
        try:
            for name in COLUMNS:
                (self.path / f"{name}.csv").unlink(missing_ok=True)
            self.checkpoint_path.unlink(missing_ok=True)
            (self.path / PLATFORM_NAME).unlink(missing_ok=True)
            config.save(self.path / "config.json")
        except OSError as err:
            raise RunFolderError(f"cannot write to the run folder {self.path} ({_reason(err)})") from None

    def config(self, legacy: bool = False) -> Config:
        """The run's settings (``legacy``: also read a dnper-edu 0.1 run, for plots and tables)."""
        path = self.path / "config.json"
        if not path.exists():
            raise CheckpointError(f"{self.path} is not a run folder (no config.json)")
        try:
            return Config.load(path, legacy=legacy)
        except ConfigError as err:
            raise CheckpointError(f"{path}: {err}") from None

    # -- one trainer per folder ----------------------------------------------------------------
    def lock(self) -> None:
        """Take the folder's lock for this process (again: a no-op), or refuse with the holder's PID."""
        if getattr(self, "_lock", None) is not None:
            return
        path = self.path / ".lock"
        lock = filelock.FileLock(path, timeout=0, thread_local=False)  # (released by whichever thread finishes)
        try:
            lock.acquire()
        except filelock.Timeout:
            holder = "another process"
            with contextlib.suppress(OSError, UnicodeDecodeError):  # (Windows: a locked file may not be read)
                holder = path.read_text().strip() or holder
            raise RunFolderError(
                f"{self.path} is being trained by process {holder}; stop it first (one trainer per run folder)"
            ) from None
        except OSError as err:
            raise RunFolderError(f"cannot write to the run folder {self.path} ({_reason(err)})") from None
        with contextlib.suppress(OSError):  # who holds it, for the message above (best effort)
            path.write_text(f"{os.getpid()}\n")
        self._lock = lock

    def unlock(self) -> None:
        """Release the folder (the operating system also does it when the process ends)."""
        lock = getattr(self, "_lock", None)
        if lock is not None:
            with contextlib.suppress(OSError):
                (self.path / ".lock").write_text("")
            lock.release()
            self._lock = None

    # -- where it was trained ----------------------------------------------------------------------
    def record_platform(self, record: dict[str, Any], step: int) -> None:
        """Add this session's platform to ``platform.json``, unless it is the one the last session recorded."""
        sessions = read_platforms(self.path)
        if sessions and {k: v for k, v in sessions[-1].items() if k not in ("step", "started")} == record:
            return
        sessions.append({"step": int(step), "started": time.strftime("%Y-%m-%d %H:%M:%S"), **record})
        try:
            text = json.dumps({"sessions": sessions}, indent=2) + "\n"
            _atomic_write_bytes(self.path / PLATFORM_NAME, text.encode())
        except OSError as err:
            raise RunFolderError(f"cannot write to the run folder {self.path} ({_reason(err)})") from None

    def open_logs(self) -> dict[str, CsvLog]:
        return {name: CsvLog(self.path / f"{name}.csv", cols) for name, cols in COLUMNS.items()}

    def truncate_logs(self, rows: dict[str, int]) -> None:
        for name, n in rows.items():
            truncate_rows(self.path / f"{name}.csv", int(n))

    def remove_stale_temporaries(self) -> None:
        """Temporary files left by a write that was killed half-way (the checkpoint itself is intact)."""
        for tmp in self.path.glob(f".{CHECKPOINT_NAME}.*.tmp"):
            tmp.unlink(missing_ok=True)

    def save_checkpoint(self, state: dict[str, Any]) -> Path:
        state = {"format": CHECKPOINT_FORMAT, "version": CHECKPOINT_VERSION, **state}
        try:
            save_atomic(state, self.checkpoint_path)
        except OSError as err:
            kept = (f"; the last good checkpoint is kept: {self.checkpoint_path}" if self.checkpoint_path.exists()
                    else "; there is no earlier checkpoint")
            raise RunFolderError(f"cannot write a checkpoint to {self.path} ({_reason(err)}){kept}") from None
        return self.checkpoint_path

    def load_checkpoint(self) -> dict[str, Any]:
        return load_checkpoint(self.checkpoint_path)

    def checkpoint_of_run(self) -> tuple[Config, dict[str, Any]]:
        """The run's config and its checkpoint, checked to belong together (same algorithm, same environment)."""
        config = self.config()
        state = self.load_checkpoint()
        saved = state.get("config", {})
        for key in ("algo", "env_id"):
            if saved.get(key) != getattr(config, key):
                raise CheckpointError(
                    f"{self.checkpoint_path} belongs to a run with {key} {saved.get(key)!r}, "
                    f"but {self.path / 'config.json'} says {getattr(config, key)!r}: it is another run's checkpoint"
                )
        return config, state

    def resumable(self, total_steps: int | None = None) -> tuple[Config, dict[str, Any]]:
        """What resuming the run needs: its config (with a new ``total_steps``, saved to config.json, if one is
        given) and its checkpoint. A PPO run is refused: Stable-Baselines3's runs cannot be resumed half-way."""
        if self.config().algo == "ppo":
            raise CheckpointError(f"{self.path} is a PPO run (Stable-Baselines3): it cannot be resumed, only redone")
        config, state = self.checkpoint_of_run()
        if total_steps is not None and total_steps != config.total_steps:
            config = config.replace(total_steps=total_steps)  # (beta keeps the horizon fixed at the start)
            config.save(self.path / "config.json")
        return config, state


class RunLog:
    """The run folder's three CSV logs, written from the training loop's events: an observer of
    `dnper_edu.training.Trainer`, which also tells it when to open and close the files."""

    def __init__(self, folder: RunDir) -> None:
        self.folder = folder
        self._logs: dict[str, CsvLog] = {}

    def open(self) -> None:
        if not self._logs:
            self._logs = self.folder.open_logs()

    def close(self) -> None:
        for log in self._logs.values():
            log.close()
        self._logs = {}

    def rows(self) -> dict[str, int]:
        """How many rows each log holds (a checkpoint records it: resuming drops the rows written after)."""
        return {name: log.n_rows for name, log in self._logs.items()}

    def __call__(self, event: Any) -> None:
        if not self._logs:
            return
        if isinstance(event, EpisodeEnd):
            self._logs["episodes"].write({"episode": event.episode, "step": event.step, "return": event.ret,
                                          "length": event.length, "wall_time": round(event.wall_time, 3)})
        elif isinstance(event, UpdateLog):
            self._logs["updates"].write({"step": event.step, "update": event.update, **event.metrics})
        elif isinstance(event, Evaluation):
            self._logs["eval"].write({"step": event.step, "episode": event.episode,
                                      "mean_return": event.mean_return, "std_return": event.std_return})


def save_atomic(obj: Any, path: Path) -> None:
    """``torch.save`` to a temporary file in the same folder, fsync, then rename over ``path``."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as f:
            torch.save(obj, f)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
        _fsync_dir(path.parent)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _reason(err: OSError) -> str:
    """An OS error as a few words: 'No space left on device', 'Permission denied' ..."""
    if err.errno is not None:
        return os.strerror(err.errno) if err.errno != errno.ENOSPC else "No space left on device: the disk is full"
    return str(err) or type(err).__name__


def _atomic_write_bytes(path: Path, data: bytes) -> None:
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    with os.fdopen(fd, "wb") as f:
        f.write(data)
        f.flush()
        os.fsync(f.fileno())
    os.replace(tmp, path)


def _fsync_dir(path: Path) -> None:
    try:
        fd = os.open(path, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def load_checkpoint(path: str | Path) -> dict[str, Any]:
    """Read a checkpoint safely; a missing, truncated, corrupt or foreign file is a one-line error."""
    path = Path(path)
    if not path.exists():
        raise CheckpointError(f"no checkpoint at {path}")
    try:
        state = torch.load(path, map_location="cpu", weights_only=True)
    except (RuntimeError, EOFError, pickle.UnpicklingError, zipfile.BadZipFile, ValueError, OSError) as err:
        first = str(err).strip().splitlines()[0] if str(err).strip() else type(err).__name__
        raise CheckpointError(f"{path} is not a readable dnper-edu checkpoint ({first[:120]})") from None
    if not isinstance(state, dict) or state.get("format") != CHECKPOINT_FORMAT:
        raise CheckpointError(f"{path} is not a dnper-edu checkpoint")
    if state.get("version") != CHECKPOINT_VERSION:
        why = (" (written before the exact rank sampler and independent random streams: it cannot be "
               "resumed exactly)" if state.get("version") in (1, 2) else "")
        raise CheckpointError(
            f"{path} has checkpoint version {state.get('version')}{why}; this dnper-edu reads version "
            f"{CHECKPOINT_VERSION}: start the run again, or resume it with the dnper-edu that wrote it"
        )
    return state


def read_platforms(path: str | Path) -> list[dict[str, Any]]:
    """The sessions of a run folder's ``platform.json`` (``[]`` if it has none, as runs before dnper-edu
    recorded platforms)."""
    file = Path(path) / PLATFORM_NAME
    if not file.exists():
        return []
    try:
        sessions = json.loads(file.read_text()).get("sessions", [])
    except (json.JSONDecodeError, UnicodeDecodeError, AttributeError):
        raise CheckpointError(f"{file} is not a platform record (JSON with a list of sessions)") from None
    return [s for s in sessions if isinstance(s, dict)]


def run_platform(path: str | Path) -> dict[str, Any] | None:
    """The platform a run was trained on, if every session had the same one (``None``: not recorded, or
    trained on several: then the first session's record is in `read_platforms`)."""
    from .provenance import differences

    sessions = read_platforms(path)
    if not sessions or any(differences(sessions[0], s) for s in sessions[1:]):
        return None
    return {k: v for k, v in sessions[0].items() if k not in ("step", "started")}


@dataclass
class Run:
    """A run folder read back: its config and its three logs as column arrays."""

    path: Path
    config: Config
    episodes: dict[str, np.ndarray]
    updates: dict[str, np.ndarray]
    eval: dict[str, np.ndarray]


def read_run(path: str | Path) -> Run:
    """Read a run folder written by ``dnper-edu train``, the notebooks or ``dnper-tui``."""
    run_dir = RunDir(path)
    config = run_dir.config(legacy=True)
    logs = {}
    for name, cols in COLUMNS.items():
        file = run_dir.path / f"{name}.csv"
        logs[name] = read_csv(file) if file.exists() else {c: np.zeros(0) for c in cols}
    return Run(run_dir.path, config, logs["episodes"], logs["updates"], logs["eval"])
