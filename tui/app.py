r"""dnper-tui: watch DNPER-DDPG learn, and step through one update, in a terminal.

    dnper-tui                          # dnper on Pendulum-v1 with the defaults
    dnper-tui --algo td3 --seed 3      # any setting of dnper-edu train
    dnper-tui --paused                 # start paused: step through the very first updates
    dnper-tui --resume runs/NAME       # continue a run of the CLI or of this app

Every way out (q, Ctrl+Q, Ctrl+C, SIGTERM, SIGHUP) stops training at its next safe point, writes
the checkpoint, restores the terminal and prints the command that resumes the run.
"""

from __future__ import annotations

import argparse
import asyncio
import contextlib
import os
import re
import signal
import sys
import time
from collections import deque
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from rich.text import Text
from textual.app import App, ComposeResult
from textual.binding import Binding
from textual.containers import Container, VerticalScroll
from textual.screen import ModalScreen
from textual.widgets import Footer, Static, TabbedContent, TabPane

from dnper_edu.cli import OneLineParser, add_config_options, config_from_args, default_run_dir, resume_total_steps
from dnper_edu.envs import make_env
from dnper_edu.errors import ConfigError, DnperError, RunFolderError
from dnper_edu.runs import RunDir
from dnper_edu.training import (
    Checkpointed,
    EnvStep,
    EpisodeEnd,
    Evaluation,
    Finished,
    Paused,
    UpdateLog,
    UpdateTrace,
)

from .agent_view import AgentView
from .session import BufferSnapshot, Failed, Started, make_session
from .widgets import (
    BufferStrip,
    LossPlot,
    PriorityHistogram,
    QPlot,
    RankPlot,
    ReturnsPlot,
    RowDetail,
    StepTable,
    WeightsPlot,
)

REFRESH_HZ = 4.0
NARROW = 100  # columns under which panels stack
KEYS = """\
space      pause / resume training
n          one update (pauses first); presses queue: ten presses, ten updates
c          save a checkpoint now
1 2 3      the Training, Buffer and Step tabs
?  h  F1   this help (Esc closes it)
q          stop, save a checkpoint, leave (also Ctrl+Q, Ctrl+C, SIGTERM, SIGHUP)"""


def format_eta(seconds: float) -> str:
    """``h:mm:ss`` (or ``m:ss`` under an hour)."""
    seconds = round(max(0.0, seconds))
    hours, rest = divmod(seconds, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours}:{minutes:02d}:{secs:02d}" if hours else f"{minutes}:{secs:02d}"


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
        self.frame: EnvStep | None = None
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
            # a resumed run's history comes from its folder; events seen before Started stay otherwise
            self.updates = list(item.updates) or self.updates
            self.evals = list(item.evals) or self.evals
            self.best = max((r for _, r in self.returns), default=float("-inf"))
        elif isinstance(item, EnvStep):
            self.frame = item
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
            if self._rate and self._rate[-1][1] == item.step:  # paused (or between steps): the window starts now
                self._rate[-1] = (item.wall_time, item.step)
            else:
                self._rate.append((item.wall_time, item.step))
        elif isinstance(item, Checkpointed):
            self.checkpoint = item
        elif isinstance(item, Paused):
            self.paused_at = (item.step, item.updates)
            self._rate.clear()  # the rate (and so the ETA) counts running time only
        elif isinstance(item, Finished) and item.reason != "partial":
            self.finished = item
        elif isinstance(item, Failed):
            self.failed = item.message

    def restart_rate(self) -> None:
        """Forget the rate's window (training resumes after a pause)."""
        self._rate.clear()

    def steps_per_second(self) -> float | None:
        if len(self._rate) < 2:
            return None
        (t0, s0), (t1, s1) = self._rate[0], self._rate[-1]
        return (s1 - s0) / (t1 - t0) if t1 > t0 and s1 > s0 else None

    @property
    def final_eval(self) -> tuple[int, float, float] | None:
        """The evaluation at the end of the run, once it is done."""
        if self.finished is None or self.finished.reason != "done" or not self.evals:
            return None
        return self.evals[-1]


def _prose(text: str) -> str:
    """Paragraphs as one line each (the screen wraps them to its width); blank lines stay."""
    return re.sub(r"(?<!\n)\n(?!\n|$)", " ", text)


