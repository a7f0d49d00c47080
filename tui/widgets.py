r"""The panels of dnper-tui. Each draws from the UI's model; none computes an equation itself:
the step table shows the numbers of the library's update trace, the rank distribution is
`dnper_edu.replay.rank_probabilities` (eq. 12)."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from rich.text import Text
from textual.widgets import DataTable, Static
from textual_plotext import PlotextPlot

from dnper_edu.replay import rank_probabilities
from dnper_edu.study.plots import moving_average

LEVELS = " ▁▂▃▄▅▆▇█"  # block heights encode a value without colour


def _fmt(x: float | None, width: int = 8) -> str:
    if x is None or x != x:
        return "-"
    if abs(x) >= 1e4 or (abs(x) < 1e-3 and x != 0):
        return f"{x:.2e}"
    return f"{x:.{max(1, width - len(str(int(abs(x)))) - 3)}f}"


class ReturnsPlot(PlotextPlot):
    """Training returns per episode, their moving average, and the evaluation points."""

    def draw(self, returns: Sequence[tuple[int, float]], evals: Sequence[tuple[int, float, float]]) -> None:
        plt = self.plt
        plt.clear_data()
        plt.title("returns: episodes, average of 10, evaluations")
        if returns:
            steps, values = zip(*returns, strict=True)
            plt.scatter(steps, values, marker="dot", label="episode")
            plt.plot(steps, moving_average(np.asarray(values), 10).tolist(), marker="braille", label="avg 10")
        if evals:
            plt.scatter([e[0] for e in evals], [e[1] for e in evals], marker="o", label="eval")
        plt.xlabel("step")
        self.refresh()


class LossPlot(PlotextPlot):
    """Critic loss (eq. 2) and actor loss (eq. 4) over updates."""

    def draw(self, updates: Sequence[dict]) -> None:
        plt = self.plt
        plt.clear_data()
        plt.title("loss: critic eq.2 | actor eq.4")
        rows = [u for u in updates if u.get("critic_loss") is not None]
        if rows:
            steps = [u["step"] for u in rows]
            plt.plot(steps, [u["critic_loss"] for u in rows], marker="braille", label="critic")
            actor = [(u["step"], u["actor_loss"]) for u in rows if u.get("actor_loss") is not None]
            if actor:
                plt.plot(*zip(*actor, strict=True), marker="braille", label="actor", yside="right")
        self.refresh()


class QPlot(PlotextPlot):
    """Mean Q1 and Q2 on the update's batch, and their gap (what the twin critics disagree on)."""

    def draw(self, updates: Sequence[dict]) -> None:
        plt = self.plt
        plt.clear_data()
        plt.title("mean Q1, Q2 | gap |Q1-Q2|")
        rows = [u for u in updates if u.get("q1_mean") is not None]
        if rows:
            steps = [u["step"] for u in rows]
            plt.plot(steps, [u["q1_mean"] for u in rows], marker="braille", label="Q1")
            if rows[-1].get("q2_mean") is not None:
                plt.plot(steps, [u["q2_mean"] for u in rows], marker="braille", label="Q2")
                plt.plot(steps, [u["q_gap"] for u in rows], marker="braille", label="gap", yside="right")
        self.refresh()


class PriorityHistogram(PlotextPlot):
    """Histogram of the stored priorities p (eq. 14); on Pendulum many are negative."""

    def draw(self, priorities: np.ndarray | None) -> None:
        plt = self.plt
        plt.clear_data()
        if priorities is None or priorities.size == 0:
            plt.title("uniform replay: no priorities")
        else:
            plt.title(f"priorities p, eq. 14 ({priorities.size:,} stored)")
            counts, edges = np.histogram(priorities, bins=30)
            centres = (edges[:-1] + edges[1:]) / 2
            plt.bar(centres.tolist(), counts.tolist(), width=0.9)
            ticks = np.linspace(edges[0], edges[-1], 5)
            plt.xticks(ticks.tolist(), [_fmt(float(t), 5) for t in ticks])
        self.refresh()


