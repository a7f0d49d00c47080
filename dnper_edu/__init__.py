r"""dnper-edu: learn DNPER-DDPG by rebuilding it.

DNPER-DDPG is DDPG with twin critics whose smaller target feeds the update (eq. 8-11) and
rank-based prioritized replay whose priority is the two critics' TD errors plus the reward
(eq. 12-14), with importance-sampling weights.

The small public API::

    from dnper_edu import Config, Trainer, train, read_run

    config = Config(algo="dnper", env_id="Pendulum-v1", total_steps=20_000, seed=0)
    result = train(config, run_dir="runs/dnper-pendulum")   # or Trainer(config, ...).run()
    run = read_run("runs/dnper-pendulum")                     # config + episodes/updates/eval logs
"""

from .algorithms import ALGORITHMS, Agent, AlgoSpec, resolve_spec
from .config import Config
from .errors import CheckpointError, ConfigError, DnperError, EnvironmentSpecError, NumericalError
from .runs import Run, RunDir, read_run
from .training import (
    Checkpointed,
    Control,
    EnvStep,
    EpisodeEnd,
    Evaluation,
    Finished,
    Paused,
    Trainer,
    TrainResult,
    UpdateLog,
    UpdateTrace,
    train,
)

__version__ = "0.1.0"

__all__ = [
    "ALGORITHMS",
    "Agent",
    "AlgoSpec",
    "CheckpointError",
    "Checkpointed",
    "Config",
    "ConfigError",
    "Control",
    "DnperError",
    "EnvStep",
    "EnvironmentSpecError",
    "EpisodeEnd",
    "Evaluation",
    "Finished",
    "NumericalError",
    "Paused",
    "Run",
    "RunDir",
    "TrainResult",
    "Trainer",
    "UpdateLog",
    "UpdateTrace",
    "read_run",
    "resolve_spec",
    "train",
]
