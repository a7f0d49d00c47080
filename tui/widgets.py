r"""The panels of dnper-tui. Each draws from the UI's model; none computes an equation itself:
the step table shows the numbers of the library's update trace, the rank distribution is
`dnper_edu.replay.rank_probabilities` (eq. 12).

Plots stay legible at 80 x 24: at most three or four ticks per axis, each label in a compact
number format (``-1.2k``, ``0.034``), and every series has its own marker, so that they can be told
apart without colour (``NO_COLOR``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
from rich.text import Text
from textual.widgets import DataTable, Static
from textual_plotext import PlotextPlot

from dnper_edu.algorithms import AlgoSpec
from dnper_edu.replay import rank_probabilities
from dnper_edu.study.plots import moving_average
from dnper_edu.trace import Column, step_columns, target_arithmetic

LEVELS = " ▁▂▃▄▅▆▇█"  # block heights encode a value without colour


def compact(x: float | None) -> str:
    """A number in at most 5 characters: ``-13.5``, ``0.012``, ``-.012``, ``-1.5k``, ``2e-4``."""
    if x is None or x != x:
        return "-"
    a = abs(x)
    if a == 0:
        return "0"
    if a >= 1e6:
        return f"{x:.0e}".replace("e+0", "e")
    if a >= 1e4:
        return f"{x / 1e3:.0f}k"
    if a >= 1e3:
        return f"{x / 1e3:.1f}k"
    if a >= 100:
        return f"{x:.0f}"
    if a >= 10:
        return f"{x:.1f}"
    if a >= 1:
        return f"{x:.2f}"
    if a >= 0.01:
        return f"{x:.3f}".replace("-0.", "-.")  # 0.659, -.099
    return f"{x:.0e}".replace("e-0", "e-")


def nice_ticks(lo: float, hi: float, n: int = 3) -> list[float]:
    """Round tick values inside [lo, hi], about ``n`` of them (at least two where the range allows)."""
    if not (math.isfinite(lo) and math.isfinite(hi)) or hi <= lo:
        return [lo] if math.isfinite(lo) else []
    base = 10 ** math.floor(math.log10((hi - lo) / max(1, n - 1)))
    best: list[float] = []
    for m in (0.5, 1, 2, 2.5, 5, 10, 20):
        step = m * base
        first = math.ceil(lo / step - 1e-9) * step
        ticks = [first + k * step for k in range(int((hi - first) / step + 1e-9) + 1)]
        if len(ticks) >= 2 and (not best or abs(len(ticks) - n) < abs(len(best) - n)):
            best = ticks
    return best or [lo, hi]


def distinct_ticks(lo: float, hi: float, n: int) -> list[float]:
    """`nice_ticks` whose compact labels are all different ("1.1k 1.1k 1.2k" becomes "1.0k 1.5k"), and
    never more than ``n``."""
    for k in range(n, 1, -1):
        ticks = nice_ticks(lo, hi, k)[:n]
        labels = [compact(t) for t in ticks]
        if len(set(labels)) == len(labels):
            return ticks
    return [lo, hi] if compact(lo) != compact(hi) else [lo]


@dataclass
class View:
    """How the curves are shown: the smoothing window (episodes for returns, logged updates for losses and
    Q) and the time window (the last ``window`` steps, or all of them)."""

    smoothing: int = 10
    window: int | None = None


SMOOTHING = (1, 10, 50)  # the s key cycles through these (1: no smoothing)
WINDOWS = (None, 10_000)  # the w key: every step, or the last 10 000


def in_window(points: Sequence, view: View, latest: int) -> list:
    """The points (first element a step) inside the time window."""
    if view.window is None:
        return list(points)
    return [p for p in points if p[0] > latest - view.window]


def smoothed(values: Sequence[float], view: View) -> list[float]:
    return list(values) if view.smoothing <= 1 else moving_average(np.asarray(values, dtype=float),
                                                                   view.smoothing).tolist()


class Plot(PlotextPlot):
    """A plotext plot with compact, few and distinct ticks (labels that do not run together at 80 columns),
    a title that fits its width, and a legend only where it has room above the data (never over a point);
    without one, the title names each series' marker."""

    last_draw: dict | None = None  # what the last draw showed (its title, x values and main curve): for tests

    def rows(self) -> int:
        return max(1, self.size.height - 4)  # (the title and the x axis take the rest)

    def legend_fits(self, series: int) -> bool:
        return self.rows() >= 3 * series + 2

    def fit_title(self, *candidates: str, view: View | None = None) -> None:
        """The first title that fits the plot's width (plotext draws none that does not); under the time
        window (w) each begins with it, ``last 10k:``, so that what is cut away is never in doubt."""
        room = max(10, self.size.width - 2)
        if view is not None and view.window is not None:
            candidates = tuple(f"last {compact(view.window)}: {t}" for t in candidates)
        self.title = next((t for t in candidates if len(t) <= room), candidates[-1][:room])
        self.plt.title(self.title)

    def ticks(self, xs: Sequence[float], ys: Sequence[float], yside: str = "left", legend_rows: int = 0) -> None:
        plt = self.plt
        if len(xs):
            xt = distinct_ticks(float(min(xs)), float(max(xs)), 4)
            plt.xticks(xt, [compact(t) for t in xt])
        finite = [y for y in ys if y == y]
        if finite:
            lo, hi = float(min(finite)), float(max(finite))
            yt = distinct_ticks(lo, hi, 3)
            yt = [yt[0], yt[-1]] if len(yt) > 2 else yt  # two labels: on a 4-row plot they never collide
            plt.yticks(yt, [compact(t) for t in yt], yside=yside)
            if legend_rows:  # headroom: the legend's rows sit above the highest point
                span = (hi - lo) or max(1.0, abs(hi))
                plt.ylim(lo, hi + span * legend_rows / max(1, self.rows() - legend_rows), yside=yside)

    def markers(self, *names: str) -> list[str]:
        """Braille lines in colour; a distinct character per series without colour."""
        if self.app.no_color:
            return list(names)
        return ["braille"] * len(names)


