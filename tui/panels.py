r"""The three tabs of dnper-tui, one container each: Training (returns, losses, Q, the agent), Buffer (what
the algorithm's replay holds and draws) and Step (one update, number by number). Each draws from the
`dnper_tui.model.Model` when its tab is shown; none computes an equation itself.
"""

from __future__ import annotations

from typing import Any

from rich.text import Text
from textual.app import ComposeResult
from textual.containers import Container
from textual.widgets import Static

from dnper_edu.algorithms import ALGORITHMS

from .agent_view import AgentView
from .model import Model, run_label
from .widgets import (
    BufferStrip,
    LossPlot,
    PriorityHistogram,
    QPlot,
    RankPlot,
    ReturnsPlot,
    RowDetail,
    StepTable,
    View,
    WeightsPlot,
    compact,
)


class TrainingPanel(Container):
    """Returns, losses, Q values and the agent, live."""

    def compose(self) -> ComposeResult:
        with Container(id="training-grid"):
            yield ReturnsPlot(id="returns")
            yield LossPlot(id="losses")
            yield QPlot(id="q")
            yield AgentView(id="agent")

    def draw(self, m: Model, view: View) -> None:
        self.query_one(ReturnsPlot).draw(m.returns, m.evals, view)
        self.query_one(LossPlot).draw(m.updates, view)
        self.query_one(QPlot).draw(m.updates, view)
        agent = self.query_one(AgentView)
        if m.frame is not None and m.meta is not None:
            step, episode = m.position()
            agent.show(m.meta.config.env_id, m.frame.obs, m.frame.action, step, episode)
        elif (m.finished is not None or m.failed is not None) and not agent.ended:
            agent.ended = True
            agent.update("the run is over: no agent to draw (resume it with --total-steps N to train on)")


class BufferPanel(Container):
    """Rank-based replay: the priorities, eq. 12 over ranks, eq. 13's weights, the slots. Uniform replay: what
    it has, the ring of slots by age, P = 1/S, the batch's slots."""

    def compose(self) -> ComposeResult:
        with Container(id="buffer-grid"):
            yield PriorityHistogram(id="histogram")
            yield RankPlot(id="ranks")
            yield WeightsPlot(id="weights")
            yield Static(id="buffer-notes")
        yield Static(id="uniform-notes")
        yield BufferStrip(id="strip")

    def draw(self, m: Model) -> None:
        if m.meta is None:
            return
        snap, ranked = m.snapshot, m.meta.prioritized
        self.set_class(not ranked, "uniform")  # (the CSS hides the rank plots for uniform replay)
        if ranked:
            ranks = snap.last_ranks if snap is not None else None
            self.query_one(PriorityHistogram).draw(snap.priorities if snap is not None else None)
            self.query_one(RankPlot).draw(snap.size if snap else 0, m.meta.config.alpha, ranks)
            self.query_one(WeightsPlot).draw(snap.last_weights if snap is not None else None, ranks,
                                             snap.beta if snap else 0.0)
            self.query_one("#buffer-notes", Static).update(rank_notes(m))
        else:
            self.query_one("#uniform-notes", Static).update(uniform_notes(m))
        if snap is not None:
            self.query_one(BufferStrip).draw(snap.priorities if ranked else None, snap.size, snap.capacity, snap.pos,
                                             snap.last_indices)


def rank_notes(m: Model) -> Text:
    snap = m.snapshot
    text = Text()
    size, capacity = (snap.size, snap.capacity) if snap else (0, 0)
    text.append("Rank-based replay\n", style="bold")
    if snap is None or snap.last_ranks is None:
        text.append(f"stored {size:,} of {capacity:,}; no batch drawn\nyet: the plots fill at the first update.\n")
    elif snap.priorities is not None and size:
        negative = float((snap.priorities < 0).mean())
        what = "eq. 14" if m.meta.spec.priority == "dnper" else "|δ| + ε"
        text.append(f"stored {size:,} of {capacity:,}; p = {what};\n{100 * negative:.0f}% of priorities < 0: ")
        text.append("only their\norder counts (eq. 12).\n")
        text.append(f"alpha {m.meta.config.alpha:g}: how much ranks matter\n")
        text.append(f"beta {snap.beta:.3f}: how much eq. 13 corrects\n")
    if snap is not None:
        text.append(f"updates so far: {snap.updates:,}", style="dim")
    return text