class RankPlot(PlotextPlot):
    """Eq. (12): P(rank) for the current alpha and buffer size, with the last batch's ranks."""

    def draw(self, size: int, alpha: float, ranks: np.ndarray | None) -> None:
        plt = self.plt
        plt.clear_data()
        if size == 0 or ranks is None:
            plt.title("P(j) over ranks (eq. 12): uniform replay" if ranks is None else "P(j): empty buffer")
            self.refresh()
            return
        p = rank_probabilities(size, alpha)
        top = max(1, size // 100)
        plt.title(f"P(rank) eq.12, alpha {alpha:g}: top 1% get {100 * p[:top].sum():.0f}%")
        k = np.unique(np.geomspace(1, size, num=min(size, 200)).astype(int))
        plt.plot(np.log10(k).tolist(), np.log10(p[k - 1]).tolist(), marker="braille", label="P(rank)")
        drawn = np.asarray(ranks)
        plt.scatter(np.log10(drawn).tolist(), np.log10(p[drawn - 1]).tolist(), marker="x", label="last batch")
        plt.xlabel("log10 rank")
        plt.ylabel("log10 P")
        self.refresh()


class WeightsPlot(PlotextPlot):
    """Eq. (13): the importance-sampling weights of the last batch, by rank."""

    def draw(self, weights: np.ndarray | None, ranks: np.ndarray | None, beta: float) -> None:
        plt = self.plt
        plt.clear_data()
        if weights is None or ranks is None:
            plt.title("IS weights (eq. 13): uniform replay, all 1")
        else:
            order = np.argsort(ranks)
            plt.title(f"IS weights eq.13, beta {beta:.2f}, by rank")
            n = len(weights)
            plt.bar(list(range(1, n + 1)), weights[order].tolist(), width=0.8)
            ticks = sorted({1, *range(8, n + 1, 8), n})
            plt.xticks(ticks, [str(t) for t in ticks])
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
        text = Text()
        text.append(f"buffer {size:,}/{capacity:,}, {capacity / width:.0f} slots per column: ", style="bold")
        text.append("taller = higher priority  ")
        text.append("^", style="bold red")
        text.append(" last batch  ")
        text.append("W", style="bold green")
        text.append(" write\n")
        columns = np.minimum((np.arange(capacity) * width) // max(1, capacity), width - 1)
        if priorities is not None and size > 0:
            ranks = np.empty(size)
            ranks[np.argsort(-priorities)] = np.arange(size)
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
    ("indices", "slot"), ("ranks", "rank"), ("probabilities", "P(j) (12)"), ("weights", "W_j (13)"),
    ("reward", "r"), ("y1", "y1 (8)"), ("y2", "y2 (9)"), ("y", "y (11)"), ("q1", "Q1"), ("q2", "Q2"),
    ("delta", "δ (10)"), ("priority", "p (14)"),
]


class StepTable(DataTable):
    """One row per sample of the traced update, every number from the library's trace."""

    def on_mount(self) -> None:
        self.cursor_type = "row"
        self.zebra_stripes = True
        for _, header in STEP_COLUMNS:
            self.add_column(header, key=header)

    def show(self, trace: dict) -> None:
        self.clear()
        n = len(trace["indices"])
        order = np.arange(n) if trace.get("ranks") is None else np.argsort(trace["ranks"], kind="stable")
        for i in order:
            row = []
            for key, _ in STEP_COLUMNS:
                column = trace.get(key)
                if column is None:
                    row.append("-")
                elif key in ("indices", "ranks"):
                    row.append(str(int(column[i])))
                elif key == "probabilities":
                    row.append(f"{column[i]:.2e}")
                else:
                    row.append(_fmt(float(column[i])))
            self.add_row(*row)
