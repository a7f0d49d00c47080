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

import numpy as np
from rich.text import Text
from textual.widgets import DataTable, Static
from textual.widgets.data_table import ColumnKey
from textual_plotext import PlotextPlot

from dnper_edu.replay import rank_probabilities
from dnper_edu.study.plots import moving_average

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


class Plot(PlotextPlot):
    """A plotext plot with compact, few ticks (labels that do not run together at 80 columns)."""

    def ticks(self, xs: Sequence[float], ys: Sequence[float], yside: str = "left") -> None:
        plt = self.plt
        if len(xs):
            xt = nice_ticks(float(min(xs)), float(max(xs)), 4)
            plt.xticks(xt, [compact(t) for t in xt])
        if len(ys):
            finite = [y for y in ys if y == y]
            if finite:
                yt = nice_ticks(float(min(finite)), float(max(finite)), 3)
                yt = [yt[0], yt[-1]] if len(yt) > 2 else yt  # two labels: on a 4-row plot they never collide
                plt.yticks(yt, [compact(t) for t in yt], yside=yside)

    def markers(self, *names: str) -> list[str]:
        """Braille lines in colour; a distinct character per series without colour."""
        if self.app.no_color:
            return list(names)
        return ["braille"] * len(names)


class ReturnsPlot(Plot):
    """Training returns per episode, their moving average, and the evaluation points."""

    def draw(self, returns: Sequence[tuple[int, float]], evals: Sequence[tuple[int, float, float]]) -> None:
        plt = self.plt
        plt.clear_data()
        plt.title("returns: episodes •, average of 10, evals o")
        xs, ys = [], []
        if returns:
            steps, values = zip(*returns, strict=True)
            plt.scatter(steps, values, marker="•" if self.app.no_color else "dot", label="episode")
            (avg,) = self.markers("*")
            plt.plot(steps, moving_average(np.asarray(values), 10).tolist(), marker=avg, label="avg 10")
            xs, ys = list(steps), list(values)
        if evals:
            plt.scatter([e[0] for e in evals], [e[1] for e in evals], marker="o", label="eval")
            xs, ys = xs + [e[0] for e in evals], ys + [e[1] for e in evals]
        self.ticks(xs, ys)
        self.refresh()


class LossPlot(Plot):
    """Critic loss (eq. 2) and actor loss (eq. 4, right axis ⅃) over updates."""

    def draw(self, updates: Sequence[dict]) -> None:
        plt = self.plt
        plt.clear_data()
        plt.title("loss: critic eq.2 (L) | actor eq.4 (⅃)")
        rows = [u for u in updates if u.get("critic_loss") is not None]
        if rows:
            steps = [u["step"] for u in rows]
            critic_marker, actor_marker = self.markers("c", "a")
            critic = [u["critic_loss"] for u in rows]
            plt.plot(steps, critic, marker=critic_marker, label="critic")
            actor = [(u["step"], u["actor_loss"]) for u in rows if u.get("actor_loss") is not None]
            if actor:
                a_steps, a_values = zip(*actor, strict=True)
                plt.plot(a_steps, a_values, marker=actor_marker, label="actor", yside="right")
                self.ticks([], a_values, yside="right")
            self.ticks(steps, critic)
        self.refresh()