class HelpScreen(ModalScreen):
    """What every key, panel, symbol and column means."""

    BINDINGS = [Binding("escape,q,question_mark,h,f1", "app.pop_screen", "close")]

    def __init__(self, text: Text) -> None:
        super().__init__()
        self._text = text

    def compose(self) -> ComposeResult:
        with VerticalScroll(id="help"):
            yield Static(self._text)


class DnperTui(App):
    """The terminal app. ``session`` is a `dnper_tui.session` backend (not yet started)."""

    CSS_PATH = "app.tcss"
    TITLE = "dnper-tui"
    ENABLE_COMMAND_PALETTE = False
    BINDINGS = [
        Binding("space", "pause", "pause"),
        Binding("space", "resume", "resume"),
        Binding("n", "step", "1 update"),
        Binding("c", "checkpoint", "save"),
        Binding("1", "tab('training')", "train", show=False),
        Binding("2", "tab('buffer')", "buffer", show=False),
        Binding("3", "tab('step')", "step", show=False),
        Binding("question_mark,h,f1", "help", "help", key_display="?"),
        Binding("q", "quit_training", "quit"),
        Binding("ctrl+q,ctrl+c", "quit_training", "quit", show=False, priority=True),
    ]

    def __init__(self, session: Any, **kwargs: Any) -> None:
        super().__init__(**kwargs)
        self.session = session
        self.model = Model()
        self.stopping = False
        self.exit_status = 0
        self.queued_steps = 0  # n presses not yet run
        self._step_in_flight = False
        self._dirty = True

    # -- layout ---------------------------------------------------------------------------------
    def compose(self) -> ComposeResult:
        yield Static(id="status")
        with TabbedContent(initial="training"):
            with TabPane("Training [1]", id="training"), Container(id="training-grid"):
                yield ReturnsPlot(id="returns")
                yield LossPlot(id="losses")
                yield QPlot(id="q")
                yield AgentView(id="agent")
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
                yield RowDetail(id="row-detail")
        yield Footer()

    def on_mount(self) -> None:
        self.set_class(self.size.width < NARROW, "narrow")
        loop = asyncio.get_running_loop()
        for sig in (signal.SIGTERM, signal.SIGHUP):
            with contextlib.suppress(NotImplementedError, RuntimeError, ValueError):
                loop.add_signal_handler(sig, self._on_signal, sig)
        self.session.start()
        self.set_interval(1.0 / REFRESH_HZ, self.refresh_view)
        self.refresh_view()

    def _on_signal(self, signum: int) -> None:
        if not self.model.failed:
            self.exit_status = 128 + int(signum)  # the shell's convention for "ended by a signal"
        self.run_worker(self.action_quit_training(), exclusive=True, group="quit")

    def on_tabbed_content_tab_activated(self, event: TabbedContent.TabActivated) -> None:
        if event.pane.id == "step":  # the arrow keys move the table's selection straight away
            self.query_one("#step-table").focus()
        self._dirty = True
        self.call_after_refresh(self.refresh_view)

    def on_resize(self, event: Any) -> None:
        self.set_class(event.size.width < NARROW, "narrow")
        self._dirty = True

    # -- which keys work now (the footer shows only those) ------------------------------------
    def check_action(self, action: str, parameters: tuple[object, ...]) -> bool | None:
        over = self.model.finished is not None or self.model.failed is not None or self.stopping
        state = self.session.control.state
        if action == "pause":
            return not over and state == "running"
        if action == "resume":
            return not over and state != "running"
        if action == "step":
            return not over
        if action == "checkpoint":
            return not over
        return True

    # -- actions --------------------------------------------------------------------------------
    def action_pause(self) -> None:
        self.session.pause()
        self._dirty = True
        self.refresh_bindings()
        self.refresh_view()

    def action_resume(self) -> None:
        self.queued_steps = 0
        self.model.restart_rate()  # steps/s and the ETA count from now: the pause is not running time
        self.session.resume()
        self._dirty = True
        self.refresh_bindings()
        self.refresh_view()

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

    def action_tab(self, tab: str) -> None:
        self.query_one(TabbedContent).active = tab
        self._dirty = True
        self.refresh_view()

    def action_help(self) -> None:
        self.push_screen(HelpScreen(self.help_text()))

    async def action_quit(self) -> None:  # Textual's own quit (the command palette, ...): keep the run
        await self.action_quit_training()

    async def action_help_quit(self) -> None:
        await self.action_quit_training()

    async def action_quit_training(self) -> None:
        """Stop training at its next safe point (it writes a checkpoint), then leave."""
        if self.stopping:
            return
        self.stopping = True
        self.queued_steps = 0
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
        if self.exit_status == 128 + int(signal.SIGHUP):
            # the terminal is gone: Textual's shutdown would wait for ever to write to it. The checkpoint is
            # written (Finished came); end the training process and leave without restoring a terminal.
            with contextlib.suppress(Exception):
                self.session.join(timeout=5)
                if hasattr(self.session, "terminate"):
                    self.session.terminate()
            os._exit(self.exit_status)
        self.exit(self.exit_status)

    # -- refresh from the session's events, a few times per second ---------------------------
    def refresh_view(self) -> None:
        items = self.session.poll()
        for item in items:
            self.model.apply(item)
            if isinstance(item, UpdateTrace):
                if hasattr(self.session.control, "update_done"):
                    self.session.control.update_done()
                self._step_in_flight = False
                self._send_step()
            elif isinstance(item, Checkpointed) and not self.stopping:
                self.notify(f"checkpoint saved at step {item.step}: {item.path}", timeout=3, markup=False)
            elif isinstance(item, Failed):
                self.exit_status = 2
                self.notify(item.message, severity="error", timeout=30, markup=False)
            elif isinstance(item, (Finished, Paused)):
                self.refresh_bindings()
        self._check_worker()
        if items:
            self._dirty = True
        if not self.screen.query("#status"):  # the app is closing: a last tick of the timer finds no widgets
            return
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
            if m.frame is not None and m.meta is not None:
                f = m.frame
                self.query_one(AgentView).show(m.meta.env_id, f.obs, f.action, f.step, f.episode)
        elif active == "buffer" and m.meta is not None:
            ranked = m.meta.prioritized
            priorities = snap.priorities if snap is not None else None
            ranks = snap.last_ranks if snap is not None and ranked else None
            self.query_one(PriorityHistogram).draw(priorities, ranked)
            self.query_one(RankPlot).draw(snap.size if snap else 0, m.meta.alpha, ranks, ranked)
            weights = snap.last_weights if snap is not None else None
            self.query_one(WeightsPlot).draw(weights, ranks, snap.beta if snap else 0.0, ranked)
            if snap is not None:
                self.query_one(BufferStrip).draw(priorities, snap.size, snap.capacity, snap.pos, snap.last_indices)
            self.query_one("#buffer-notes", Static).update(self._buffer_notes())
        elif active == "step":
            self._draw_step()

    def _check_worker(self) -> None:
        """A training process that died without a word is an error, with its last line."""
        m = self.model
        if m.failed is None and m.finished is None and not self.session.alive and m.meta is not None:
            line = self.session.last_log_line() if hasattr(self.session, "last_log_line") else ""
            code = getattr(self.session, "exitcode", None)
            m.failed = f"the training process ended unexpectedly (exit code {code})" + (f": {line}" if line else "")
            self.exit_status = 2
            self.refresh_bindings()

    def _state(self) -> str:
        if self.model.failed:
            return "error"
        if self.model.finished is not None:
            return "done" if self.model.finished.reason == "done" else self.model.finished.reason
        if self.stopping:
            return "stopping"
        return self.session.control.state

    def _draw_status(self) -> None:
        m, snap = self.model, self.model.snapshot
        status = self.query_one("#status", Static)
        if m.meta is None:
            text = Text("starting: building the environment and the networks ...")
            if m.failed:
                text.append(f"  ERROR: {m.failed}", style="bold red")
            status.update(text)
            return
        step = snap.step if snap else m.meta.step
        episode = snap.episode if snap else m.meta.episode
        state = self._state()
        rate = m.steps_per_second() if state == "running" else None
        eta = format_eta(max(0, m.meta.total_steps - step) / rate) if rate else "-"
        style = {"running": "bold green", "paused": "bold yellow", "stepping": "bold cyan", "done": "bold blue",
                 "error": "bold red"}.get(state, "bold magenta")
        width = max(40, self.size.width - 2)
        text = Text(no_wrap=True, overflow="ellipsis")
        text.append(f"{m.meta.algo} ", style="bold")
        text.append(f"{m.meta.env_id} seed {m.meta.seed} ")
        text.append(state.upper(), style=style)
        if self.queued_steps:
            text.append(f" +{self.queued_steps} queued", style="cyan")
        text.append(f" step {step:,}/{m.meta.total_steps:,} ep {episode}\n")
        if m.failed:
            text.append(m.failed, style="red")
            status.update(text)
            return
        final = m.final_eval
        if final is not None:
            line2 = f"final eval {final[1]:.0f} ± {final[2]:.0f}  best train ep {m.best:.0f}"
        else:
            last_eval = f"  eval {m.evals[-1][1]:.0f}" if m.evals else ""
            last = f"{m.returns[-1][1]:.0f}" if m.returns else "-"
            best = f"{m.best:.0f}" if m.returns else "-"
            speed = f"{rate:.0f} steps/s" if rate else "- steps/s"
            line2 = f"ep {last} best ep {best}{last_eval}  {speed} ETA {eta}"
        text.append(line2)
        if m.meta.run_dir:
            saved = f" (saved {m.checkpoint.step:,})" if m.checkpoint else ""
            folder = f"  {m.meta.run_dir}{saved}"
            room = width - len(line2)
            if len(folder) > room:
                folder = "  …" + folder[-(room - 3):] if room > 10 else ""
            text.append(folder, style="dim")
        status.update(text)

    def _buffer_notes(self) -> Text:
        m, snap = self.model, self.model.snapshot
        text = Text()
        if m.meta is None:
            return text
        size = snap.size if snap else 0
        capacity = snap.capacity if snap else 0
        if not m.meta.prioritized:
            text.append("Uniform replay\n", style="bold")
            share = f"1/{size:,}" if size else "1/S"
            text.append(f"{m.meta.algo}: every stored transition is drawn\nwith P = 1/S = {share} (S: stored now),\n"
                        "every weight is 1.\n")
            text.append(f"stored {size:,} of {capacity:,}\n")
            text.append("(rank-based replay: per-ddpg, dnper)\n", style="dim")
            return text
        text.append("Rank-based replay\n", style="bold")
        if snap is None or snap.last_ranks is None:
            text.append(f"stored {size:,} of {capacity:,}; no batch drawn\nyet: the plots fill at the first update.\n")
        elif snap.priorities is not None and size:
            negative = float((snap.priorities < 0).mean())
            what = "eq. 14" if m.meta.priority == "dnper" else "|δ| + ε"
            text.append(f"stored {size:,} of {capacity:,}; p = {what};\n{100 * negative:.0f}% of priorities < 0: ")
            text.append("only their\norder counts (eq. 12).\n")
            text.append(f"alpha {m.meta.alpha:g}: how much ranks matter\n")
            text.append(f"beta {snap.beta:.3f}: how much eq. 13 corrects\n")
        if snap is not None:
            text.append(f"updates so far: {snap.updates:,}", style="dim")
        return text

    def _draw_step(self) -> None:
        m = self.model
        summary = self.query_one("#step-summary", Static)
        table = self.query_one(StepTable)
        if m.meta is None:
            return
        if m.trace is None:
            if m.finished is not None or m.failed is not None:
                summary.update("Training has ended: no update to step through. Start or resume a run "
                               "(dnper-tui --resume RUN_DIR --total-steps N) to step again.")
            else:
                summary.update("Press n: training pauses, one update runs, and every number of eq. 8 to 14 for "
                               "its batch appears here, from the library's update trace. n again: the next one.")
            return
        summary.update(self.step_summary(m.trace, m.trace_step))
        table.show(m.trace)
        self.query_one(RowDetail).show(m.trace, table.selected_sample())

    def on_data_table_row_highlighted(self, event: Any) -> None:
        if self.model.trace is not None:
            self.query_one(RowDetail).show(self.model.trace, self.query_one(StepTable).selected_sample())

    def step_summary(self, tr: dict[str, Any], step: int) -> Text:
        """What this update computed, in the algorithm's own terms."""
        meta = self.model.meta
        text = Text()
        actor = "-" if tr["actor_loss"] is None else f"{tr['actor_loss']:.4f}"
        text.append(f"update {tr['update']} at step {step:,} ({tr['algo']}): ", style="bold")
        text.append(f"critic loss (eq. 2) {tr['critic_loss']:.4f}, actor loss (eq. 4) {actor}")
        if meta is not None and meta.policy_delay > 1 and tr["actor_loss"] is None:
            text.append(f" (actor and targets move every {meta.policy_delay} updates)", style="dim")
        text.append("\n")
        if tr["ranks"] is not None:
            text.append(f"rows by rank, beta {tr['beta']:.3f}; ")
        else:
            text.append("uniform replay: no ranks, P or weights; ")
        if tr["y2"] is not None:
            text.append("y = min(y1, y2) (eq. 11); δ = |y1-Q1| + |y2-Q2| (eq. 10)")
        else:
            text.append("one critic: y = r + γQ'(s', μ'(s')) (eq. 3); δ = |y - Q|")
        if tr["priority"] is not None:
            text.append("; p = δ + r + ε (eq. 14)" if meta is not None and meta.priority == "dnper" else "; p = δ + ε")
        return text

    def help_text(self) -> Text:
        meta = self.model.meta
        text = Text()
        text.append("dnper-tui: keys\n", style="bold")
        text.append(KEYS + "\n\n")
        text.append("Training [1]\n", style="bold")
        text.append(_prose("returns: every training episode (•), their moving average of 10 (line), the deterministic\n"
                    "evaluations (o). loss: the critic's eq. 2 and the actor's eq. 4 (right axis). Q: the mean of\n"
                    "Q1 and Q2 over the update's batch and their gap |Q1-Q2| (right axis). Without colour each\n"
                    "series has its own marker, named in its legend. agent: the current episode, drawn from the\n"
                    "observation (the pendulum and its torque, the car on the hill, the lander).\n\n"))
        text.append("Buffer [2]\n", style="bold")
        text.append(_prose("priorities: a histogram of every stored p (eq. 14 adds the raw reward, so p can be < 0).\n"
                    "P(rank): eq. 12 on log axes, x the last batch's ranks. weights: eq. 13 for the last batch,\n"
                    "by rank. The strip: the buffer's slots left to right, each column the mean rank of its\n"
                    "slots (taller = higher priority), ^ under the columns the last batch drew from, W the slot\n"
                    "the next transition is written to. In plots, L and ⅃ mark the left and right y axes.\n\n"))
        text.append("Step [3]\n", style="bold")
        text.append(_prose("one row per sample of the last traced update, by rank: slot, rank, P(j) (eq. 12), W_j\n"
                    "(eq. 13), reward r, y1 and y2 (eq. 8, 9: each critic's own target), y = min(y1, y2)\n"
                    "(eq. 11), Q1 and Q2, δ = |y1-Q1| + |y2-Q2| (eq. 10), p = δ + r + ε (eq. 14, the priority\n"
                    "written back). The panel below shows every number of the selected row (arrows move).\n"
                    "One slot can appear twice with different y1 and y2: each copy draws its own target-policy\n"
                    "noise (eq. 8-9); the buffer writes back the mean of the copies' p.\n"))
        if meta is not None and meta.n_critics == 1:
            text.append(f"{meta.algo} has one critic: y2, Q2 and the twin terms show as '-'.\n")
        if meta is not None and not meta.prioritized:
            text.append(f"{meta.algo} replays uniformly: rank, P(j), W_j and p show as '-'.\n")
        if meta is not None and meta.policy_delay > 1:
            text.append(f"{meta.algo} updates the actor and the targets every {meta.policy_delay} updates.\n")
        return text


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="dnper-tui",
        description="Watch DNPER-DDPG (or ddpg, per-ddpg, td3) learn, and step through one update.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="keys:\n" + "\n".join("  " + line for line in KEYS.splitlines()) + "\n\nexamples:\n"
               "  dnper-tui                                   dnper on Pendulum-v1, the defaults\n"
               "  dnper-tui --algo td3 --seed 3               any setting of dnper-edu train\n"
               "  dnper-tui --paused                          start paused, step with n\n"
               "  dnper-tui --env MountainCarContinuous-v0 --noise-sigma 0.5\n"
               "  dnper-tui --resume runs/NAME                continue a run (of the CLI or of this app)\n",
    )
    add_config_options(parser)
    parser.add_argument("--out", type=Path, default=None, help="run folder [default: runs/ALGO-ENV-sSEED-TIME]")
    parser.add_argument("--resume", type=Path, default=None, metavar="RUN_DIR", help="continue a run")
    parser.add_argument("--paused", action="store_true", help="start paused (press n to step)")
    parser.add_argument("--backend", choices=("thread", "process"), default="process",
                        help="where training runs: a child process (default; as fast as headless) or a thread "
                             "of the app (slower: it shares the app's core); see docs/tui.md")
    parser.add_argument("--debug", action="store_true", help="show tracebacks instead of one-line errors")
    return parser