class ReturnsPlot(Plot):
    """Training returns per episode, their moving average, and the evaluation points."""

    def draw(self, returns: Sequence[tuple[int, float]], evals: Sequence[tuple[int, float, float]],
             view: View | None = None) -> None:
        plt, view = self.plt, view or View()
        plt.clear_data()
        latest = max([r[0] for r in returns[-1:]] + [e[0] for e in evals[-1:]], default=0)
        returns, evals = in_window(returns, view, latest), in_window(evals, view, latest)
        series = 1 + (view.smoothing > 1) + bool(evals)
        legend = self.legend_fits(series)
        avg = f"avg {view.smoothing}" if view.smoothing > 1 else ""
        last = f" last {compact(returns[-1][1])}" if returns else ""
        last_eval = f" eval {compact(evals[-1][1])}" if evals else ""
        named = f"returns: episodes •{', ' + avg + ' line' if avg else ''}, evals o"
        self.fit_title(f"returns{', ' + avg if avg else ''}{last}{last_eval}" if legend else f"{named}{last}",
                       named, "returns", view=view)
        xs, ys = [], []
        if returns:
            steps, values = zip(*returns, strict=True)
            plt.scatter(steps, values, marker="•" if self.app.no_color else "dot", label="episode" if legend else None)
            if view.smoothing > 1:
                (line,) = self.markers("*")
                plt.plot(steps, smoothed(values, view), marker=line, label=avg if legend else None)
            xs, ys = list(steps), list(values)
        if evals:
            plt.scatter([e[0] for e in evals], [e[1] for e in evals], marker="o", label="eval" if legend else None)
            xs, ys = xs + [e[0] for e in evals], ys + [e[1] for e in evals]
        self.ticks(xs, ys, legend_rows=series if legend and xs else 0)
        curve = smoothed([r[1] for r in returns], view) if returns else []
        self.last_draw = {"title": self.title, "xs": xs, "curve": curve}
        self.refresh()


