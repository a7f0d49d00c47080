r"""``dnper-edu compare``: a grid of algorithms x environments x seeds, each cell a run folder.

```text
GRID_DIR/
  grid.json                          the commands' settings (budgets, algorithms, seeds) and, under
                                     "cells", the platform each finished cell was trained on
  ENV/VARIANT/seedS/                 an ordinary run folder (config.json, *.csv, checkpoint.pt)
  ENV/VARIANT/seedS/summary.json     written when the cell is finished: its metrics
```

A cell with a ``summary.json`` is finished and skipped; a cell with a checkpoint is resumed from
it; a cell with neither is started afresh. Cells run in parallel on a local process pool (one
worker per core by default) or as Ray tasks (``backend="ray"``; every worker must see GRID_DIR,
e.g. on a shared file system).

Variants beyond the five algorithms take the paper's two ideas apart (ablations):

* ``dnper-no-reward``: eq. 14 without the reward, $p = \delta + \varepsilon$;
* ``dnper-actor-q1``: the actor maximises $Q_1$ instead of $\min(Q_1, Q_2)$;
* ``dnper-uniform``: twin critics and independent target noises, uniform replay.
"""

from __future__ import annotations

import json
import os
import shutil
import time
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from ..config import Config
from ..errors import ConfigError, DnperError, require_extra

#: name -> (algo, setting overrides)
VARIANTS: dict[str, tuple[str, dict[str, Any]]] = {
    "ddpg": ("ddpg", {}),
    "per-ddpg": ("per-ddpg", {}),
    "td3": ("td3", {}),
    "dnper": ("dnper", {}),
    "ppo": ("ppo", {}),
    "dnper-no-reward": ("dnper", {"priority": "td"}),
    "dnper-actor-q1": ("dnper", {"actor_objective": "q1"}),
    "dnper-uniform": ("dnper", {"replay": "uniform"}),
}

#: per-environment budgets and settings of the committed reproduction (experiments/budgets.json)
DEFAULT_BUDGETS: dict[str, dict[str, Any]] = {
    "Pendulum-v1": {"total_steps": 20_000, "eval_every": 1_000},
    "MountainCarContinuous-v0": {"total_steps": 100_000, "eval_every": 5_000, "noise_sigma": 0.5},
    "LunarLanderContinuous-v3": {"total_steps": 300_000, "eval_every": 10_000, "checkpoint_every": 20_000},
}


@dataclass(frozen=True)
class Cell:
    env_id: str
    variant: str
    seed: int
    path: str
    config: dict[str, Any]

    @property
    def label(self) -> str:
        return f"{self.env_id} {self.variant} seed {self.seed}"


def parse_seeds(text: str) -> list[int]:
    """``"0-4"``, ``"0,2,5"`` or ``"0-2,7"`` as a sorted list of seeds."""
    seeds: set[int] = set()
    try:
        for part in text.split(","):
            if "-" in part.strip()[1:]:
                lo, hi = part.split("-", 1)
                seeds.update(range(int(lo), int(hi) + 1))
            elif part.strip():
                seeds.add(int(part))
    except ValueError:
        raise ConfigError(f"--seeds must look like 0-4 or 0,1,2, got {text!r}") from None
    if not seeds or min(seeds) < 0:
        raise ConfigError(f"--seeds must name at least one seed >= 0, got {text!r}")
    return sorted(seeds)


def load_budgets(path: str | Path | None) -> dict[str, dict[str, Any]]:
    if path is None:
        return {k: dict(v) for k, v in DEFAULT_BUDGETS.items()}
    try:
        data = json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise ConfigError(f"budgets file {path} does not exist") from None
    except json.JSONDecodeError as err:
        raise ConfigError(f"budgets file {path} is not valid JSON: {err}") from None
    if not isinstance(data, dict) or not all(isinstance(v, dict) for v in data.values()):
        raise ConfigError(f"budgets file {path} must map environment ids to settings")
    return data


def plan(
    grid_dir: str | Path,
    variants: Sequence[str],
    envs: Sequence[str],
    seeds: Sequence[int],
    budgets: dict[str, dict[str, Any]],
    total_steps: int | None = None,
    base: dict[str, Any] | None = None,
) -> list[Cell]:
    """Every cell of the grid, its settings checked now (a typo fails before anything runs)."""
    unknown = [v for v in variants if v not in VARIANTS]
    if unknown:
        raise ConfigError(f"unknown algorithm {unknown[0]!r}; choose from {', '.join(VARIANTS)}")
    cells = []
    for env_id in envs:
        for variant in variants:
            algo, overrides = VARIANTS[variant]
            for seed in seeds:
                settings = {**(base or {}), **budgets.get(env_id, {}), **overrides,
                            "algo": algo, "env_id": env_id, "seed": seed}
                if total_steps is not None:
                    settings["total_steps"] = total_steps
                config = Config.from_dict(settings)
                path = Path(grid_dir) / env_id / variant / f"seed{seed}"
                cells.append(Cell(env_id, variant, seed, str(path), config.to_dict()))
    return cells


