r"""What dnper-tui knows, built only from the training session's events, and the header it draws from it.

The header and the panels read one snapshot of this state per refresh, so they agree: the step and the
episode in the header are those of the agent's line under the plots (both from the newest environment
step the session sent).
"""

from __future__ import annotations

from collections import deque
from typing import Any

from rich.text import Text

from dnper_edu.events import Checkpointed, EnvStep, EpisodeEnd, Evaluation, Finished, Paused, UpdateLog, UpdateTrace

from .session import BufferSnapshot, Failed, Progress, Started


def format_eta(seconds: float) -> str:
    """``h:mm:ss`` (or ``m:ss`` under an hour)."""
    seconds = round(max(0.0, seconds))
    hours, rest = divmod(seconds, 3600)
    minutes, secs = divmod(rest, 60)
    return f"{hours}:{minutes:02d}:{secs:02d}" if hours else f"{minutes}:{secs:02d}"



#: the fewest steps a measured rate must span to be shown after a pause (n's single steps do not)
RATE_MIN_STEPS = 100

class Model:
    """What the UI knows, built only from the session's events."""

    def __init__(self) -> None:
        self.meta: Started | None = None
        self.label = ""  # `run_label` of the run, made once when it starts (the header shows it at every refresh)
        self.progress = "starting"  # what the session is doing before Started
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
        self.saved_step: int | None = None  # the step of the newest checkpoint (a resumed run's own, at first)
        self.paused_at: tuple[int, int] | None = None  # (step, updates) where the loop last paused
        self.best = float("-inf")
        self._rate: deque[tuple[float, int]] = deque(maxlen=12)
        self.last_rate: float | None = None  # the rate before the window restarted (a pause), shown meanwhile

    def apply(self, item: Any) -> None:
        if isinstance(item, Progress):
            self.progress = item.message
        elif isinstance(item, Started):
            self.meta, self.label = item, run_label(item)
            self.returns = list(item.returns)
            # a resumed run's history comes from its folder; events seen before Started stay otherwise
            self.updates = list(item.updates) or self.updates
            self.evals = list(item.evals) or self.evals
            self.best = max((r for _, r in self.returns), default=float("-inf"))
            if item.step > 0:  # resumed: its checkpoint holds the steps it starts from
                self.saved_step = item.step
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
            self._snapshot(item)
        elif isinstance(item, Checkpointed):
            self.checkpoint, self.saved_step = item, item.step
        elif isinstance(item, Paused):
            self.paused_at = (item.step, item.updates)
            self.restart_rate()  # the rate (and so the ETA) counts running time only
        elif isinstance(item, Finished) and item.reason != "partial":
            self.finished = item
        elif isinstance(item, Failed):
            self.failed = item.message

    def _snapshot(self, item: BufferSnapshot) -> None:
        self.snapshot = item
        if item.updates == 0:  # the warm-up: random actions and no updates are not the rate training runs at
            return
        if self._rate and self._rate[-1][1] == item.step:  # paused (or between steps): the window starts now
            self._rate[-1] = (item.wall_time, item.step)
        else:
            self._rate.append((item.wall_time, item.step))

    def restart_rate(self) -> None:
        """Forget the rate's window (training resumes after a pause); the last rate is kept to show meanwhile,
        if it was measured over a run of steps (single steps with n, one per key press, are not a rate)."""
        rate = self.steps_per_second()
        if rate and self._rate[-1][1] - self._rate[0][1] >= RATE_MIN_STEPS:
            self.last_rate = rate
        self._rate.clear()

    def steps_per_second(self) -> float | None:
        if len(self._rate) < 2:
            return None
        (t0, s0), (t1, s1) = self._rate[0], self._rate[-1]
        return (s1 - s0) / (t1 - t0) if t1 > t0 and s1 > s0 else None

    def position(self) -> tuple[int, int]:
        """(step, episode, 1-based) of the newest environment step the session sent: the episode that step
        belongs to. Before any step, a resumed run's next episode, or its last one if the run is over."""
        if self.frame is not None:
            return self.frame.step, self.frame.episode + 1
        if self.snapshot is not None:
            return self.snapshot.step, self.snapshot.episode + 1
        if self.meta is None:
            return 0, 1
        over = self.meta.step >= self.meta.config.total_steps and self.meta.episode > 0
        return self.meta.step, self.meta.episode + (0 if over else 1)

    @property
    def final_eval(self) -> tuple[int, float, float] | None:
        """The evaluation at the end of the run, once it is done."""
        if self.finished is None or self.finished.reason != "done" or not self.evals:
            return None
        return self.evals[-1]


STATE_STYLES = {"running": "bold green", "paused": "bold yellow", "stepping": "bold cyan", "done": "bold blue",
                "error": "bold red", "warm-up": "bold green"}