class LossPlot(Plot):
    """Critic loss (eq. 2) and actor loss (eq. 4, right axis ⅃) over updates."""

    def draw(self, updates: Sequence[dict], view: View | None = None) -> None:
        plt, view = self.plt, view or View()
        plt.clear_data()
        rows = [u for u in updates if u.get("critic_loss") is not None]
        rows = [u for _, u in in_window([(u["step"], u) for u in rows], view, rows[-1]["step"] if rows else 0)]
        actor = [(u["step"], u["actor_loss"]) for u in rows if u.get("actor_loss") is not None]
        legend = self.legend_fits(1 + bool(actor))
        readout = ""
        if rows:
            readout = f" {compact(rows[-1]['critic_loss'])}" + (f" | {compact(actor[-1][1])}" if actor else "")
        avg = f", avg {view.smoothing}" if view.smoothing > 1 else ""  # (s smooths these curves too)
        self.fit_title(f"loss: critic eq.2 (L) | actor eq.4 (⅃){avg}{readout}",
                       f"loss critic (L) | actor (⅃){avg}{readout}", f"loss critic (L) | actor (⅃){avg}",
                       f"loss critic L | actor ⅃{avg}", "loss critic L | actor ⅃", view=view)
        if rows:
            steps = [u["step"] for u in rows]
            critic_marker, actor_marker = self.markers("c", "a")
            critic = smoothed([u["critic_loss"] for u in rows], view)
            plt.plot(steps, critic, marker=critic_marker, label="critic" if legend else None)
            if actor:
                a_steps, a_values = zip(*actor, strict=True)
                plt.plot(a_steps, smoothed(a_values, view), marker=actor_marker, label="actor" if legend else None,
                         yside="right")
                self.ticks([], smoothed(a_values, view), yside="right", legend_rows=2 if legend else 0)
            self.ticks(steps, critic, legend_rows=(1 + bool(actor)) if legend else 0)
            self.last_draw = {"title": self.title, "xs": steps, "curve": critic}
        self.refresh()


class QPlot(Plot):
    """Mean Q1 and Q2 on the update's batch, and the gap between the two means, |mean Q1 - mean Q2| (right
    axis ⅃)."""

    def draw(self, updates: Sequence[dict], view: View | None = None) -> None:
        plt, view = self.plt, view or View()
        plt.clear_data()
        rows = [u for u in updates if u.get("q1_mean") is not None]
        rows = [u for _, u in in_window([(u["step"], u) for u in rows], view, rows[-1]["step"] if rows else 0)]
        twin = bool(rows) and rows[-1].get("q2_mean") is not None
        legend = self.legend_fits(3 if twin else 1)
        readout = ""
        if rows:
            last = rows[-1]
            readout = f" {compact(last['q1_mean'])}" + (f", {compact(last['q2_mean'])} | {compact(last['q_gap'])}"
                                                         if twin else "")
        avg = f", avg {view.smoothing}" if view.smoothing > 1 else ""  # (s smooths these curves too)
        if twin or not rows:
            self.fit_title(f"mean Q1, Q2 (L) | gap of means (⅃){avg}{readout}", f"Q1, Q2 (L) | gap (⅃){avg}{readout}",
                           f"mean Q1, Q2 (L) | gap of means (⅃){avg}", f"Q1, Q2 (L) | gap (⅃){avg}", "Q1 Q2 L | gap ⅃",
                           view=view)
        else:
            self.fit_title(f"mean Q on the batch{avg}{readout}", f"mean Q on the batch{avg}", "mean Q", view=view)
        if rows:
            steps = [u["step"] for u in rows]
            m1, m2, mg = self.markers("1", "2", "g")
            q1 = smoothed([u["q1_mean"] for u in rows], view)
            plt.plot(steps, q1, marker=m1, label=("Q1" if twin else "Q") if legend else None)
            values = list(q1)
            if twin:
                q2 = smoothed([u["q2_mean"] for u in rows], view)
                plt.plot(steps, q2, marker=m2, label="Q2" if legend else None)
                gap = smoothed([u["q_gap"] for u in rows], view)
                plt.plot(steps, gap, marker=mg, label="gap" if legend else None, yside="right")
                self.ticks([], gap, yside="right", legend_rows=3 if legend else 0)
                values += q2
            self.ticks(steps, values, legend_rows=(3 if twin else 1) if legend else 0)
        self.refresh()


class PriorityHistogram(Plot):
    """Histogram of the stored priorities p (eq. 14); on Pendulum many are negative."""

    def draw(self, priorities: np.ndarray | None, ranked: bool = True) -> None:
        plt = self.plt
        plt.clear_data()
        if not ranked:
            plt.title("uniform replay: no priorities")
        elif priorities is None or priorities.size == 0:
            plt.title("priorities p: none stored yet")
        else:
            plt.title(f"priorities p ({priorities.size:,} stored)")
            counts, edges = np.histogram(priorities, bins=30)
            centres = (edges[:-1] + edges[1:]) / 2
            plt.bar(centres.tolist(), counts.tolist(), width=0.9)
            self.ticks([float(edges[0]), float(edges[-1])], counts.tolist())
        self.refresh()


