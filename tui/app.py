r"""dnper-tui: watch DNPER-DDPG learn, and step through one update, in a terminal.

    dnper-tui                          # dnper on Pendulum-v1 with the defaults
    dnper-tui --algo td3 --seed 3      # any setting of dnper-edu train
    dnper-tui --paused                 # start paused: step through the very first updates
    dnper-tui --resume runs/NAME       # continue a run of the CLI or of this app

Every way out (q, Ctrl+Q, Ctrl+C, SIGTERM, SIGHUP, a terminal that goes away) stops training at its next
safe point, writes the checkpoint and ends the app; where the terminal is still there, it is restored and
the command that resumes the run is printed (`dnper_tui.lifeline`).
"""

from __future__ import annotations

import asyncio
import sys
import time
from typing import Any

from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.widgets import Footer, Static, TabbedContent, TabPane

from dnper_edu.events import Checkpointed, Finished, Paused, UpdateTrace

from .help import HelpScreen, help_text
from .model import Model, format_eta, status_text
from .panels import BufferPanel, StepPanel, TrainingPanel
from .session import Failed
from .widgets import SMOOTHING, WINDOWS, View

REFRESH_HZ = 4.0
NARROW = 100  # columns under which panels stack
SHORT = 24  # rows under which the agent's drawing gives its rows to the plots
SMALLEST = (60, 20)  # columns, rows: below, the app says the terminal is too small (every plot gets rows)


KEYS_BOUND = [  # (q and ? first: a narrow footer cuts the last ones, and leaving and help must always show)
    Binding("q", "quit_training", "quit"),
    Binding("question_mark,h,f1", "help", "help", key_display="?"),
    Binding("space", "pause", "pause"),
    Binding("space", "resume", "resume"),
    Binding("n", "step", "1 update"),
    Binding("c", "checkpoint", "save"),
    Binding("s", "smoothing", "smooth"),
    Binding("w", "window", "window"),
    Binding("1", "tab('training')", "train", show=False),
    Binding("2", "tab('buffer')", "buffer", show=False),
    Binding("3", "tab('step')", "step", show=False),
    Binding("ctrl+q", "quit_training", "quit", show=False, priority=True),
    Binding("ctrl+c", "interrupt", "quit", show=False, priority=True),
]