def uniform_notes(m: Model) -> Text:
    """What uniform replay is, with this buffer's numbers: the ring, P = 1/S, the last batch's slots."""
    snap = m.snapshot
    text = Text()
    text.append(f"Uniform replay ({run_label(m.meta)})\n", style="bold")
    if snap is None:
        return text
    size, capacity = snap.size, snap.capacity
    share = f"1/{size:,}" if size else "1/N"
    text.append(f"a ring of {capacity:,} slots, {size:,} stored; the next transition goes to slot {snap.pos:,}"
                + (", over the oldest\n" if size == capacity else "\n"))
    own = ALGORITHMS[m.meta.config.algo].replay == "rank"  # (rank-based, and this run set --replay uniform)
    text.append(f"every stored transition is drawn with P(j) = 1/N = {share} (N stored), and every weight is "
                "W_j = 1:\n"
                "no priorities, nothing to correct"
                + (f" ({m.meta.config.algo}'s own rank-based replay, eq. 12-14, is off in this run)\n" if own
                   else " (eq. 12-14 belong to rank-based replay: per-ddpg, dnper)\n"))
    if snap.last_indices is not None and size:
        slots = sorted(int(s) for s in snap.last_indices)
        ages = [(snap.pos - 1 - s) % capacity for s in slots]
        shown = ", ".join(str(s) for s in slots[:16]) + (" ..." if len(slots) > 16 else "")
        text.append(f"the last batch: slots {shown}\n")
        text.append(f"their ages: newest {min(ages):,} steps, oldest {max(ages):,}, median "
                    f"{sorted(ages)[len(ages) // 2]:,}\n", style="dim")
    text.append(f"updates so far: {snap.updates:,}", style="dim")
    return text


class StepPanel(Container):
    """One traced update: its summary, its batch (one row per sample, the algorithm's own columns), and the
    selected row's targets redone by hand."""

    def compose(self) -> ComposeResult:
        yield Static(id="step-summary")
        yield StepTable(id="step-table")
        yield RowDetail(id="row-detail")

    def draw(self, m: Model, width: int, ended_hint: str) -> None:
        summary = self.query_one("#step-summary", Static)
        if m.meta is None:
            return
        if m.trace is None:
            if m.finished is not None or m.failed is not None:
                summary.update(f"Training has ended: no update to step through. {ended_hint}")
            else:
                summary.update("Press n: training pauses, one update runs, and every number it computes for its "
                               "batch appears here, each column headed with its equation, from the library's "
                               "update trace. n again: the next one.")
            return
        summary.update(step_summary(m, m.trace, m.trace_step))
        table = self.query_one(StepTable)
        table.show(m.trace, m.meta.spec, width)
        self.show_row(m)

    def show_row(self, m: Model) -> None:
        if m.trace is not None:
            self.query_one(RowDetail).show(m.trace, self.query_one(StepTable).selected_sample())


def step_summary(m: Model, tr: dict[str, Any], step: int) -> Text:
    """What this update computed, in the algorithm's own terms ("eq.10", as the plot titles write it: a line
    never breaks inside an equation's name)."""
    spec = m.meta.spec
    text = Text()
    actor = "-" if tr["actor_loss"] is None else compact(tr["actor_loss"])
    text.append(f"update {tr['update']} at step {step:,} ({tr['algo']}): ", style="bold")
    text.append(f"critic loss (eq.2) {compact(tr['critic_loss'])}, actor loss (eq.4) {actor}")
    if spec.policy_delay > 1 and tr["actor_loss"] is None:
        text.append(f" (actor and targets move every {spec.policy_delay} updates)", style="dim")
    text.append("\n")
    text.append(f"rows by rank, beta {tr['beta']:.3f}; " if tr["ranks"] is not None else "uniform replay; ")
    if tr["y2"] is not None:
        text.append("y = min(y1, y2) (eq.11)" + ("; δ = |y1-Q1| + |y2-Q2| (eq.10)" if spec.priority else "")
                    + ("; one target action for both critics" if tr.get("shared_noise") else ""))
    else:
        text.append("one critic: y = r + γ(1-d)Q'(s', μ'(s')) (eq.3); |δ| = |y - Q| (eq.7)")
    if tr["priority"] is not None:
        text.append("; p = δ + r + ε (eq.14)" if spec.priority == "dnper" else "; p = |δ| + ε")
    discount = tr.get("discount")
    if discount is not None and len(discount) and (discount == discount[0]).all():
        text.append(f"; γ(1-d) = {float(discount[0]):g} for every row (no terminal state)" if discount[0] > 0
                    else "; every row is terminal: γ(1-d) = 0")
    return text
