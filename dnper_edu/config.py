r"""One dataclass holds every setting of a run.

Defaults follow the paper's Section IV.B where it gives a value (buffer 10 000, batch 64,
$\gamma = 0.99$, actor lr $5\cdot10^{-4}$, critic lr $10^{-3}$,
$\tau = 0.005$, OU noise). What it leaves open was chosen by measurement; the field's help
says so, and ``docs/paper-notes.md`` gives the numbers.

Construction validates every field: a wrong type or an out-of-range value raises
`dnper_edu.errors.ConfigError` with one line naming the field and what is allowed.
"""

from __future__ import annotations

import dataclasses
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .errors import ConfigError

ALGORITHM_NAMES = ("ddpg", "per-ddpg", "td3", "dnper", "ppo")  # ppo: from Stable-Baselines3


def _setting(default: Any, help: str, **rules: Any) -> Any:
    """A dataclass field with a help string and validation rules (gt, ge, lt, le, choices)."""
    return field(default=default, metadata={"help": help, **rules})


@dataclass(frozen=True)
class Config:
    """Every setting of a training run. ``None`` in an algorithm override means "the algorithm's own".

    Each field's help is written once, in the field (``metadata["help"]``, read by `field_help`): the
    attributes below and ``dnper-edu train --help`` show that same text.
    """

    # -- what to train ----------------------------------------------------------------------
    algo: str = _setting(
        "dnper", "algorithm to train: dnper is DNPER-DDPG, ppo is Stable-Baselines3's PPO", choices=ALGORITHM_NAMES
    )
    env_id: str = _setting("Pendulum-v1", "gymnasium environment id (continuous actions)")
    seed: int = _setting(
        0, "random seed of networks, noise, replay and environment (one seed, independent streams)", ge=0
    )
    total_steps: int = _setting(20_000, "environment steps to train for (the random-action steps included)", gt=0)

    # -- the paper's Section IV.B -----------------------------------------------------------
    buffer_size: int = _setting(10_000, "replay capacity S (paper: 10 000)", gt=0)
    batch_size: int = _setting(64, "minibatch size M (paper: 64)", gt=0)
    gamma: float = _setting(0.99, "discount factor (paper: 0.99)", gt=0.0, le=1.0)
    actor_lr: float = _setting(5e-4, "actor learning rate (paper: 0.0005)", gt=0.0)
    critic_lr: float = _setting(1e-3, "critic learning rate (paper: 0.001)", gt=0.0)
    tau: float = _setting(0.005, "soft target update rate, eq. 5-6 (paper: 0.005)", gt=0.0, le=1.0)

    # -- left open by the paper: chosen by measurement ----------------------------------------
    hidden_sizes: tuple[int, ...] = _setting(
        (128, 128), "hidden layer widths of actor and critics (not given by the paper)"
    )
    learning_starts: int = _setting(
        1_000, "random-action steps before the first update (ours; the paper's Table I waits until t > S, "
        "its buffer size)", ge=1
    )
    noise: str = _setting("ou", "exploration noise of eq. 1", choices=("ou", "gaussian"))
    noise_sigma: float = _setting(0.2, "exploration noise scale, in units of the action half-range", ge=0.0)
    ou_theta: float = _setting(0.15, "OU mean reversion theta (Lillicrap et al.: 0.15)", ge=0.0)
    ou_dt: float = _setting(1.0, "OU time step dt of eq. 1 (1: one environment step)", gt=0.0)
    target_noise: float = _setting(0.2, "std of the target-policy noise of eq. 8-9 (TD3: 0.2)", ge=0.0)
    target_noise_clip: float = _setting(0.5, "clip of the target-policy noise (TD3: 0.5)", ge=0.0)
    alpha: float = _setting(0.7, "rank prioritisation exponent of eq. 12 (Schaul et al.: 0.7)", ge=0.0)
    beta0: float = _setting(0.5, "initial IS exponent of eq. 13, annealed to 1 (Schaul et al.: 0.5)", ge=0.0, le=1.0)
    beta_steps: int | None = _setting(
        None, "steps over which beta anneals to 1 (None: total_steps, fixed in config.json when the run starts)",
        gt=0,
    )
    priority_eps: float = _setting(1e-6, "epsilon of eq. 14 (and of |delta| + eps for PER-DDPG)", ge=0.0)
    rank_sampler: str = _setting(
        "indexed",
        "how rank-based replay finds the slot of a drawn rank: indexed (an exact order kept up to date, fast) "
        "or sorted (sort before every batch: the textbook reference, slow for big buffers); same batches",
        choices=("indexed", "sorted"),
    )

    # -- algorithm overrides, for ablations ---------------------------------------------------
    replay: str | None = _setting(None, "override the replay: uniform or rank", choices=("uniform", "rank"))
    priority: str | None = _setting(
        None, "override the priority: td (|delta| + eps) or dnper (eq. 14)", choices=("td", "dnper")
    )
    actor_objective: str | None = _setting(
        None, "override what the actor maximises: q1 or min (of the twin critics)", choices=("q1", "min")
    )
    policy_delay: int | None = _setting(None, "override the actor / target update delay", ge=1)

    # -- evaluation, logging, checkpoints -----------------------------------------------------
    eval_every: int = _setting(2_000, "steps between deterministic evaluations (0 = only at the end)", ge=0)
    eval_episodes: int = _setting(10, "episodes per evaluation, without exploration noise", gt=0)
    log_every: int = _setting(100, "updates between rows of updates.csv", gt=0)
    checkpoint_every: int = _setting(5_000, "steps between checkpoints (0 = only at the end)", ge=0)
    threads: int = _setting(1, "torch CPU threads (1 is fastest for these small networks)", gt=0)
    portable: bool = _setting(
        False, "train on the kernels every x86-64 processor has, so that any of them computes the same bits "
        "(dnper_edu.portable; slower)",
    )

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name, _coerce(f, getattr(self, f.name)))
        if self.batch_size > self.buffer_size:
            raise ConfigError(
                f"batch_size must be at most buffer_size ({self.buffer_size}), got {self.batch_size}"
            )
        if self.learning_starts < self.batch_size:
            raise ConfigError(
                f"learning_starts must be at least batch_size ({self.batch_size}), got {self.learning_starts}"
            )
        if self.algo != "ppo" and self.learning_starts >= self.total_steps:
            raise ConfigError(
                f"learning_starts ({self.learning_starts}) must be below total_steps ({self.total_steps}): "
                "the run would end before its first update"
            )

    # -- conversion -----------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["hidden_sizes"] = list(self.hidden_sizes)
        return d

    @classmethod
    def from_dict(cls, data: dict[str, Any], legacy: bool = False) -> Config:
        """Build a config from a mapping; unknown keys are an error (a typo must not be ignored).

        A config written by dnper-edu 0.1 (its rank sampler was approximate: ``sampler_refresh``) is
        refused with one line, or read with that setting dropped if ``legacy`` (to plot old runs).
        """
        if not isinstance(data, dict):
            raise ConfigError(f"a config must be a mapping of settings, got {type(data).__name__}")
        if "sampler_refresh" in data:
            if not legacy:
                raise ConfigError(
                    "this run was written by dnper-edu 0.1, whose rank sampler was approximate "
                    f"(sampler_refresh={data['sampler_refresh']}); it can be read but not resumed: start it again"
                )
            data = {k: v for k, v in data.items() if k != "sampler_refresh"}
        known = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise ConfigError(f"unknown setting {unknown[0]!r}; known settings: {', '.join(sorted(known))}")
        return cls(**data)

    @classmethod
    def load(cls, path: str | Path, legacy: bool = False) -> Config:
        """Read a config from a JSON file (``legacy``: see `from_dict`)."""
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except FileNotFoundError:
            raise ConfigError(f"config file {path} does not exist") from None
        except (json.JSONDecodeError, UnicodeDecodeError) as err:
            raise ConfigError(f"config file {path} is not valid JSON: {err}") from None
        return cls.from_dict(data, legacy=legacy)

    def save(self, path: str | Path) -> None:
        Path(path).write_text(json.dumps(self.to_dict(), indent=2) + "\n")

    def replace(self, **changes: Any) -> Config:
        """A copy with some settings changed (validated again)."""
        return dataclasses.replace(self, **changes)


