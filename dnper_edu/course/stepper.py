r"""A notebook stepper: run, pause, and step through DNPER-DDPG one update at a time (ipywidgets 8).

The widget drives the same `dnper_edu.training.Trainer` and `dnper_edu.training.Control` as
``dnper-tui``: training runs in a background thread, the buttons pause it, resume it or let exactly one
more update happen, and everything shown comes from the training loop's events (the update trace of
`dnper_edu.algorithms.Agent.update`). The widget computes no equation itself::

    from dnper_edu.course.stepper import Stepper
    stepper = Stepper(Config(algo="dnper", total_steps=20_000))
    stepper.widget            # (the last expression of a cell) displays it

Shown after each update: the batch as a table with every number of eq. 8 to 14, the buffer's
priorities by rank with the batch's draws marked, the losses, and for a row you pick, the path of that
one sample through the sampler: its uniform draw $u$, its segment, the rank the cumulative
distribution of eq. 12 maps it to, the slot, its weight (eq. 13). Sliders for $\alpha$, $\beta_0$,
$\tau$ and the exploration noise take effect from the next update. Columns that an algorithm does
not compute (ranks for uniform replay, $y_2$ for one critic) show "-".

Without a running kernel (the docs site) the widget cannot run; `Stepper.show_static` prints the
same table and figure as plain output.
"""

from __future__ import annotations

import io
import threading
import time
from typing import Any

import numpy as np

from ..algorithms import AlgoSpec
from ..config import Config
from ..control import Control
from ..events import EpisodeEnd, Evaluation, Finished, UpdateTrace
from ..rank_order import sorted_order
from ..replay import rank_probabilities
from ..trace import Column, step_columns, target_arithmetic
from ..training import Trainer

#: the values each slider offers (the config's own value is always added)
ALPHAS = tuple(round(0.1 * k, 1) for k in range(0, 21))
BETAS = tuple(round(0.05 * k, 2) for k in range(0, 21))
TAUS = (0.0001, 0.0002, 0.0005, 0.001, 0.002, 0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0)
SIGMAS = tuple(round(0.05 * k, 2) for k in range(0, 21))


def slider_options(value: float, grid: tuple[float, ...]) -> list[tuple[str, float]]:
    """``(label, value)`` pairs for a selection slider: the grid plus ``value`` itself, exactly, in order."""
    values = sorted(set(grid) | {value})
    return [(f"{v:g}", v) for v in values]


def _number(x: Any) -> str:
    """Five significant digits (the table is for reading numbers, not for a narrow screen)."""
    return "-" if x is None else f"{float(x):.5g}"


def table_columns(spec: AlgoSpec) -> list[Column]:
    """The columns of `dnper_edu.trace.step_columns` (every one: a notebook is wide), and for rank-based
    replay the priority the buffer holds after the write-back."""
    columns = step_columns(spec)
    if spec.replay == "rank":
        columns.append(Column("written", "p written back"))
    return columns


def trace_rows(trace: dict[str, Any], columns: list[Column], written: np.ndarray | None = None) -> list[list[str]]:
    """The batch of a trace as table rows of text, in the batch's order (by rank for rank-based replay)."""
    rows = []
    for i in range(len(trace["indices"])):
        row = []
        for c in columns:
            column = written if c.key == "written" else trace.get(c.key)
            if column is None:
                row.append("-")
            elif c.key in ("indices", "ranks"):
                row.append(str(int(column[i])))
            else:
                row.append(_number(column[i]))
        rows.append(row)
    return rows


def table_html(trace: dict[str, Any], columns: list[Column], written: np.ndarray | None = None,
               selected: int | None = None) -> str:
    """The batch as an HTML table (the selected row highlighted)."""
    head = "".join(f"<th style='padding:0 6px'>{c.header}</th>" for c in columns)
    body = []
    for i, row in enumerate(trace_rows(trace, columns, written)):
        style = " style='background:#ffe9a8'" if i == selected else ""
        body.append(f"<tr{style}><td>{i}</td>" + "".join(f"<td style='padding:0 6px'>{c}</td>" for c in row) + "</tr>")
    return ("<div style='max-height:22em;overflow:auto;font-family:monospace;font-size:12px'>"
            f"<table><tr><th>row</th>{head}</tr>{''.join(body)}</table></div>")