def run_cell(cell: Cell) -> dict[str, Any]:
    """Finish one cell (skip, resume or start it) and return its metrics; safe to call twice."""
    from ..runs import read_run, run_platform
    from ..training import Trainer
    from .metrics import run_metrics

    folder = Path(cell.path)
    summary = folder / "summary.json"
    if summary.exists():
        return json.loads(summary.read_text())
    config = Config.from_dict(cell.config)
    if config.algo == "ppo":
        from .sb3 import train_ppo

        shutil.rmtree(folder, ignore_errors=True)  # PPO cannot resume: redo it
        train_ppo(config, folder)
    elif (folder / "checkpoint.pt").exists():
        Trainer.resume(folder).run()
    else:
        shutil.rmtree(folder, ignore_errors=True)  # a start that died before its first checkpoint
        Trainer(config, folder).run()
    metrics = {"cell": asdict(cell) | {"config": None}, **run_metrics(read_run(folder))}
    metrics["variant"] = cell.variant
    metrics["platform"] = run_platform(folder)
    tmp = summary.with_suffix(".tmp")
    tmp.write_text(json.dumps(metrics, indent=2) + "\n")
    os.replace(tmp, summary)
    return metrics


def _pending(cells: Sequence[Cell]) -> list[Cell]:
    return [c for c in cells if not (Path(c.path) / "summary.json").exists()]


def run_grid(
    cells: Sequence[Cell],
    workers: int | None = None,
    backend: str = "local",
    ray_address: str | None = None,
    on_update: Callable[[int, int, list[str], dict[str, Any] | None], None] | None = None,
) -> list[dict[str, Any]]:
    """Run every unfinished cell; ``on_update(done, total, running, last_result)`` reports progress."""
    total, todo = len(cells), _pending(cells)
    done = total - len(todo)
    workers = workers or os.cpu_count() or 1
    notify = on_update or (lambda *a: None)
    notify(done, total, [], None)
    failed: list[str] = []
    if backend == "ray":
        _run_ray(todo, done, total, ray_address, workers, notify, failed)
    elif backend == "local":
        with ProcessPoolExecutor(max_workers=workers) as pool:
            running = {}
            queue = list(todo)
            while queue or running:
                while queue and len(running) < workers:
                    cell = queue.pop(0)
                    running[pool.submit(run_cell, cell)] = cell
                notify(done, total, [c.label for c in running.values()], None)
                finished, _ = wait(running, return_when=FIRST_COMPLETED)
                for future in finished:
                    cell = running.pop(future)
                    try:
                        result = future.result()
                    except DnperError as err:  # a user-level problem with one cell: finish the others
                        failed.append(f"{cell.label}: {err}")
                        continue
                    done += 1
                    record_platform(cell, result)
                    notify(done, total, [c.label for c in running.values()], result)
    else:
        raise ConfigError(f"--backend must be local or ray, got {backend!r}")
    if failed:
        raise DnperError(f"{len(failed)} of {len(todo)} cells failed, the others finished; first: {failed[0]}")
    return [json.loads((Path(c.path) / "summary.json").read_text()) for c in cells]


def _run_ray(todo: Sequence[Cell], done: int, total: int, address: str | None, workers: int,
             notify: Callable, failed: list[str]) -> None:
    require_extra("ray")
    import ray

    started_here = not ray.is_initialized()
    if started_here and address is None:  # a Ray instance of our own, on this machine, loopback only
        ray.init(num_cpus=workers, include_dashboard=False, log_to_driver=False, _node_ip_address="127.0.0.1")
    elif started_here:
        ray.init(address=address, log_to_driver=False)
    try:
        task = ray.remote(num_cpus=1)(run_cell)
        refs = {task.remote(cell): cell for cell in todo}
        while refs:
            notify(done, total, [c.label for c in refs.values()], None)
            ready, _ = ray.wait(list(refs), num_returns=1)
            for ref in ready:
                cell = refs.pop(ref)
                try:
                    result = ray.get(ref)
                except DnperError as err:  # Ray re-raises the task's error as a subclass of its type
                    failed.append(f"{cell.label}: {getattr(err, 'cause', err)}")
                    continue
                done += 1
                record_platform(cell, result)
                notify(done, total, [c.label for c in refs.values()], result)
    finally:
        if started_here:
            ray.shutdown()


def write_grid_file(grid_dir: str | Path, settings: dict[str, Any]) -> None:
    """Record a compare command in GRID_DIR/grid.json (every command that added cells is kept)."""
    path = Path(grid_dir) / "grid.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    history = json.loads(path.read_text()).get("commands", []) if path.exists() else []
    history.append({**settings, "started": time.strftime("%F %T")})
    cells = json.loads(path.read_text()).get("cells", {}) if path.exists() else {}
    _write_json(path, {"commands": history, "cells": cells})


def record_platform(cell: Cell, result: dict[str, Any]) -> None:
    """Note in grid.json the platform a finished cell was trained on (``None``: several, or not recorded)."""
    path = Path(cell.path).parents[2] / "grid.json"
    data = json.loads(path.read_text()) if path.exists() else {"commands": []}
    data.setdefault("cells", {})[f"{cell.env_id}/{cell.variant}/seed{cell.seed}"] = result.get("platform")
    _write_json(path, data)


def _write_json(path: Path, data: dict[str, Any]) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=2) + "\n")
    os.replace(tmp, path)
