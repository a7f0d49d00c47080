r"""The agent on screen: a braille drawing of the current episode, from the observation alone.

Each character cell holds a 2 x 4 grid of braille dots (U+2800 to U+28FF), so a panel of
``w x h`` characters is a ``2w x 4h`` dot canvas. Three environments are drawn from what the agent
observes (nothing is read from the environment object):

* Pendulum-v1, observation $(\cos\theta, \sin\theta, \dot\theta)$, action the torque: the rod from
  the pivot at angle $\theta$ ($\theta = 0$ is upright) and an arc for the torque;
* MountainCarContinuous-v0, $(x, \dot x)$: the hill $y = \sin 3x$, the flag at $x = 0.45$, the car;
* LunarLanderContinuous-v3, $(x, y, \dot x, \dot y, \varphi, \dot\varphi, \ldots)$: the ground, the
  pad between the flags at $x = \pm 0.2$, the lander tilted by $\varphi$, its two engines' throttle.

Where a drawing does not fit (or for other environments), `describe` gives one line of numbers.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence

import numpy as np
from rich.text import Text
from textual.widgets import Static

# dot (column, row) -> bit of the braille character
_BITS = {(0, 0): 0x01, (0, 1): 0x02, (0, 2): 0x04, (1, 0): 0x08, (1, 1): 0x10, (1, 2): 0x20, (0, 3): 0x40,
         (1, 3): 0x80}


class BrailleCanvas:
    """A canvas of ``width x height`` characters, drawn in dot coordinates ``(0..2w, 0..4h)``."""

    def __init__(self, width: int, height: int) -> None:
        self.width, self.height = width, height
        self.cells = np.zeros((height, width), dtype=np.int32)

    @property
    def dots(self) -> tuple[int, int]:
        return 2 * self.width, 4 * self.height

    def dot(self, x: float, y: float) -> None:
        """Set the dot at (x, y), y downwards; outside the canvas is ignored."""
        xi, yi = round(x), round(y)
        if 0 <= xi < 2 * self.width and 0 <= yi < 4 * self.height:
            self.cells[yi // 4, xi // 2] |= _BITS[(xi % 2, yi % 4)]

    def line(self, x0: float, y0: float, x1: float, y1: float) -> None:
        steps = int(max(abs(x1 - x0), abs(y1 - y0))) + 1
        for t in np.linspace(0.0, 1.0, steps + 1):
            self.dot(x0 + t * (x1 - x0), y0 + t * (y1 - y0))

    def polyline(self, points: Sequence[tuple[float, float]]) -> None:
        for (x0, y0), (x1, y1) in itertools.pairwise(points):
            self.line(x0, y0, x1, y1)

    def rows(self) -> list[str]:
        return ["".join(chr(0x2800 + int(c)) for c in row) for row in self.cells]


def describe(env_id: str, obs: np.ndarray, action: np.ndarray) -> list[str]:
    """What the agent sees and does, in the environment's own terms: a few short parts, which a panel joins
    into one line where it has room and wraps between parts where it has not."""
    a = " ".join(f"{x:+.2f}" for x in np.atleast_1d(action))
    if env_id.startswith("Pendulum"):
        theta = math.degrees(math.atan2(obs[1], obs[0]))
        return [f"angle {theta:+4.0f} deg (0 = upright)", f"speed {obs[2]:+.1f} rad/s", f"torque {a}"]
    if env_id.startswith("MountainCar"):
        return [f"position {obs[0]:+.2f} (goal 0.45)", f"velocity {obs[1]:+.3f}", f"force {a}"]
    if env_id.startswith("LunarLander"):
        return [f"x {obs[0]:+.2f} y {obs[1]:+.2f}", f"tilt {math.degrees(obs[4]):+.0f} deg",
                f"legs {int(obs[6])}{int(obs[7])}", f"engines {a}"]
    return ["obs " + " ".join(f"{x:+.2f}" for x in obs[:6]), f"action {a}"]


def wrap_parts(head: str, parts: list[str], width: int) -> list[str]:
    """``head`` and the parts, joined with ", " into lines of at most ``width`` where they fit (a part longer
    than a line gets a line of its own)."""
    lines, line = [], head
    for part in parts:
        sep = "" if line in ("", head) else ", "
        if line and len(line) + len(sep) + len(part) > width:
            lines.append(line.rstrip() + ("," if sep else ""))
            line, sep = "", ""
        line += sep + part
    return [*lines, line]


def draw(env_id: str, obs: np.ndarray, action: np.ndarray, width: int, height: int) -> list[str] | None:
    """The drawing as ``height`` lines of braille, or ``None`` for an environment it cannot draw."""
    canvas = BrailleCanvas(width, height)
    w, h = canvas.dots
    if env_id.startswith("Pendulum"):
        _pendulum(canvas, w, h, obs, float(np.atleast_1d(action)[0]))
    elif env_id.startswith("MountainCar"):
        _mountain_car(canvas, w, h, obs)
    elif env_id.startswith("LunarLander"):
        _lander(canvas, w, h, obs, np.atleast_1d(action))
    else:
        return None
    return canvas.rows()


def _pendulum(canvas: BrailleCanvas, w: int, h: int, obs: np.ndarray, torque: float) -> None:
    # braille dots are about twice as tall as wide: x spans are doubled to keep the rod's length
    cx, cy = w / 2, h / 2
    r = min(h / 2 - 2, w / 4 - 2)
    theta = math.atan2(obs[1], obs[0])  # 0 upright, counter-clockwise positive
    tip = (cx - 2 * r * math.sin(theta), cy - r * math.cos(theta))
    canvas.line(cx, cy, *tip)
    for k in range(12):  # the bob
        a = 2 * math.pi * k / 12
        canvas.dot(tip[0] + 2 * math.cos(a), tip[1] + math.sin(a))
    span = abs(torque) / 2.0 * math.pi * 0.8  # the torque as an arc around the pivot, up to 0.8 pi
    for k in range(int(span * 12) + 1):
        a = -math.pi / 2 + math.copysign(k / 12, torque)
        canvas.dot(cx + 0.6 * r * math.cos(a) * 2, cy + 0.6 * r * math.sin(a))
    canvas.dot(cx, cy)


def _mountain_car(canvas: BrailleCanvas, w: int, h: int, obs: np.ndarray) -> None:
    lo, hi = -1.2, 0.6

    def to_dot(x: float, y: float) -> tuple[float, float]:
        return (x - lo) / (hi - lo) * (w - 1), (1 - (y + 1.1) / 2.2) * (h - 1)

    xs = np.linspace(lo, hi, w)
    canvas.polyline([to_dot(x, math.sin(3 * x)) for x in xs])
    fx, fy = to_dot(0.45, math.sin(3 * 0.45))
    canvas.line(fx, fy, fx, fy - 6)  # the flag
    canvas.line(fx, fy - 6, fx + 3, fy - 5)
    x = float(obs[0])
    px, py = to_dot(x, math.sin(3 * x))
    for dx in (-2, -1, 0, 1, 2):
        for dy in (1, 2):
            canvas.dot(px + dx, py - dy)


def _lander(canvas: BrailleCanvas, w: int, h: int, obs: np.ndarray, action: np.ndarray) -> None:
    def to_dot(x: float, y: float) -> tuple[float, float]:
        return (x + 1.1) / 2.2 * (w - 1), (1 - (y + 0.1) / 1.7) * (h - 1)

    ground = to_dot(0, 0)[1]
    canvas.line(0, ground, w - 1, ground)
    for fx in (-0.2, 0.2):
        x0, _ = to_dot(fx, 0)
        canvas.line(x0, ground, x0, ground - 5)
    x, y, phi = float(obs[0]), float(obs[1]), float(obs[4])
    cx, cy = to_dot(x, y)
    body = [(-3, 2), (3, 2), (2, -2), (-2, -2), (-3, 2)]  # a trapezoid, legs below
    c, s = math.cos(phi), math.sin(phi)
    points = [(cx + 2 * (px * c - py * s) / 2, cy - (px * s + py * c) / 2) for px, py in body]
    canvas.polyline(points)
    main = float(action[0]) if action.size else 0.0
    if main > 0:  # the main engine's flame, as long as the throttle
        for k in range(1, int(2 + 4 * main)):
            canvas.dot(cx + 2 * s * k / 2, cy + c * (2 + k) / 1.5)


class AgentView(Static):
    """The current episode, drawn live (or one line of numbers where the drawing does not fit)."""

    _frame: tuple | None = None

    def show(self, env_id: str, obs: np.ndarray, action: np.ndarray, step: int, episode: int) -> None:
        """The agent at ``step`` of ``episode`` (the episode in progress, 1-based, as the header says)."""
        self._frame = (env_id, obs, action, step, episode)
        self._render_frame()

    def on_resize(self) -> None:
        self._render_frame()

    ended = False  # the run is over (resumed finished): no frame will come

    def _render_frame(self) -> None:
        if self._frame is None:
            self.update("the run is over: no agent to draw (resume it with --total-steps N to train on)"
                        if self.ended else "the agent appears here once training runs")
            return
        env_id, obs, action, step, episode = self._frame
        width, height = max(0, self.size.width), max(0, self.size.height - 1)
        text = Text(no_wrap=True, overflow="ellipsis")
        head = f"episode {episode}, step {step:,}: "
        lines = wrap_parts(head, describe(env_id, obs, action), max(16, width))
        bold = len(head) if lines[0].startswith(head) else len(lines[0])
        text.append(lines[0][:bold], style="bold")
        text.append("\n".join([lines[0][bold:], *lines[1:]]))
        height -= len(lines) - 1  # the drawing below gets the rest
        rows = draw(env_id, obs, action, width, height) if width >= 16 and height >= 4 else None
        if rows is not None:
            for row in rows:
                text.append("\n" + row, style="cyan")
        self.update(text)