class RankPlot(Plot):
    """Eq. (12): P(rank) for the current alpha and buffer size, with the last batch's ranks."""

    def draw(self, size: int, alpha: float, ranks: np.ndarray | None, ranked: bool = True) -> None:
        plt = self.plt
        plt.clear_data()
        if not ranked:
            plt.title("P(j) = 1/S: uniform replay")
            self.refresh()
            return
        if size == 0 or ranks is None:
            plt.title("P(rank), eq.12: after the first batch")
            self.refresh()
            return
        p = rank_probabilities(size, alpha)
        top = max(1, size // 100)
        legend = self.legend_fits(2)
        self.fit_title(f"P(rank) eq.12: top 1% {100 * p[:top].sum():.0f}%" + ("" if legend else ", batch x"),
                       f"P(rank) eq.12, top 1% {100 * p[:top].sum():.0f}%", "P(rank) eq.12")
        k = np.unique(np.geomspace(1, size, num=min(size, 200)).astype(int))
        (line,) = self.markers("-")
        plt.plot(np.log10(k).tolist(), np.log10(p[k - 1]).tolist(), marker=line, label="P(rank)" if legend else None)
        drawn = np.asarray(ranks)
        plt.scatter(np.log10(drawn).tolist(), np.log10(p[drawn - 1]).tolist(), marker="x",
                    label="batch" if legend else None)
        plt.xlabel("log10 rank")
        plt.ylabel("log10 P")
        self.ticks(np.log10(k).tolist(), [])
        high, low = float(np.log10(p[0])), float(np.log10(p[-1]))
        top, bottom = math.floor(high * 2) / 2, math.ceil(low * 2) / 2
        plt.yticks([bottom, top], [compact(bottom), compact(top)])  # two labels: they never collide
        if legend:  # the legend's two rows above the curve
            plt.ylim(low, high + (high - low) * 2 / max(1, self.rows() - 2))
        self.refresh()


class WeightsPlot(Plot):
    """Eq. (13): the importance-sampling weights of the last batch, by rank."""

    def draw(self, weights: np.ndarray | None, ranks: np.ndarray | None, beta: float, ranked: bool = True) -> None:
        plt = self.plt
        plt.clear_data()
        if not ranked:
            plt.title("IS weights eq.13: uniform, all 1")
        elif weights is None or ranks is None:
            plt.title("IS weights eq.13: after the first batch")
        else:
            order = np.argsort(ranks, kind="stable")
            plt.title(f"IS weights eq.13, beta {beta:.2f}")
            n = len(weights)
            plt.bar(list(range(1, n + 1)), weights[order].tolist(), width=0.8)
            ticks = sorted({1, n // 2, n})
            plt.xticks(ticks, [str(t) for t in ticks])
            plt.yticks([0, 0.5, 1], ["0", "0.5", "1"])
            plt.xlabel("sample, by rank")
            plt.ylim(0, 1.05)
        self.refresh()


class BufferStrip(Static):
    """The buffer's slots left to right, each column the mean priority rank of its slots (rank-based replay)
    or their mean age (uniform replay), taller = higher priority or newer; markers for the write position
    and the last batch."""

    _args: tuple | None = None

    def on_resize(self) -> None:
        if self._args is not None:
            self.draw(*self._args)

    def draw(self, priorities: np.ndarray | None, size: int, capacity: int, pos: int,
             last: np.ndarray | None) -> None:
        self._args = (priorities, size, capacity, pos, last)
        if self.size.width < 12:
            return  # not laid out yet: drawn again on resize
        width = self.size.width - 2
        text = Text(no_wrap=True, overflow="ellipsis")
        text.append(f"slots 0-{capacity - 1:,} ({capacity / width:.0f}/col): ", style="bold")
        text.append("tall=high p " if priorities is not None else "tall=new ")
        text.append("^", style="bold red")
        text.append("=batch ")
        text.append("W", style="bold green")
        text.append("=next write\n")
        columns = np.minimum((np.arange(capacity) * width) // max(1, capacity), width - 1)
        if size > 0:
            if priorities is not None:  # 1 = the highest priority
                ranks = np.empty(size)
                ranks[np.argsort(-priorities, kind="stable")] = np.arange(size)
                height = 1.0 - ranks / max(1, size - 1)
            else:  # 1 = the newest transition (the ring's age: steps since it was written)
                age = (pos - 1 - np.arange(size)) % capacity
                height = 1.0 - age / max(1, size - 1)
            level = np.full(width, -1.0)
            sums = np.bincount(columns[:size], weights=height, minlength=width)
            counts = np.bincount(columns[:size], minlength=width)
            level[counts > 0] = sums[counts > 0] / counts[counts > 0]
            for value in level:
                if value < 0:
                    text.append("·", style="dim")
                else:
                    i = round(value * (len(LEVELS) - 2)) + 1
                    red, blue = int(60 + 195 * value), int(60 + 195 * (1 - value))
                    text.append(LEVELS[i], style=f"rgb({red},90,{blue})")
        else:
            text.append("·" * width, style="dim")
        marks = [" "] * width
        if last is not None:
            for c in np.unique(columns[np.asarray(last) % capacity]):
                marks[c] = "^"
        marks[columns[pos % capacity]] = "W"
        text.append("\n")
        for m in marks:
            text.append(m, style={"^": "bold red", "W": "bold green"}.get(m, ""))
        self.update(text)


def cell(trace: dict, key: str, i: int) -> str:
    """One number of the step table, compact: slots and ranks whole, P(j) as ``4.2e-2``, the rest in at most
    5 characters."""
    column = trace.get(key)
    if column is None:
        return "-"
    if key in ("indices", "ranks"):
        return str(int(column[i]))
    if key == "probabilities":
        return f"{float(column[i]):.1e}".replace("e-0", "e-")  # 4.2e-2
    return compact(float(column[i]))


#: display width of a step column: slot and rank up to 5 digits, P(j) 6, other numbers 5 (+1 space)
STEP_WIDTHS = {"indices": 6, "ranks": 6, "probabilities": 7}


def column_width(column: Column) -> int:
    return max(STEP_WIDTHS.get(column.key, 6), len(column.header) + 1)


def shown_columns(spec: AlgoSpec, width: int) -> list[Column]:
    """The algorithm's step columns (`dnper_edu.trace.step_columns`) that fit in ``width``: every one where
    there is room, else without the wide ones (Q', γ(1-d): the row detail below the table shows them)."""
    every = step_columns(spec)
    if sum(column_width(c) for c in every) <= width:
        return every
    return [c for c in every if not c.wide]


class StepTable(DataTable):
    """One row per sample of the traced update, every number from the library's trace, in the columns the
    algorithm has; slot and rank stay pinned on the left. A new update keeps the cursor and the scroll
    position where they were."""

    def __init__(self, **kwargs) -> None:
        super().__init__(cell_padding=0, fixed_columns=2, **kwargs)
        self._shown: dict | None = None
        self._order: np.ndarray | None = None
        self.shown: list[Column] = []

    def on_mount(self) -> None:
        self.cursor_type = "row"
        self.zebra_stripes = True

    def show(self, trace: dict, spec: AlgoSpec, width: int) -> None:
        columns = shown_columns(spec, width)
        if self._shown is trace and columns == self.shown:
            return
        row, scroll = self.cursor_row, self.scroll_y
        if columns != self.shown:  # another algorithm, or another width: other columns
            self.clear(columns=True)
            for c in columns:
                self.add_column(c.header, key=c.key, width=column_width(c))
            self.shown = columns
        else:
            self.clear()
        n = len(trace["indices"])
        self._order = np.arange(n) if trace.get("ranks") is None else np.argsort(trace["ranks"], kind="stable")
        for i in self._order:
            self.add_row(*[cell(trace, c.key, int(i)) for c in columns])
        self._shown = trace
        if n:
            self.move_cursor(row=min(row, n - 1), animate=False, scroll=False)
            self.scroll_to(y=scroll, animate=False)

    def selected_sample(self) -> int | None:
        """The trace index of the highlighted row."""
        if self._order is None or not len(self._order):
            return None
        return int(self._order[min(self.cursor_row, len(self._order) - 1)])


class RowDetail(Static):
    """The selected row's targets redone with its numbers: eq. 8 and 9 (eq. 3 for one critic), the target
    actions they were evaluated at, and how many times the slot was drawn."""

    def show(self, trace: dict, i: int | None) -> None:
        if i is None:
            self.update("")
            return
        text = Text(no_wrap=False)
        *targets, actions = target_arithmetic(trace, i, digits=5)  # (enough to redo each sum by hand)
        rank = f" rank {cell(trace, 'ranks', i)}" if trace.get("ranks") is not None else ""
        text.append(f"slot {cell(trace, 'indices', i)}{rank}: ", style="bold")
        text.append(actions + "\n")
        text.append("\n".join(targets), style="cyan")
        copies = int((trace["indices"] == trace["indices"][i]).sum())
        if copies > 1:
            times = "twice" if copies == 2 else f"{copies} times"
            text.append(f"\nthis slot is in the batch {times}: each copy has its own target noise", style="dim")
        self.update(text)
