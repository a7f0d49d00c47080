r"""dnper-edu: learn DNPER-DDPG by rebuilding it.

DNPER-DDPG is DDPG with twin critics whose smaller target feeds the update (eq. 8-11) and
rank-based prioritized replay whose priority is the two critics' TD errors plus the reward
(eq. 12-14), with importance-sampling weights.

The small public API::

    from dnper_edu import Config, Trainer, train, read_run

    config = Config(algo="dnper", env_id="Pendulum-v1", total_steps=20_000, seed=0)
    result = train(config, run_dir="runs/dnper-pendulum")   # or Trainer(config, ...).run()
    run = read_run("runs/dnper-pendulum")                     # config + episodes/updates/eval logs

The names below are imported when first used (``import dnper_edu`` alone loads neither torch nor
gymnasium, so that ``dnper-edu --help`` answers at once).
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

__version__ = "0.1.0"

#: public name -> the module that defines it
_WHERE = {
    "ALGORITHMS": "algorithms", "Agent": "algorithms", "AlgoSpec": "algorithms", "resolve_spec": "algorithms",
    "Config": "config",
    "Control": "control",
    "CheckpointError": "errors", "ConfigError": "errors", "DnperError": "errors", "EnvironmentSpecError": "errors",
    "NumericalError": "errors",
    "Run": "runs", "RunDir": "runs", "read_run": "runs",
    "Checkpointed": "events", "EnvStep": "events", "EpisodeEnd": "events", "Evaluation": "events",
    "Finished": "events", "Paused": "events", "UpdateLog": "events", "UpdateTrace": "events",
    "Trainer": "training", "TrainResult": "training", "train": "training",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str) -> Any:
    if name in _WHERE:
        value = getattr(importlib.import_module(f".{_WHERE[name]}", __name__), name)
        globals()[name] = value  # (the next look-up is an ordinary attribute)
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted([*globals(), *__all__])


if TYPE_CHECKING:  # for type checkers and editors: the same names, imported eagerly
    from .algorithms import ALGORITHMS, Agent, AlgoSpec, resolve_spec
    from .config import Config
    from .control import Control
    from .errors import CheckpointError, ConfigError, DnperError, EnvironmentSpecError, NumericalError
    from .events import Checkpointed, EnvStep, EpisodeEnd, Evaluation, Finished, Paused, UpdateLog, UpdateTrace
    from .runs import Run, RunDir, read_run
    from .training import Trainer, TrainResult, train