STATIC_NOTE = "<i>The widget needs a running kernel (JupyterLab); on the docs site its output is static.</i>"


def slider(value: float, choices: tuple[float, ...], description: str) -> Any:
    """An ipywidgets selection slider over ``choices`` and ``value`` (see `slider_options`)."""
    import ipywidgets as w

    return w.SelectionSlider(options=slider_options(value, choices), value=value, description=description)


class Stepper:
    """Run / pause / step a `Trainer` from a notebook, and show each update's numbers.

    Args:
        config: the run's settings (``algo`` any of ddpg, per-ddpg, td3, dnper). Ignored with ``trainer``.
        trainer: an already built trainer (its control is replaced by the stepper's).
    """

    def __init__(self, config: Config | None = None, trainer: Trainer | None = None) -> None:
        import ipywidgets as w

        self.control = Control(paused=True)
        self.trainer = trainer if trainer is not None else Trainer(config or Config())
        self.trainer.control = self.control
        self.trainer.observers.append(self._observe)
        self.trace: dict[str, Any] | None = None
        self.priorities_after: np.ndarray | None = None  # every stored priority after the last update
        self.last_return: float | None = None
        self.finished = False
        self._update_event = threading.Event()
        self._rate: list[tuple[float, int]] = []
        self._thread: threading.Thread | None = None
        self._lock = threading.Lock()

        self.run_button = w.ToggleButton(value=False, description="run", icon="play", tooltip="run / pause")
        self.step_button = w.Button(description="1 update", icon="step-forward")
        self.step10_button = w.Button(description="10 updates", icon="fast-forward")
        self.readout = w.HTML()
        cfg = self.trainer.config
        # sliders over exact values that include the config's own: a float slider snaps a value to its
        # step in the browser and sends it back (tau 0.005 became 0.0050119 by being shown)
        self.alpha, self.beta0 = slider(cfg.alpha, ALPHAS, "alpha"), slider(cfg.beta0, BETAS, "beta0")
        self.tau, self.sigma = slider(cfg.tau, TAUS, "tau"), slider(cfg.noise_sigma, SIGMAS, "noise")
        self.row = w.BoundedIntText(value=0, min=0, max=max(0, cfg.batch_size - 1), description="row")
        self.losses = w.HTML()
        self.table = w.HTML()
        self.figure = w.Image(format="png")
        self.path = w.HTML()
        self.note = w.HTML(STATIC_NOTE)

        self.run_button.observe(self._on_run, names="value")
        self.step_button.on_click(lambda _: self.step(1))
        self.step10_button.on_click(lambda _: self.step(10))
        for knob in (self.alpha, self.beta0, self.tau, self.sigma):
            knob.observe(self._on_setting, names="value")
        self.row.observe(lambda _: self.refresh(), names="value")
        self.columns = table_columns(self.trainer.spec)
        self.widget = w.VBox([
            w.HBox([self.run_button, self.step_button, self.step10_button, self.readout]),
            w.HBox([self.alpha, self.beta0]), w.HBox([self.tau, self.sigma]),
            self.losses, self.table, w.HBox([self.row]), self.path, self.figure, self.note,
        ])
        self.refresh()

    @property
    def written(self) -> np.ndarray | None:
        """The priorities the buffer holds for the last batch's slots after its update (eq. 14 written
        back, a slot drawn twice at the mean of its copies), shape ``(B,)``; ``None`` before the first
        update or without prioritized replay."""
        return self._snapshot()[1]

    def _snapshot(self) -> tuple[dict[str, Any] | None, np.ndarray | None]:
        """The last update's trace and its written-back priorities, read together."""
        with self._lock:
            trace, after = self.trace, self.priorities_after
        return trace, None if trace is None or after is None else after[trace["indices"]]

    # -- the training thread ---------------------------------------------------------------------
    def _ensure_thread(self) -> None:
        if self._thread is None:
            self._thread = threading.Thread(target=self._train, daemon=True, name="dnper-stepper")
            self._thread.start()

    def _train(self) -> None:
        self.trainer.run()
        self.finished = True
        self._update_event.set()
        self.refresh()

    def _observe(self, event: Any) -> None:
        if isinstance(event, UpdateTrace):
            buffer = self.trainer.buffer
            # read here, in the training thread: the buttons' thread never touches the buffer
            after = buffer.priorities() if buffer.prioritized else None
            with self._lock:
                self.trace, self.priorities_after = event.trace, after
            self._update_event.set()
        elif isinstance(event, EpisodeEnd):
            self.last_return = event.ret
            self._rate.append((time.perf_counter(), event.step))
            self._rate = self._rate[-5:]
        elif isinstance(event, (Evaluation, Finished)) and self.run_button.value:
            self.refresh()
        if isinstance(event, EpisodeEnd) and self.run_button.value:
            self.refresh()

    # -- buttons and sliders ---------------------------------------------------------------------
    def step(self, n: int = 1, timeout: float = 120.0) -> int:
        """Run exactly ``n`` more updates (pausing first), one after the other; returns how many ran."""
        if self.run_button.value:
            self.run_button.value = False  # pauses
        self._ensure_thread()
        done = 0
        for _ in range(n):
            if self.finished:
                break
            self._update_event.clear()
            self.control.step()
            if not self._update_event.wait(timeout):
                break
            while self.control.state == "stepping":  # the loop marks the step done right after the trace
                time.sleep(0.001)
            done += 1
        self.refresh()
        return done

    def _on_run(self, change: dict) -> None:
        self._ensure_thread()
        if change["new"]:
            self.run_button.description, self.run_button.icon = "pause", "pause"
            self.control.resume()
        else:
            self.run_button.description, self.run_button.icon = "run", "play"
            self.control.pause()
        self.refresh()

    def _on_setting(self, change: dict) -> None:
        """A slider moved: the next update uses the new value (applied while the loop is paused)."""
        running = self.control.state == "running"
        if running:
            self.control.pause()
            time.sleep(0.05)  # the loop parks at its next step
        self.apply_settings(alpha=self.alpha.value, beta0=self.beta0.value, tau=self.tau.value,
                            noise_sigma=self.sigma.value)
        if running:
            self.control.resume()

    def apply_settings(self, **changes: float) -> None:
        """Change ``alpha``, ``beta0``, ``tau`` or ``noise_sigma`` from the next update on."""
        t = self.trainer
        config = t.config.replace(**changes)
        t.config = t.agent.config = config
        if "alpha" in changes and t.buffer.prioritized:
            t.buffer.set_alpha(config.alpha)
        if "noise_sigma" in changes:
            t.noise.sigma = config.noise_sigma

    # -- drawing ---------------------------------------------------------------------------------
    def refresh(self) -> None:
        t = self.trainer
        state = "done" if self.finished else self.control.state
        rate = "-"
        if len(self._rate) >= 2 and self._rate[-1][0] > self._rate[0][0]:
            rate = f"{(self._rate[-1][1] - self._rate[0][1]) / (self._rate[-1][0] - self._rate[0][0]):.0f}"
        last = "-" if self.last_return is None else f"{self.last_return:.1f}"
        self.readout.value = (f"<b>{t.config.algo}</b> {t.config.env_id} <b>{state}</b> &nbsp; step {t.step:,}, "
                              f"episode {t.episode}, last return {last}, {rate} steps/s")
        trace, written = self._snapshot()
        if trace is None:
            self.table.value = "<i>Press “1 update”: one update runs and its batch appears here.</i>"
            return
        actor = "-" if trace["actor_loss"] is None else f"{trace['actor_loss']:.4f}"
        self.losses.value = (f"update {trace['update']} ({trace['algo']}), beta {trace['beta']:.3f}: critic loss "
                             f"(eq. 2) {trace['critic_loss']:.4f}, actor loss (eq. 4) {actor}")
        row = min(self.row.value, len(trace["indices"]) - 1)
        self.table.value = table_html(trace, self.columns, written, row)
        self.path.value = self.sample_path(trace, row)
        self.figure.value = self.figure_png(trace, row)

    def sample_path(self, trace: dict[str, Any], row: int) -> str:
        """One sample's way through the update, in words and numbers: its draw (eq. 12-13), then its
        targets (eq. 8-9, or 3) with every number filled in, so that they can be redone by hand."""
        slot = int(trace["indices"][row])
        if trace.get("uniforms") is None:
            drawn = f"row {row}: uniform replay drew slot {slot} with probability 1/S; its weight is 1."
        else:
            b = len(trace["indices"])
            u, rank = float(trace["uniforms"][row]), int(trace["ranks"][row])
            drawn = (f"row {row}: u = {u:.5f}, in segment {int(u * b)} = [{int(u * b)}/{b}, {int(u * b) + 1}/{b}); "
                     f"the cumulative distribution of eq. 12 first exceeds u at rank {rank}, which slot {slot} holds; "
                     f"P = {trace['probabilities'][row]:.3e}, W = {trace['weights'][row]:.4f} (eq. 13, beta "
                     f"{trace['beta']:.3f}).")
        return drawn + "<br>" + "<br>".join(target_arithmetic(trace, row, digits=6))

    def figure_png(self, trace: dict[str, Any], row: int) -> bytes:
        """The buffer's priorities by rank (the batch's draws marked) and eq. 12's cumulative
        distribution with the selected sample's u, as PNG bytes."""
        from matplotlib.figure import Figure  # no pyplot: the notebook's own backend stays as it is

        buffer = self.trainer.buffer
        fig = Figure(figsize=(10, 3.2), dpi=90)
        ax1, ax2 = fig.subplots(1, 2)
        with self._lock:
            after = self.priorities_after
        if buffer.prioritized and after is not None:
            p = np.sort(after)[::-1]
            ax1.plot(np.arange(1, p.size + 1), p, lw=1)
            rank_after = np.empty(p.size, dtype=np.int64)  # where each transition sits now, after the write-back
            rank_after[sorted_order(after, p.size)] = np.arange(1, p.size + 1)
            now = rank_after[np.asarray(trace["indices"])]
            ax1.plot(now, p[now - 1], "rx", ms=4, label="this batch, where it sits now")
            ax1.set_xscale("log")
            ax1.set_xlabel("rank")
            ax1.set_ylabel("priority p now")
            ax1.set_title("priorities by rank (eq. 14 after the update)")
            ax1.legend()
            n = p.size
            cdf = np.cumsum(rank_probabilities(n, buffer.alpha))
            ax2.plot(np.arange(1, n + 1), cdf, lw=1)
            if trace.get("uniforms") is not None:
                u, rank = float(trace["uniforms"][row]), int(trace["ranks"][row])
                b = len(trace["indices"])
                seg = int(u * b)
                ax2.axhspan(seg / b, (seg + 1) / b, color="orange", alpha=0.25, label=f"segment {seg}")
                ax2.axhline(u, color="red", lw=1, label=f"u = {u:.4f}")
                ax2.axvline(rank, color="red", ls=":", lw=1, label=f"rank {rank}")
            ax2.set_xscale("log")
            ax2.set_xlabel("rank")
            ax2.set_ylabel("cumulative P (eq. 12)")
            ax2.set_title("one sample's draw")
            ax2.legend(fontsize=8)
        else:
            ax1.text(0.5, 0.5, f"{self.trainer.config.algo}: uniform replay, no priorities", ha="center")
            ax2.axis("off")
            ax1.axis("off")
        fig.tight_layout()
        out = io.BytesIO()
        fig.savefig(out, format="png")
        return out.getvalue()

    def show_static(self, row: int = 0) -> None:
        """Print what the widget shows (for a page without a kernel)."""
        from IPython.display import HTML, Image, display

        if self.trace is None:
            print("no update traced yet")
            return
        display(HTML(self.losses.value or ""))
        display(HTML(table_html(self.trace, self.columns, self.written, row)))
        display(HTML(self.sample_path(self.trace, row)))
        display(Image(self.figure_png(self.trace, row)))

    def close(self) -> None:
        """Stop the training thread."""
        self.control.stop()
        if self._thread is not None:
            self._thread.join(timeout=30)