def check_before_start(args: argparse.Namespace) -> tuple[Any, str | None, str | None]:
    """Everything the app cannot run is refused here, before the screen opens (one line, exit 2).
    With ``--resume`` only ``--total-steps`` may be given (``args.resume_total_steps``), as for the CLI."""
    args.resume_total_steps = None
    if args.resume is not None:
        args.resume_total_steps = resume_total_steps(args)
        folder = RunDir(args.resume)
        config = folder.config()
        if config.algo == "ppo":
            raise ConfigError(f"{folder.path} is a PPO run: dnper-tui shows dnper-edu's own algorithms only")
        folder.load_checkpoint()  # a missing or broken run fails here, in one line
        folder.lock()  # ... and one that another process is training
        folder.unlock()
        make_env(config.env_id).close()
        return None, None, str(args.resume)
    config = config_from_args(args)
    if config.algo == "ppo":
        raise ConfigError("algo ppo comes from Stable-Baselines3 and has no update to step through; "
                          "dnper-tui runs ddpg, per-ddpg, td3 and dnper (train PPO with: dnper-edu train --algo ppo)")
    from dnper_edu.algorithms import resolve_spec

    resolve_spec(config)  # conflicting settings
    make_env(config.env_id).close()
    run_dir = args.out or default_run_dir(config)
    if (Path(run_dir) / "config.json").exists():
        RunDir(run_dir).create(config)  # raises: the folder already holds a run
    try:
        Path(run_dir).mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise RunFolderError(f"cannot create the run folder {run_dir} ({err.strerror or err})") from None
    return config, str(run_dir), None


