r"""dnper-tui: watch DNPER-DDPG learn, and step through one update, in a terminal.

    dnper-tui                          # dnper on Pendulum-v1 with the defaults
    dnper-tui --algo td3 --seed 3      # any setting of dnper-edu train
    dnper-tui --paused                 # start paused: step through the very first updates
    dnper-tui --resume runs/NAME       # continue a run of the CLI or of this app

Keys: space pause/resume, n one update (when paused), c save a checkpoint, 1/2/3 tabs, q quit.
"""

from __future__ import annotations

import argparse
import asyncio
import sys
import time
from collections import deque
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rich.text import Text
from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.containers import Container
from textual.widgets import Footer, Static, TabbedContent, TabPane

from dnper_edu.cli import OneLineParser, add_config_options, config_from_args, default_run_dir
from dnper_edu.envs import make_env
from dnper_edu.errors import DnperError
from dnper_edu.runs import RunDir
from dnper_edu.training import Checkpointed, EpisodeEnd, Evaluation, Finished, Paused, UpdateLog, UpdateTrace

from .session import BufferSnapshot, Failed, Started, make_session
from .widgets import (
    BufferStrip,
    LossPlot,
    PriorityHistogram,
    QPlot,
    RankPlot,
    ReturnsPlot,
    StepTable,
    WeightsPlot,
)

REFRESH_HZ = 4.0
NARROW = 100  # columns under which panels stack


class Model:
    """What the UI knows, built only from the session's events."""

    def __init__(self) -> None:
        self.meta: Started | None = None
        self.returns: list[tuple[int, float]] = []
        self.evals: list[tuple[int, float, float]] = []
        self.updates: list[dict[str, Any]] = []
        self.snapshot: BufferSnapshot | None = None
        self.trace: dict[str, Any] | None = None
        self.trace_step = 0
        self.finished: Finished | None = None
        self.failed: str | None = None
        self.checkpoint: Checkpointed | None = None
        self.paused_at: tuple[int, int] | None = None  # (step, updates) where the loop last paused
        self.best = float("-inf")
        self._rate: deque[tuple[float, int]] = deque(maxlen=12)

    def apply(self, item: Any) -> None:
        if isinstance(item, Started):
            self.meta = item
            self.returns = list(item.returns)
            self.best = max((r for _, r in self.returns), default=float("-inf"))
        elif isinstance(item, EpisodeEnd):
            self.returns.append((item.step, item.ret))
            self.best = max(self.best, item.ret)
        elif isinstance(item, Evaluation):
            self.evals.append((item.step, item.mean_return, item.std_return))
        elif isinstance(item, UpdateLog):
            self.updates.append({"step": item.step, **item.metrics})
        elif isinstance(item, UpdateTrace):
            self.trace, self.trace_step = item.trace, item.step
        elif isinstance(item, BufferSnapshot):
            self.snapshot = item
            self._rate.append((item.wall_time, item.step))
        elif isinstance(item, Checkpointed):
            self.checkpoint = item
        elif isinstance(item, Paused):
            self.paused_at = (item.step, item.updates)
        elif isinstance(item, Finished) and item.reason != "partial":
            self.finished = item
        elif isinstance(item, Failed):
            self.failed = item.message

    def steps_per_second(self) -> float | None:
        if len(self._rate) < 2:
            return None
        (t0, s0), (t1, s1) = self._rate[0], self._rate[-1]
        return (s1 - s0) / (t1 - t0) if t1 > t0 and s1 > s0 else None