def shorten(path: str, room: int) -> str:
    """A run folder in ``room`` characters: its own name, cut in the middle if it must be (``…/dnper-Pen…1404``)."""
    if len(path) <= room:
        return path
    name = path.rstrip("/").split("/")[-1]
    shown = "…/" + name
    if len(shown) <= room:
        return shown
    if room < 9:
        return ""
    keep = room - 3
    return "…/" + name[: keep - keep // 2 - 1] + "…" + name[-(keep // 2):]


def run_label(meta: Started) -> str:
    """The algorithm as it runs: its name, and each of its pieces that a setting changed
    (``dnper, uniform replay``; ``ddpg, rank replay, priority td``)."""
    from dnper_edu.algorithms import ALGORITHMS

    own, spec = ALGORITHMS.get(meta.config.algo), meta.spec
    if own is None:
        return meta.config.algo
    parts = [meta.config.algo]
    if spec.replay != own.replay:
        parts.append(f"{spec.replay} replay")
    if spec.priority != own.priority and spec.priority is not None:
        parts.append(f"priority {spec.priority}")
    if spec.actor_objective != own.actor_objective:
        parts.append(f"actor on {spec.actor_objective}")
    if spec.policy_delay != own.policy_delay:
        parts.append(f"policy delay {spec.policy_delay}")
    return ", ".join(parts)


def _first_line(m: Model, state: str, queued: int, width: int) -> list[tuple[str, str]]:
    """Line 1 as (text, style) pieces, in the longest of its forms that fits ``width``: what runs, its state,
    where it is. The state and the step come first to stay; the environment's name is cut last."""
    cfg = m.meta.config
    step, episode = m.position()
    shown = (state.upper(), STATE_STYLES.get(state, "bold magenta"))
    label, env, total = (m.label or run_label(m.meta), "bold"), cfg.env_id, f"{cfg.total_steps:,}"
    more, fewer = (f" +{queued} queued" if queued else "", "cyan"), (f" +{queued}" if queued else "", "cyan")
    forms = [
        [label, (f" {env} seed {cfg.seed} ", ""), shown, more, (f" step {step:,}/{total} episode {episode}", "")],
        [label, (f" {env} s{cfg.seed} ", ""), shown, fewer, (f" step {step:,}/{total} ep {episode}", "")],
        [shown, fewer, (f" step {step:,}/{total} ep {episode} ", ""), label, (f" {env} s{cfg.seed}", "")],
    ]
    for form in forms:
        if sum(len(t) for t, _ in form) <= width:
            return form
    return forms[-1]  # (cut at the end by the header's ellipsis: the environment's name goes first)


def status_text(m: Model, state: str, width: int, queued: int = 0) -> Text:
    """The two header lines: what runs and where it is; how it does, how fast, and where it is kept."""
    text = Text(no_wrap=True, overflow="ellipsis")
    if m.meta is None:
        if state == "stopping":
            text.append("leaving: training had not started, there is nothing to save yet ...", style="bold")
            return text
        text.append(f"{m.progress} ...", style="bold")
        text.append("\n(the keys that act on training appear once it is built)", style="dim")
        if m.failed:
            text.append(f"  ERROR: {m.failed}", style="bold red")
        return text
    cfg = m.meta.config
    step, _ = m.position()
    warm = m.snapshot is not None and m.snapshot.updates == 0 and state == "running" and step < cfg.learning_starts
    for piece, style in _first_line(m, "warm-up" if warm else state, queued, width):
        text.append(piece, style=style)
    text.append("\n")
    if m.failed:
        text.append(m.failed, style="red")
        return text
    final = m.final_eval
    if final is not None:
        line2 = f"final eval {final[1]:.0f} ± {final[2]:.0f}  best ep {m.best:.0f}"
    elif warm:
        line2 = f"warm-up: random actions, step {step:,} of {cfg.learning_starts:,}; updates start after it"
    else:
        last_eval = f"  eval {m.evals[-1][1]:.0f}" if m.evals else ""
        last = f"{m.returns[-1][1]:.0f}" if m.returns else "-"
        best = f"{m.best:.0f}" if m.returns else "-"
        rate = m.steps_per_second() if state == "running" else None
        if rate:
            speed = f"{rate:.0f} steps/s ETA {format_eta(max(0, cfg.total_steps - step) / rate)}"
        elif state == "running" and m.last_rate:  # the rate before the pause, until a new one is measured
            speed = f"~{m.last_rate:.0f} steps/s ETA ~{format_eta(max(0, cfg.total_steps - step) / m.last_rate)}"
        else:
            speed = "- steps/s"
        line2 = f"last ep {last} best ep {best}{last_eval}  {speed}"
    text.append(line2)
    if m.meta.run_dir:
        saved = f" (saved {m.saved_step:,})" if m.saved_step is not None else ""
        folder = shorten(m.meta.run_dir, max(0, width - len(line2) - len(saved) - 2))
        if folder:
            text.append(f"  {folder}{saved}", style="dim")
        elif saved and len(line2) + len(saved) <= width:  # no room for the folder: the saved step stays
            text.append(saved, style="dim")
    return text
