r"""A rich progress bar for a training run: steps, episodes, last return, steps per second, ETA.

It is an observer of the training loop's events, like the terminal app and the run logger.
"""

from __future__ import annotations

import contextlib
import time
from collections.abc import Iterator

from rich.console import Console
from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeRemainingColumn

from .training import EpisodeEnd, Evaluation, Event, Finished, Trainer, UpdateLog


class TrainingProgress:
    """Shows one run's progress on stderr; updates at most a few times per second."""

    def __init__(self, disable: bool = False, console: Console | None = None) -> None:
        self.disable = disable
        self.console = console or Console(stderr=True)
        self.progress: Progress | None = None
        self.task = None
        self.trainer: Trainer | None = None
        self._last = 0.0
        self._start_step = 0
        self._start_time = 0.0
        self.last_return = float("nan")
        self.last_eval = float("nan")

    @contextlib.contextmanager
    def attach(self, trainer: Trainer) -> Iterator[None]:
        self.trainer = trainer
        if self.disable:
            yield
            return
        cfg = trainer.config
        self.progress = Progress(
            TextColumn(f"[bold]{cfg.algo}[/] {cfg.env_id} s{cfg.seed}"),
            BarColumn(bar_width=20),
            MofNCompleteColumn(),
            TextColumn("ep {task.fields[episode]} ret {task.fields[ret]} eval {task.fields[eval]}"),
            TextColumn("{task.fields[sps]}/s"),
            TimeRemainingColumn(),
            console=self.console,
            transient=False,
        )
        self._start_step, self._start_time = trainer.step, time.perf_counter()
        self.task = self.progress.add_task(
            "train", total=cfg.total_steps, completed=trainer.step, episode=trainer.episode,
            ret="-", eval="-", sps="-",
        )
        with self.progress:
            yield

    def __call__(self, event: Event) -> None:
        if self.progress is None or self.trainer is None:
            return
        if isinstance(event, EpisodeEnd):
            self.last_return = event.ret
        elif isinstance(event, Evaluation):
            self.last_eval = event.mean_return
        now = time.perf_counter()
        if isinstance(event, (EpisodeEnd, Evaluation, UpdateLog, Finished)) and (
            now - self._last > 0.25 or isinstance(event, Finished)
        ):
            self._last = now
            step = self.trainer.step
            rate = (step - self._start_step) / max(1e-9, now - self._start_time)
            self.progress.update(
                self.task, completed=step, episode=self.trainer.episode,
                ret=f"{self.last_return:.0f}",
                eval="-" if self.last_eval != self.last_eval else f"{self.last_eval:.0f}",
                sps=f"{rate:.0f}",
            )