def main(argv: Sequence[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        config, run_dir, resume = check_before_start(args)
        session = make_session(args.backend, config=config, run_dir=run_dir, resume=resume, paused=args.paused,
                               total_steps=args.resume_total_steps)
    except DnperError as err:
        if args.debug:
            raise
        print(f"dnper-tui: error: {err}", file=sys.stderr)
        return 2
    app = DnperTui(session)
    try:
        status = app.run()
    finally:
        over = app.model.finished is not None or app.model.failed is not None
        if session.alive and not over:  # the app ended some other way (an exception): stop, keep the checkpoint
            session.stop()
            session.join(timeout=60)
        if hasattr(session, "terminate") and not session.join(timeout=5):
            session.terminate()  # its checkpoint is written (the app waited for Finished)
    meta = app.model.meta
    folder = meta.run_dir if meta else (resume or run_dir)
    if folder and (Path(folder) / "checkpoint.pt").exists():
        print(f"run folder: {folder}   (resume: dnper-tui --resume {folder}, or dnper-edu train --resume {folder}; "
              f"plot: dnper-edu plot {folder})")
    elif folder:
        print(f"run folder: {folder} (no checkpoint was written)")
    if app.model.failed:
        print(f"dnper-tui: error: {app.model.failed}", file=sys.stderr)
    return int(status or app.exit_status or 0)


if __name__ == "__main__":
    sys.exit(main())

__all__ = ["DnperTui", "HelpScreen", "Model", "build_parser", "check_before_start", "format_eta", "main"]