def setting_field(name: str) -> dataclasses.Field:
    """The dataclass field of one setting of `Config` (its type, default, help and rules)."""
    return {f.name: f for f in dataclasses.fields(Config)}[name]


def field_help(name: str) -> str:
    """The help text of one setting, written once in its field (``Config``'s ``metadata["help"]``):
    the CLI's ``--help`` and the API page (``docs/griffe_config.py``) both show it."""
    return setting_field(name).metadata["help"]


def setting_allowed(name: str) -> str:
    """What a setting accepts, from its field's rules: ``an integer > 0``, ``one of ou, gaussian``."""
    return _allowed(setting_field(name))


def setting_help(name: str) -> str:
    """The help string of one setting, with its allowed values and default (the CLI's ``--help``)."""
    return f"{field_help(name)} [{setting_allowed(name)}; default {format_setting(setting_field(name).default)}]"


def format_setting(value: Any) -> str:
    """A setting as one types it on the command line: ``128,128``, ``none``, ``Pendulum-v1``."""
    if value is None:
        return "none"
    if isinstance(value, (tuple, list)):
        return ",".join(str(v) for v in value)
    return str(value)


def _allowed(f: dataclasses.Field) -> str:
    m = f.metadata
    if "choices" in m:
        return "one of " + ", ".join(m["choices"])
    parts = []
    if "gt" in m:
        parts.append(f"> {m['gt']}")
    if "ge" in m:
        parts.append(f">= {m['ge']}")
    if "lt" in m:
        parts.append(f"< {m['lt']}")
    if "le" in m:
        parts.append(f"<= {m['le']}")
    kind = _kind(f)
    return f"{kind} " + " and ".join(parts) if parts else kind