class DnperTui(App):
    """The terminal app. ``session`` is a `dnper_tui.session` backend (not yet started)."""

    CSS_PATH = "app.tcss"
    TITLE = "dnper-tui"
    ENABLE_COMMAND_PALETTE = False
    BINDINGS = KEYS_BOUND

    def __init__(self, session: Any, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.session = session
        self.model = Model()
        self.view = View()
        self.lifeline: Any = None  # a dnper_tui.lifeline.Lifeline, set by the command (not in tests)
        self.stopping = False
        self.exit_status = 0
        self.queued_steps = 0  # n presses not yet run
        self.fresh_folder = False  # the run folder was made by this start: nothing in it to keep before a step
        self._step_in_flight = False
        self._dirty = True

    # -- layout ---------------------------------------------------------------------------------
    def compose(self) -> ComposeResult:
        yield Static(id="status")
        yield Static(id="too-small")
        with TabbedContent(initial="training"):
            with TabPane("Training [1]", id="training"):
                yield TrainingPanel()
            with TabPane("Buffer [2]", id="buffer"):
                yield BufferPanel()
            with TabPane("Step [3]", id="step"):
                yield StepPanel()
        yield Footer()

    def on_mount(self) -> None:
        self._fit(self.size.width, self.size.height)
        if self.lifeline is not None:
            self.lifeline.install()
        self.session.start()
        self.set_interval(1.0 / REFRESH_HZ, self.refresh_view)
        self.refresh_view()

    def _fit(self, width: int, height: int) -> None:
        self.set_class(width < NARROW, "narrow")
        self.set_class(height < SHORT, "short")
        small = width < SMALLEST[0] or height < SMALLEST[1]
        if small != self.has_class("tiny"):
            self.set_class(small, "tiny")
            self.refresh_bindings()
        if small:
            self.query_one("#too-small", Static).update(
                f"terminal too small: {width} x {height} (needs at least {SMALLEST[0]} x {SMALLEST[1]}); "
                "training goes on, q saves and leaves")

    def quit_on_signal(self, signum: int) -> None:
        """SIGTERM or SIGHUP (from `dnper_tui.lifeline`, through the event loop): leave as q does."""
        if not self.model.failed:
            self.exit_status = 128 + int(signum)  # the shell's convention for "ended by a signal"
        self.run_worker(self.action_quit_training(), exclusive=True, group="quit")

    def on_tabbed_content_tab_activated(self, event: TabbedContent.TabActivated) -> None:
        if event.pane.id == "step":  # the arrow keys move the table's selection straight away
            self.query_one("#step-table").focus()
        self._dirty = True
        self.call_after_refresh(self.refresh_view)

    def on_resize(self, event: Any) -> None:
        self._fit(event.size.width, event.size.height)
        self._dirty = True
        self.call_after_refresh(self.refresh_view)  # redrawn at once, not at the next tick ...
        self.set_timer(0.2, self._redraw)  # ... and again once the new layout has settled (paused too)

    def _redraw(self) -> None:
        self._dirty = True
        self.refresh_view()

    # -- which keys work now (the footer shows only those) ------------------------------------
    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        if isinstance(self.screen, HelpScreen) or self.has_class("tiny"):  # help open, or no room: q still quits
            return action in ("quit_training", "pop_screen")
        over = self.model.finished is not None or self.model.failed is not None or self.stopping
        state = self.session.control.state
        started = self.model.meta is not None
        if action == "pause":
            return started and not over and state == "running"
        if action == "resume":
            return started and not over and state != "running"
        if action in ("step", "checkpoint"):
            return started and not over
        return True

    # -- actions --------------------------------------------------------------------------------
    def action_pause(self) -> None:
        self.session.pause()
        self._changed()

    def action_resume(self) -> None:
        self.queued_steps = 0
        self.model.restart_rate()  # steps/s and the ETA count from now: the pause is not running time
        self.session.resume()
        self._changed()

    def action_step(self) -> None:
        """One more update; presses while one runs are queued and run one after the other."""
        if self.session.control.state == "running":
            self.session.pause()
            self.refresh_bindings()
        self.queued_steps += 1
        self._send_step()
        self._draw_status()

    def _send_step(self) -> None:
        if self.queued_steps and not self._step_in_flight and self.session.control.state != "running":
            self._step_in_flight = True
            self.queued_steps -= 1
            self.session.step()

    def action_checkpoint(self) -> None:
        self.session.checkpoint()

    def action_smoothing(self) -> None:
        """The next smoothing window of the curves (1: none)."""
        self.view.smoothing = SMOOTHING[(SMOOTHING.index(self.view.smoothing) + 1) % len(SMOOTHING)]
        self.notify(f"curves smoothed over {self.view.smoothing}" if self.view.smoothing > 1 else "no smoothing",
                    timeout=2)
        self._changed()

    def action_window(self) -> None:
        """All steps, or the last 10 000 (each plot's title then begins "last 10k:")."""
        self.view.window = WINDOWS[(WINDOWS.index(self.view.window) + 1) % len(WINDOWS)]
        self._changed()

    def action_tab(self, tab: str) -> None:
        self.query_one(TabbedContent).active = tab
        self._changed()

    def action_help(self) -> None:
        if isinstance(self.screen, HelpScreen):
            self.pop_screen()
        else:
            self.push_screen(HelpScreen(help_text(self.model.meta)))
        self.refresh_bindings()

    async def action_quit(self) -> None:  # Textual's own quit (the command palette, ...): keep the run
        await self.action_quit_training()

    async def action_help_quit(self) -> None:  # Textual's own Ctrl+C binding
        await self.action_interrupt()

    async def action_interrupt(self) -> None:
        """Ctrl+C: leave as q does, with the shell's status for an interrupted command (130)."""
        if not self.model.failed and not self.stopping:
            self.exit_status = 130
        await self.action_quit_training()

    async def action_quit_training(self) -> None:
        """Stop training at its next safe point (it writes a checkpoint), then leave. Before training has
        started, a new run has nothing to save: its start is abandoned at once."""
        if self.stopping:
            return
        self.stopping = True
        self.queued_steps = 0
        if self.model.meta is None and self.fresh_folder:
            self.session.abandon()
        else:
            self.session.stop()
        self.refresh_bindings()
        self._draw_status()
        # leave as soon as the training side says it has finished (after its checkpoint), or has died
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:
            self.refresh_view()
            if self.model.finished is not None or self.model.failed is not None or not self.session.alive:
                break
            await asyncio.sleep(0.02)
        if self.lifeline is not None:
            self.lifeline.leaving = True  # (the writer thread now stops on purpose)
        self.exit(self.exit_status)

    def _changed(self) -> None:
        self._dirty = True
        self.refresh_bindings()
        self.refresh_view()

    # -- refresh from the session's events, a few times per second ---------------------------
    def refresh_view(self) -> None:
        if self.lifeline is not None:
            self.lifeline.beat()
        items = self.session.poll()
        for item in items:
            self.model.apply(item)
            if isinstance(item, UpdateTrace):
                self.session.control.update_done()
                self._step_in_flight = False
                self._send_step()
            elif isinstance(item, Checkpointed) and not self.stopping and not self.has_class("tiny"):
                self.notify(f"checkpoint saved at step {item.step:,}: {item.path}", timeout=3, markup=False)
            elif isinstance(item, Failed):
                self.exit_status = 2
                self.notify(item.message, severity="error", timeout=30, markup=False)
            elif isinstance(item, (Finished, Paused)):
                self.refresh_bindings()
            if getattr(item, "config", None) is not None:  # Started: the keys that act on training appear
                self.refresh_bindings()
        self._check_worker()
        if items:
            self._dirty = True
        if not self.screen.query("#status") or self.has_class("tiny"):  # closing, or no room to draw
            return
        self._draw_status()
        if not self._dirty:
            return
        self._dirty = False
        active = self.query_one(TabbedContent).active
        if active == "training":
            self.query_one(TrainingPanel).draw(self.model, self.view)
        elif active == "buffer":
            self.query_one(BufferPanel).draw(self.model)
        else:
            from dnper_edu.cli import runnable

            self.query_one(StepPanel).draw(self.model, self.size.width, f"Start or resume a run "
                                           f"({runnable('dnper-tui')} --resume RUN_DIR --total-steps N) to step again.")

    def on_data_table_row_highlighted(self, event: Any) -> None:
        self.query_one(StepPanel).show_row(self.model)

    def _check_worker(self) -> None:
        """A training process that died without a word is an error, with its last line."""
        m = self.model
        if m.failed is None and m.finished is None and not self.session.alive and m.meta is not None:
            for item in self.session.poll():  # (its last events may have been read since: by the lifeline)
                m.apply(item)
            if m.failed is not None:
                self.exit_status = 2
            if m.finished is not None or m.failed is not None:
                return
            line = self.session.last_log_line()
            code = getattr(self.session, "exitcode", None)
            m.failed = f"the training process ended unexpectedly (exit code {code})" + (f": {line}" if line else "")
            self.exit_status = 2
            self.refresh_bindings()

    def _draw_status(self) -> None:
        state = run_state(self.model, self.stopping, self.session.control.state)
        self.query_one("#status", Static).update(
            status_text(self.model, state, max(40, self.size.width - 2), self.queued_steps))


def run_state(model: Model, stopping: bool, control_state: str) -> str:
    """What the header calls the run's state: error, done (or how it ended), stopping, or the control's."""
    if model.failed:
        return "error"
    if model.finished is not None:
        return "done" if model.finished.reason == "done" else model.finished.reason
    if stopping:
        return "stopping"
    return control_state


from .cli import build_parser, check_before_start, main  # noqa: E402 (the entry point, light to import)

if __name__ == "__main__":
    sys.exit(main())

__all__ = ["DnperTui", "HelpScreen", "Model", "build_parser", "check_before_start", "format_eta", "main"]