class QPlot(Plot):
    """Mean Q1 and Q2 on the update's batch, and their gap (right axis ⅃)."""

    def draw(self, updates: Sequence[dict]) -> None:
        plt = self.plt
        plt.clear_data()
        rows = [u for u in updates if u.get("q1_mean") is not None]
        twin = bool(rows) and rows[-1].get("q2_mean") is not None
        plt.title("mean Q1, Q2 (L) | gap |Q1-Q2| (⅃)" if twin or not rows else "mean Q on the batch")
        if rows:
            steps = [u["step"] for u in rows]
            m1, m2, mg = self.markers("1", "2", "g")
            q1 = [u["q1_mean"] for u in rows]
            plt.plot(steps, q1, marker=m1, label="Q1" if twin else "Q")
            values = list(q1)
            if twin:
                q2 = [u["q2_mean"] for u in rows]
                plt.plot(steps, q2, marker=m2, label="Q2")
                gap = [u["q_gap"] for u in rows]
                plt.plot(steps, gap, marker=mg, label="gap", yside="right")
                self.ticks([], gap, yside="right")
                values += q2
            self.ticks(steps, values)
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
        plt.title(f"P(rank) eq.12: top 1% {100 * p[:top].sum():.0f}%")
        k = np.unique(np.geomspace(1, size, num=min(size, 200)).astype(int))
        (line,) = self.markers("-")
        plt.plot(np.log10(k).tolist(), np.log10(p[k - 1]).tolist(), marker=line, label="P(rank)")
        drawn = np.asarray(ranks)
        plt.scatter(np.log10(drawn).tolist(), np.log10(p[drawn - 1]).tolist(), marker="x", label="batch")
        plt.xlabel("log10 rank")
        self.ticks(np.log10(k).tolist(), [])
        top, bottom = math.floor(np.log10(p[0]) * 2) / 2, math.ceil(np.log10(p[-1]) * 2) / 2
        plt.yticks([bottom, top], [compact(bottom), compact(top)])  # two labels: they never collide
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
    """The buffer's slots left to right, each column the mean priority rank of its slots
    (taller = higher priority); markers for the write position and the last batch."""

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
        text.append(f"slots 1-{capacity:,} ({capacity / width:.0f}/col): ", style="bold")
        text.append("tall=high p ")
        text.append("^", style="bold red")
        text.append("=batch ")
        text.append("W", style="bold green")
        text.append("=next write\n")
        columns = np.minimum((np.arange(capacity) * width) // max(1, capacity), width - 1)
        if priorities is not None and size > 0:
            ranks = np.empty(size)
            ranks[np.argsort(-priorities, kind="stable")] = np.arange(size)
            level = np.full(width, -1.0)
            quantile = 1.0 - ranks / max(1, size - 1)  # 1 = highest priority
            sums = np.bincount(columns[:size], weights=quantile, minlength=width)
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
            filled = np.bincount(columns[:size], minlength=width) > 0
            text.append("".join("█" if f else "·" for f in filled), style="cyan")
        marks = [" "] * width
        if last is not None:
            for c in np.unique(columns[np.asarray(last) % capacity]):
                marks[c] = "^"
        marks[columns[pos % capacity]] = "W"
        text.append("\n")
        for m in marks:
            text.append(m, style={"^": "bold red", "W": "bold green"}.get(m, ""))
        self.update(text)


#: the step table's columns: (trace key, header with the equation number)
STEP_COLUMNS = [
    ("indices", "slot"), ("ranks", "rank"), ("probabilities", "P 12"), ("weights", "W 13"),
    ("reward", "r"), ("y1", "y1 8"), ("y2", "y2 9"), ("y", "y 11"), ("q1", "Q1"), ("q2", "Q2"),
    ("delta", "δ 10"), ("priority", "p 14"),
]


def cell(trace: dict, key: str, i: int) -> str:
    column = trace.get(key)
    if column is None:
        return "-"
    if key in ("indices", "ranks"):
        return str(int(column[i]))
    if key == "probabilities":
        return f"{float(column[i]):.1e}".replace("e-0", "e-")  # 4.2e-2
    return compact(float(column[i]))


#: display width of each step column: slot and rank up to 5 digits, P(j) 6, other numbers 5 (+1 space)
STEP_WIDTHS = {"indices": 6, "ranks": 6, "probabilities": 7}

#: what a column computes in algorithms other than dnper (the paper's equation numbers are DNPER-DDPG's):
#: one critic has the single target of eq. 3 and the TD error of eq. 7; PER-DDPG's priority is |delta| + eps
STEP_HEADERS = {
    "ddpg": {"y1": "y 3", "y": "y", "delta": "δ 7", "priority": "p"},
    "per-ddpg": {"y1": "y 3", "y": "y", "delta": "δ 7", "priority": "p |δ|"},
    "td3": {"delta": "δ", "priority": "p"},
}


def step_headers(algo: str) -> list[str]:
    """The Step table's column headers for ``algo`` (dnper's equation numbers where they apply)."""
    changes = STEP_HEADERS.get(algo, {})
    return [changes.get(key, header) for key, header in STEP_COLUMNS]


def row_detail_labels(algo: str) -> dict[str, str]:
    """The equation each number of the row detail comes from, for ``algo``."""
    if algo in ("ddpg", "per-ddpg"):
        return {"y": "(eq.3)", "delta": "(|y - Q|, eq.7)",
                "priority": "(|δ| + ε, PER's priority)" if algo == "per-ddpg" else "(not used: uniform replay)"}
    if algo == "td3":
        return {"y": "(eq.8,9 -> y eq.11)", "delta": "(not used: uniform replay)", "priority": "(not used)"}
    return {"y": "(eq.8,9 -> y eq.11)", "delta": "(eq.10)", "priority": "(eq.14)"}


class StepTable(DataTable):
    """One row per sample of the traced update, every number from the library's trace; slot and
    rank stay pinned on the left, compact numbers fit every column in 80 columns. A new update keeps
    the cursor and the scroll position where they were."""

    def __init__(self, **kwargs) -> None:
        super().__init__(cell_padding=0, fixed_columns=2, **kwargs)
        self._shown: dict | None = None
        self._order: np.ndarray | None = None
        self._algo = "dnper"

    def on_mount(self) -> None:
        self.cursor_type = "row"
        self.zebra_stripes = True
        for key, header in STEP_COLUMNS:
            self.add_column(header, key=header, width=STEP_WIDTHS.get(key, 6))

    def show(self, trace: dict) -> None:
        if self._shown is trace:
            return
        row, scroll = self.cursor_row, self.scroll_y
        algo = str(trace.get("algo", "dnper"))
        if algo != self._algo:  # headers that say what this algorithm computes
            for (_, key_header), label in zip(STEP_COLUMNS, step_headers(algo), strict=True):
                self.columns[ColumnKey(key_header)].label = Text(label)
            self._algo = algo
            self.refresh()
        self.clear()
        n = len(trace["indices"])
        self._order = np.arange(n) if trace.get("ranks") is None else np.argsort(trace["ranks"], kind="stable")
        for i in self._order:
            self.add_row(*[cell(trace, key, int(i)) for key, _ in STEP_COLUMNS])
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
    """Every number of the selected row, with the equation that computed it."""

    def show(self, trace: dict, i: int | None) -> None:
        if i is None:
            self.update("")
            return
        text = Text(no_wrap=False)
        get = {key: cell(trace, key, i) for key, _ in STEP_COLUMNS}
        text.append(f"slot {get['indices']} rank {get['ranks']}: ", style="bold")
        text.append(f"P(j) {get['probabilities']} (eq.12), W {get['weights']} (eq.13), r {get['reward']}; ")
        eq = row_detail_labels(str(trace.get("algo", "dnper")))
        if get["y2"] == "-":  # one critic: its target is eq. 3's
            text.append(f"y {get['y1']} {eq['y']}; Q {get['q1']}; ")
        else:
            text.append(f"y1 {get['y1']} y2 {get['y2']} -> y {get['y']} {eq['y']}; Q1 {get['q1']} Q2 {get['q2']}; ")
        text.append(f"δ {get['delta']} {eq['delta']}; p {get['priority']} {eq['priority']}")
        if trace.get("indices") is not None and int((trace["indices"] == trace["indices"][i]).sum()) > 1:
            text.append("  this slot is in the batch more than once: each copy has its own target noise",
                        style="dim")
        self.update(text)
