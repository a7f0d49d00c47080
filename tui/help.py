r"""dnper-tui's help screen: every key, header field, panel, symbol and column, for the algorithm running."""

from __future__ import annotations

import re

from rich.text import Text
from textual.app import ComposeResult
from textual.binding import Binding
from textual.containers import VerticalScroll
from textual.screen import ModalScreen
from textual.widgets import Footer, Static

from .cli import KEYS
from .model import run_label
from .session import Started


def _prose(text: str) -> str:
    """Paragraphs as one line each (the screen wraps them to its width); blank lines stay."""
    return re.sub(r"(?<!\n)\n(?!\n|$)", " ", text)


HEADER = """\
The header. Line 1: the algorithm (and any piece a setting changed, as "uniform replay"), the
environment, the seed and the state (RUNNING, PAUSED, STEPPING for one update, WARM-UP while the first
random-action steps fill the buffer, STOPPING, DONE, ERROR), "+N queued" for n presses still to run,
then the step (environment steps so far, of the run's total) and the episode the newest step belongs
to. In a narrow terminal the state and the step come first. Line 2: last ep, the return of the last
finished training episode (with exploration noise); best ep, the best of them so far; eval, the last
evaluation (the mean return of a few episodes without noise, from start states fixed for the run);
steps/s over the last few seconds of training and ETA, the time to the end at that speed ("~N steps/s":
the rate before a pause, until it is measured again; "- steps/s": paused, stepping, or not measured
yet); then the run folder, and (saved N) the step of the last checkpoint. When the run is DONE, line 2
reads the final evaluation as its mean ± the standard deviation over its episodes.

This help scrolls: the arrow keys, Page Up / Page Down, or the mouse wheel.
"""


def help_text(meta: Started | None) -> Text:
    text = Text()
    text.append("dnper-tui: keys\n", style="bold")
    text.append(KEYS + "\n\n")
    text.append(_prose(HEADER) + "\n", style="")
    text.append("Training [1]\n", style="bold")
    text.append(_prose("returns: every training episode (•), their moving average (the line; s changes its\n"
                       "window, 1 is none), the evaluations (o); the title reads the latest values. loss: the\n"
                       "critic's eq. 2 and the actor's eq. 4 (right axis, ⅃). Q: the mean of Q1 and of Q2 over\n"
                       "the update's batch, and the gap between the two means, |mean Q1 - mean Q2| (right axis).\n"
                       "w shows the last 10 000 steps or all of them. Legends sit above the data; without\n"
                       "colour each series has its own marker. agent: the current episode, drawn from the\n"
                       "observation (the pendulum and its torque, the car on the hill, the lander).\n\n"))
    text.append("Buffer [2]\n", style="bold")
    if meta is None or meta.prioritized:
        text.append(_prose("priorities: a histogram of every stored p (eq. 14 adds the raw reward, so p can be < 0).\n"
                           "P(rank): eq. 12 on log axes, x the last batch's ranks. weights: eq. 13 for the last\n"
                           "batch, by rank. The strip: the buffer's slots left to right, each column the mean rank\n"
                           "of its slots (taller = higher priority), ^ under the columns the last batch drew from,\n"
                           "W the slot the next transition is written to.\n\n"))
    else:
        text.append(_prose(f"{run_label(meta)} replays uniformly: each of the N stored transitions has P = 1/N and\n"
                           "weight 1.\n"
                           "The strip: the ring of slots left to right, each column the mean age of its slots\n"
                           "(taller = newer), ^ the last batch's slots, W where the next transition goes.\n\n"))
    text.append("Step [3]\n", style="bold")
    text.append(_prose("n runs one update and shows its batch, one row per sample (by rank for rank-based\n"
                       "replay), in the columns the algorithm has, each headed with its equation: slot, rank,\n"
                       "P (eq. 12), W (eq. 13), the reward r, γ(1-d) and the target critics' Q' at the target\n"
                       "actions (where there is room), the targets (y1, y2 of eq. 8, 9, or y of eq. 3 for one\n"
                       "critic), y = min(y1, y2) (eq. 11), Q1 and Q2, the TD error δ (eq. 10, or |δ| of eq. 7)\n"
                       "and the priority written back (p of eq. 14, or |δ| + ε for PER). Below the table, the\n"
                       "selected row's targets redone with its numbers (the arrows move the selection). One\n"
                       "slot can be drawn twice: each copy has its own target noise, and the buffer writes\n"
                       "back the mean of the copies' p.\n"))
    if meta is not None and meta.spec.policy_delay > 1:
        text.append(f"{meta.config.algo} updates the actor and the targets every {meta.spec.policy_delay} "
                    "updates.\n")
    return text


class HelpScreen(ModalScreen):
    """What every key, header field, panel, symbol and column means; its own keys in the footer."""

    BINDINGS = [Binding("escape,question_mark,h,f1", "app.pop_screen", "close help", key_display="esc"),
                Binding("q", "app.quit_training", "quit")]

    def __init__(self, text: Text) -> None:
        super().__init__()
        self._text = text

    def compose(self) -> ComposeResult:
        with VerticalScroll(id="help"):
            yield Static(self._text)
        yield Footer()
