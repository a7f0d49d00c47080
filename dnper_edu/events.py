r"""What the training loop tells its observers: one small, frozen record per thing that happened.

`dnper_edu.training.Trainer` never prints or draws; it sends these events to every observer (any
callable taking one event): the CLI's progress bar, the run folder's logs (`dnper_edu.runs.RunLog`), the
terminal app, the notebook stepper, your own function::

    from dnper_edu import Config, EpisodeEnd, Trainer

    def show(event):
        if isinstance(event, EpisodeEnd):
            print(event.episode, event.ret)

    Trainer(Config(total_steps=5_000), observers=[show]).run()

``step`` is always the number of environment steps taken so far, counted over the whole run (a resumed
run goes on counting).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np


@dataclass(frozen=True)
class EpisodeEnd:
    """A training episode ended (terminated, or cut by the time limit). A row of ``episodes.csv``."""

    step: int
    """Environment steps so far, this episode's last one included."""
    episode: int
    """Training episodes finished so far (1 for the first)."""
    ret: float
    r"""The episode's undiscounted return, $\sum_t r_t$, exploration noise and all."""
    length: int
    """Its number of steps."""
    wall_time: float
    """Seconds of training so far (earlier sessions of a resumed run included)."""


@dataclass(frozen=True)
class UpdateLog:
    """Every ``log_every``-th update: its losses, Q values and the buffer's priorities. A row of ``updates.csv``."""

    step: int
    """Environment steps so far."""
    update: int
    """Updates so far (this one included)."""
    metrics: dict[str, float]
    r"""``critic_loss`` (eq. 2), ``actor_loss`` (eq. 4; ``None`` in an update that did not move the actor),
    ``q1_mean`` and ``q2_mean`` (the mean of $Q_i(s_j, a_j)$ over the batch), ``q_gap``
    ($|\bar Q_1 - \bar Q_2|$, the gap between those two means), ``beta`` (eq. 13), and for rank-based
    replay ``priority_min``, ``priority_mean``, ``priority_max`` over every stored priority."""


@dataclass(frozen=True)
class UpdateTrace:
    """One update's every intermediate (sent for the updates run one at a time: `Control.step`)."""

    step: int
    """Environment steps so far."""
    trace: dict[str, Any]
    """The trace of `dnper_edu.algorithms.Agent.update`: see `dnper_edu.trace` for its keys."""


@dataclass(frozen=True)
class Evaluation:
    r"""A deterministic evaluation: ``eval_episodes`` episodes of $\mu(s)$ without noise, from start states
    fixed per run. A row of ``eval.csv``."""

    step: int
    """Environment steps of training so far."""
    episode: int
    """Training episodes finished so far."""
    mean_return: float
    """Mean undiscounted return over the evaluation episodes."""
    std_return: float
    """Their standard deviation (over episodes, not an error of the mean)."""
    returns: tuple[float, ...]
    """Each episode's return."""


@dataclass(frozen=True)
class Checkpointed:
    """A checkpoint was written (atomically) to ``path``."""

    step: int
    """Environment steps it holds."""
    path: Path
    """The checkpoint file."""


@dataclass(frozen=True)
class Paused:
    """The loop is waiting for a resume or a step (sent once each time it starts waiting)."""

    step: int
    """Environment steps so far."""
    updates: int
    """Updates so far."""


@dataclass(frozen=True)
class EnvStep:
    """One environment step: what the agent saw and did (sent only if ``Trainer.step_events``)."""

    step: int
    """Environment steps so far, this one included."""
    episode: int
    """Training episodes finished before this step."""
    obs: np.ndarray
    """The observation reached."""
    action: np.ndarray
    """The action taken (with exploration noise, or random during the warm-up)."""
    reward: float
    """The reward received."""


@dataclass(frozen=True)
class Finished:
    """`Trainer.run` returns."""

    step: int
    """Environment steps so far."""
    reason: str
    """``"done"`` (``total_steps`` reached), ``"partial"`` (``run(steps=...)`` ended), ``"stopped"`` (a stop
    request: a checkpoint was written), ``"error"``."""
    wall_time: float
    """Seconds of training so far."""


Event = EpisodeEnd | UpdateLog | UpdateTrace | Evaluation | Checkpointed | Paused | Finished | EnvStep
"""Any of the events."""
Observer = Callable[[Event], None]
"""What `dnper_edu.training.Trainer` calls with every event."""