class DnperTui(App):
    """The terminal app. ``session`` is a `dnper_tui.session` backend (not yet started)."""

    CSS_PATH = "app.tcss"
    TITLE = "dnper-tui"
    ENABLE_COMMAND_PALETTE = False
    BINDINGS = [
        Binding("space", "toggle_pause", "pause"),
        Binding("n", "step", "1 update"),
        Binding("c", "checkpoint", "save"),
        Binding("1", "tab('training')", "train"),
        Binding("2", "tab('buffer')", "buffer"),
        Binding("3", "tab('step')", "step"),
        Binding("q", "quit_training", "quit"),
    ]

    def __init__(self, session: Any, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.session = session
        self.model = Model()
        self.stopping = False
        self.exit_status = 0
        self._dirty = True

    # -- layout ---------------------------------------------------------------------------------
    def compose(self) -> ComposeResult:
        yield Static(id="status")
        with TabbedContent(initial="training"):
            with TabPane("Training [1]", id="training"), Container(id="training-grid"):
                yield ReturnsPlot(id="returns")
                yield LossPlot(id="losses")
                yield QPlot(id="q")
            with TabPane("Buffer [2]", id="buffer"):
                with Container(id="buffer-grid"):
                    yield PriorityHistogram(id="histogram")
                    yield RankPlot(id="ranks")
                    yield WeightsPlot(id="weights")
                    yield Static(id="buffer-notes")
                yield BufferStrip(id="strip")
            with TabPane("Step [3]", id="step"):
                yield Static(id="step-summary")
                yield StepTable(id="step-table")
        yield Footer()

    def on_mount(self) -> None:
        self.set_class(self.size.width < NARROW, "narrow")
        self.session.start()
        self.set_interval(1.0 / REFRESH_HZ, self.refresh_view)
        self.refresh_view()

    def on_tabbed_content_tab_activated(self, event: TabbedContent.TabActivated) -> None:
        self._dirty = True
        self.call_after_refresh(self.refresh_view)

    def on_resize(self, event: Any) -> None:
        self.set_class(event.size.width < NARROW, "narrow")
        self._dirty = True

    # -- actions --------------------------------------------------------------------------------
    def action_toggle_pause(self) -> None:
        if self.model.finished or self.stopping:
            return
        if self.session.control.state == "running":
            self.session.pause()
        else:
            self.session.resume()
        self._dirty = True
        self.refresh_view()

    def action_step(self) -> None:
        if self.model.finished or self.stopping:
            return
        if self.session.control.state == "running":
            self.session.pause()
        self.session.step()
        self.refresh_view()

    def action_checkpoint(self) -> None:
        if self.model.finished:
            self.notify("training is done: the final checkpoint is saved")
            return
        self.session.checkpoint()

    def action_tab(self, tab: str) -> None:
        self.query_one(TabbedContent).active = tab
        self._dirty = True
        self.refresh_view()

    async def action_quit_training(self) -> None:
        """Stop training at its next safe point (it writes a checkpoint), then leave."""
        if self.stopping:
            return
        self.stopping = True
        self.session.stop()
        self.refresh_view()
        await asyncio.to_thread(self.session.join, 30.0)
        self.refresh_view()
        self.exit(self.exit_status)

    # -- refresh from the session's events, a few times per second ---------------------------
    def refresh_view(self) -> None:
        items = self.session.poll()
        for item in items:
            self.model.apply(item)
            if isinstance(item, UpdateTrace) and hasattr(self.session.control, "update_done"):
                self.session.control.update_done()
            if isinstance(item, Checkpointed) and not self.stopping and not isinstance(item, Finished):
                self.notify(f"checkpoint saved at step {item.step}: {item.path}", timeout=3)
            if isinstance(item, Failed):
                self.exit_status = 2
                self.notify(item.message, severity="error", timeout=30)
        if items:
            self._dirty = True
        self._draw_status()
        if not self._dirty:
            return
        self._dirty = False
        active = self.query_one(TabbedContent).active
        m, snap = self.model, self.model.snapshot
        if active == "training":
            self.query_one(ReturnsPlot).draw(m.returns, m.evals)
            self.query_one(LossPlot).draw(m.updates)
            self.query_one(QPlot).draw(m.updates)
        elif active == "buffer" and snap is not None and m.meta is not None:
            self.query_one(PriorityHistogram).draw(snap.priorities)
            self.query_one(RankPlot).draw(snap.size, m.meta.alpha, snap.last_ranks if m.meta.prioritized else None)
            self.query_one(WeightsPlot).draw(snap.last_weights, snap.last_ranks, snap.beta)
            self.query_one(BufferStrip).draw(snap.priorities, snap.size, snap.capacity, snap.pos, snap.last_indices)
            self.query_one("#buffer-notes", Static).update(self._buffer_notes())
        elif active == "step":
            self._draw_step()

    def _state(self) -> str:
        if self.model.failed:
            return "error"
        if self.stopping:
            return "stopping" if self.session.alive else "stopped"
        if self.model.finished is not None:
            return "done" if self.model.finished.reason == "done" else self.model.finished.reason
        return self.session.control.state

    def _draw_status(self) -> None:
        m, snap = self.model, self.model.snapshot
        status = self.query_one("#status", Static)
        if m.meta is None:
            status.update("starting: building the environment and the networks ...")
            return
        step = snap.step if snap else m.meta.step
        episode = snap.episode if snap else m.meta.episode
        state = self._state()
        rate = m.steps_per_second() if state == "running" else None
        eta = "-" if not rate else time.strftime("%M:%S", time.gmtime(max(0, m.meta.total_steps - step) / rate))
        last = f"{m.returns[-1][1]:.0f}" if m.returns else "-"
        best = f"{m.best:.0f}" if m.returns else "-"
        style = {"running": "bold green", "paused": "bold yellow", "stepping": "bold cyan", "done": "bold blue",
                 "error": "bold red"}.get(state, "bold magenta")
        width = max(40, self.size.width - 2)
        text = Text(no_wrap=True, overflow="ellipsis")
        text.append(f"{m.meta.algo} ", style="bold")
        text.append(f"{m.meta.env_id}  seed {m.meta.seed}  ")
        text.append(state.upper(), style=style)
        text.append(f"  step {step:,}/{m.meta.total_steps:,}  ep {episode}\n")
        line2 = f"last {last}  best {best}  " + (f"{rate:.0f} steps/s" if rate else "- steps/s") + f"  ETA {eta}"
        text.append(line2)
        if m.failed:
            text.append("  " + m.failed, style="red")
        elif m.meta.run_dir:
            saved = f" (saved at step {m.checkpoint.step})" if m.checkpoint else ""
            folder = f"  {m.meta.run_dir}{saved}"
            room = width - len(line2)
            if len(folder) > room:
                folder = "  …" + folder[-(room - 3):] if room > 10 else ""
            text.append(folder, style="dim")
        status.update(text)

    def _buffer_notes(self) -> Text:
        m, snap = self.model, self.model.snapshot
        text = Text()
        if snap is None or m.meta is None:
            return text
        text.append("Rank-based replay\n" if m.meta.prioritized else "Uniform replay\n", style="bold")
        if m.meta.prioritized and snap.priorities is not None and snap.size:
            negative = float((snap.priorities < 0).mean())
            text.append(f"stored {snap.size:,} of {snap.capacity:,}; {100 * negative:.0f}% of priorities < 0\n")
            text.append("only their order counts (eq. 12),\nso negative priorities are fine.\n")
            text.append(f"alpha {m.meta.alpha:g}: how much the ranks matter\n")
            text.append(f"beta {snap.beta:.3f}: how much eq. 13 corrects\n")
        else:
            text.append(f"stored {snap.size:,} of {snap.capacity:,}; every slot\nhas P = 1/S, weights are all 1.\n")
        text.append(f"updates so far: {snap.updates:,}", style="dim")
        return text

    def _draw_step(self) -> None:
        m = self.model
        summary = self.query_one("#step-summary", Static)
        table = self.query_one(StepTable)
        if m.trace is None:
            summary.update("Pause (space) and press n: one update runs and every number of eq. 8 to 14 for its "
                           "batch appears here, from the library's update trace.")
            return
        tr = m.trace
        actor = "-" if tr["actor_loss"] is None else f"{tr['actor_loss']:.4f}"
        summary.update(
            f"update {tr['update']} at step {m.trace_step} ({tr['algo']}), beta {tr['beta']:.3f}: "
            f"critic loss (eq. 2) {tr['critic_loss']:.4f}, actor loss (eq. 4) {actor}. "
            f"Rows by rank; y = min(y1, y2) (eq. 11); δ = |y1-Q1| + |y2-Q2| (eq. 10); p = δ + r + ε (eq. 14)."
        )
        if getattr(table, "_shown", None) is not tr:
            table.show(tr)
            table._shown = tr


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog="dnper-tui", description="Watch DNPER-DDPG learn, and step through one update.")
    add_config_options(parser)
    parser.add_argument("--out", type=Path, default=None, help="run folder (default: runs/ALGO-ENV-sSEED-TIME)")
    parser.add_argument("--resume", type=Path, default=None, metavar="RUN_DIR", help="continue a run")
    parser.add_argument("--paused", action="store_true", help="start paused (press n to step)")
    parser.add_argument("--backend", choices=("thread", "process"), default="process",
                        help="where training runs: a child process (default; measured 1.0x the headless speed, "
                             "a thread 0.7x: see docs/tui.md)")
    parser.add_argument("--debug", action="store_true", help="show tracebacks instead of one-line errors")
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        if args.resume is not None:
            folder = RunDir(args.resume)
            folder.load_checkpoint()  # a missing or broken run fails here, in one line
            folder.lock()  # ... and one that another process is training
            folder.unlock()
            config, run_dir = None, None
            make_env(RunDir(args.resume).config().env_id).close()
        else:
            config = config_from_args(args)
            run_dir = str(args.out or default_run_dir(config))
            make_env(config.env_id).close()
            if (Path(run_dir) / "config.json").exists():
                RunDir(run_dir).create(config)  # raises: the folder already holds a run
        session = make_session(args.backend, config=config, run_dir=run_dir,
                               resume=None if args.resume is None else str(args.resume), paused=args.paused)
    except DnperError as err:
        if args.debug:
            raise
        print(f"dnper-tui: error: {err}", file=sys.stderr)
        return 2
    app = DnperTui(session)
    status = app.run()
    if app.model.meta and app.model.meta.run_dir:
        print(f"run folder: {app.model.meta.run_dir}   (resume: dnper-tui --resume {app.model.meta.run_dir}, "
              f"or dnper-edu train --resume {app.model.meta.run_dir}; plot: dnper-edu plot {app.model.meta.run_dir})")
    if app.model.failed:
        print(f"dnper-tui: error: {app.model.failed}", file=sys.stderr)
    return int(status or app.exit_status or 0)


if __name__ == "__main__":
    sys.exit(main())
