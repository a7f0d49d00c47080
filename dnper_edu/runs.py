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
  .lock            held (an OS file lock) by the one process training the run; names its PID
```

The CSV files are append-only and flushed after every row. A checkpoint records how many rows each
file had, so resuming drops the rows written after it and no step appears twice. Checkpoints are
written atomically (temporary file, fsync, rename) and read with ``torch.load(weights_only=True)``:
loading one can never run code.

One process at a time trains a run folder: `RunDir.lock` takes an OS lock on ``.lock``
(``fcntl.flock``), which the kernel releases when the process ends however it ends, so a lock
left by a dead process never blocks anyone. A second trainer is refused with one line naming the
process that holds the folder.

A folder that cannot be written (its parent missing, no permission, the disk full) is a
`dnper_edu.errors.RunFolderError` naming the folder and the reason; when writing a checkpoint
fails, the previous one is left untouched and the message says where it is.
"""

from __future__ import annotations

import contextlib
import csv
import errno
import math
import os
import pickle
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from .config import Config
from .errors import CheckpointError, ConfigError, RunFolderError

try:
    import fcntl
except ImportError:  # Windows: no advisory locks; the folder is then not protected
    fcntl = None  # type: ignore[assignment]

CHECKPOINT_FORMAT = "dnper-edu-checkpoint"
CHECKPOINT_VERSION = 3  # 2: the python RNG state; 3: exact rank sampler, independent per-role streams
CHECKPOINT_NAME = "checkpoint.pt"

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
        if getattr(self, "_lock_file", None) is not None or fcntl is None:
            return
        path = self.path / ".lock"
        try:
            f = open(path, "a+")  # noqa: SIM115 (held open while training)
        except OSError as err:
            raise RunFolderError(f"cannot write to the run folder {self.path} ({_reason(err)})") from None
        try:
            fcntl.flock(f.fileno(), fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            f.seek(0)
            holder = f.read().strip() or "another process"
            f.close()
            raise RunFolderError(
                f"{self.path} is being trained by process {holder}; stop it first (one trainer per run folder)"
            ) from None
        f.seek(0)
        f.truncate()
        f.write(f"{os.getpid()}\n")
        f.flush()
        self._lock_file = f

    def unlock(self) -> None:
        """Release the folder (the kernel also does it when the process ends)."""
        f = getattr(self, "_lock_file", None)
        if f is not None:
            with contextlib.suppress(OSError):
                f.seek(0)
                f.truncate()
            f.close()  # closing the file releases the lock
            self._lock_file = None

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