def _kind(f: dataclasses.Field) -> str:
    t = str(f.type)
    if t.startswith("tuple"):
        return "positive integers"
    if t.startswith("bool"):
        return "true or false"
    for name in ("int", "float", "str"):
        if t.startswith(name):
            return {"int": "an integer", "float": "a number", "str": "a string"}[name]
    return t


def _coerce(f: dataclasses.Field, value: Any) -> Any:
    """Check one field's type and range; return the value in its canonical type."""
    m, name, t = f.metadata, f.name, str(f.type)
    if value is None and "None" in t:
        return None
    if t.startswith("bool"):
        words = {"true": True, "yes": True, "1": True, "false": False, "no": False, "0": False}
        if isinstance(value, str) and value.lower() in words:
            return words[value.lower()]
        if not isinstance(value, bool):
            raise ConfigError(f"{name} must be true or false, got {value!r}")
        return value
    if t.startswith("tuple"):
        if isinstance(value, str):
            parts = value.replace(" ", "").split(",")
            if "" in parts:  # "64,,64" or "64,": a typo, not two layers
                raise ConfigError(f"{name} must be a non-empty list of positive integers, got {value!r}")
            value = [int(v) if v.isdigit() else v for v in parts]
        ok = isinstance(value, (list, tuple)) and len(value) > 0
        ok = ok and all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in value)
        if not ok:
            raise ConfigError(f"{name} must be a non-empty list of positive integers, got {value!r}")
        return tuple(value)
    if t.startswith("int"):
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                value = int(value)
            else:
                raise ConfigError(f"{name} must be {_allowed(f)}, got {value!r}")
    elif t.startswith("float"):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise ConfigError(f"{name} must be {_allowed(f)}, got {value!r}")
        value = float(value)
        if not math.isfinite(value):
            raise ConfigError(f"{name} must be a finite number, got {value!r}")
    elif t.startswith("str") and not isinstance(value, str):
        raise ConfigError(f"{name} must be {_allowed(f)}, got {value!r}")
    if "choices" in m and value not in m["choices"]:
        raise ConfigError(f"{name} must be {_allowed(f)}, got {value!r}")
    bad = (
        ("gt" in m and not value > m["gt"])
        or ("ge" in m and not value >= m["ge"])
        or ("lt" in m and not value < m["lt"])
        or ("le" in m and not value <= m["le"])
    )
    if bad:
        raise ConfigError(f"{name} must be {_allowed(f)}, got {value!r}")
    return value
