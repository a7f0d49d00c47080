r"""User-facing errors.

Every mistake a user can make (a bad setting, an environment we cannot train on, a broken
checkpoint) raises a `DnperError` subclass whose message is one line naming the setting
and what is allowed. The CLI and the terminal app print that line and exit non-zero; they only
show a traceback with ``--debug``.
"""

from __future__ import annotations


class DnperError(Exception):
    """Base class of every error caused by user input rather than by a bug."""


class ConfigError(DnperError, ValueError):
    """A configuration value is missing, of the wrong type, or out of range."""


class EnvironmentSpecError(DnperError):
    """The environment cannot be created or is not a continuous-control task."""


class CheckpointError(DnperError):
    """A checkpoint or run folder is missing, corrupt, or belongs to another run."""


class NumericalError(DnperError):
    """Training produced a NaN or infinite value; the message names the step and quantity."""


class RunFolderError(DnperError):
    """A run folder cannot be written (missing parent, permission, full disk) or is in use."""


#: optional parts: module -> (what needs it, the extra that installs it)
EXTRAS = {
    "stable_baselines3": ("PPO comes from Stable-Baselines3", "compare"),
    "ray": ("--backend ray needs Ray", "ray"),
}


def require_extra(module: str) -> None:
    """Refuse, in one line naming the extra to install, when an optional part is missing (checked without
    importing it, so that nothing is started or created before the check)."""
    import importlib.util

    if importlib.util.find_spec(module) is None:
        what, extra = EXTRAS[module]
        raise ConfigError(f'{what}, which is not installed: pip install "dnper-edu[{extra}]"')
