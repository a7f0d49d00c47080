r"""Helpers the chapters share: quick mode, Chapter 2's measurement of overestimation, the agent on
screen.

Quick mode (``DNPER_EDU_QUICK=1``, set by the test suite) keeps every cell of a chapter but shrinks
its budgets: `budget` returns the quick value then. `episode_frames` and `animation_html` turn an
episode into an animation embedded in the notebook (it plays offline, also on the docs site).
"""

from __future__ import annotations

import os
from typing import Any

import numpy as np

from ..algorithms import Agent

QUICK = os.environ.get("DNPER_EDU_QUICK", "") not in ("", "0")


def budget(full: int, quick: int) -> int:
    """``full`` normally, ``quick`` in quick mode."""
    return quick if QUICK else full


def pendulum_true_q(agent: Agent, obs: np.ndarray, actions: np.ndarray, gamma: float,
                    horizon: int = 400) -> np.ndarray:
    r"""Monte-Carlo estimate of $Q^\mu(s, a)$ on Pendulum-v1 for each state-action pair.

    From each state (rebuilt from the observation $(\cos\theta, \sin\theta, \dot\theta)$),
    take action $a$, then follow the deterministic actor $\mu$ for ``horizon`` steps
    without the 200-step time limit (the critic bootstraps through it, so the true value does too),
    and sum $\gamma^k r_k$. With $\gamma = 0.99$ and 400 steps the neglected tail is
    $\gamma^{400} \approx 2\%$ of the return's scale.
    """
    from gymnasium.envs.classic_control.pendulum import PendulumEnv

    env = PendulumEnv()
    env.reset(seed=0)
    values = np.zeros(len(obs))
    for i, (o, a) in enumerate(zip(obs, actions, strict=True)):
        env.state = np.array([np.arctan2(o[1], o[0]), o[2]], dtype=np.float64)
        total, discount, action = 0.0, 1.0, np.asarray(a, dtype=np.float32)
        for _ in range(horizon):
            next_obs, reward, _, _, _ = env.step(action)
            total += discount * float(reward)
            discount *= gamma
            action = agent.act(next_obs)
        values[i] = total
    return values


def episode_frames(env_id: str, policy: Any, steps: int | None = None, every: int = 2, seed: int = 0,
                   scale: int = 2, max_frames: int | None = None) -> tuple[list[np.ndarray], float]:
    """Rendered frames of one episode of ``policy(obs) -> action`` (every ``every``-th step, each
    ``scale`` times smaller) and the return over those steps. Rendering needs no screen.

    ``steps`` caps the episode (default: until it ends). With ``max_frames``, ``every`` is chosen so
    that at most that many frames remain (one pass without rendering measures the episode's length,
    so ``policy`` must be deterministic).
    """
    import math
    import os

    import gymnasium as gym

    os.environ.setdefault("SDL_VIDEODRIVER", "dummy")  # rgb_array needs no display (and SDL says so otherwise)
    limit = steps if steps is not None else 10**9
    if max_frames is not None:
        env = gym.make(env_id)
        obs, _ = env.reset(seed=seed)
        length = 0
        while length < limit:
            obs, _, terminated, truncated, _ = env.step(policy(obs))
            length += 1
            if terminated or truncated:
                break
        env.close()
        every = max(1, math.ceil(length / max_frames))
    env = gym.make(env_id, render_mode="rgb_array")
    obs, _ = env.reset(seed=seed)
    frames, total, t = [], 0.0, 0
    while t < limit:
        if t % every == 0:
            frames.append(env.render()[::scale, ::scale])
        obs, reward, terminated, truncated, _ = env.step(policy(obs))
        total += float(reward)
        t += 1
        if terminated or truncated:
            frames.append(env.render()[::scale, ::scale])  # how it ended
            break
    env.close()
    return frames, total


def animation_html(frames: list[np.ndarray], title: str = "", fps: int = 12, size: float = 2.6) -> Any:
    """The frames as an animation to play in the notebook (JavaScript, works offline)."""
    import matplotlib.pyplot as plt
    from IPython.display import HTML
    from matplotlib import animation

    height, width = frames[0].shape[:2]
    fig, ax = plt.subplots(figsize=(size * width / height, size), dpi=100)  # ``size``: the height, inches
    ax.axis("off")
    ax.set_title(title, fontsize=9)
    image = ax.imshow(frames[0])
    anim = animation.FuncAnimation(fig, lambda i: image.set_data(frames[i]), frames=len(frames),
                                   interval=1000 / fps)
    plt.close(fig)  # the animation only, not a static copy of its first frame
    return HTML(offline_jshtml(anim.to_jshtml()))


#: matplotlib's player buttons as characters (its HTML draws them with Font Awesome, from a CDN); shapes
#: every font has, not the Media Controls block (boxes in Debian's Chromium)
_PLAYER_ICONS = {"fa-minus": "\u2212", "fa-fast-backward": "|\u25c0\u25c0", "fa-step-backward": "\u25c0|",
                 "fa-play": "\u25b6", "fa-pause": "||", "fa-step-forward": "|\u25b6",
                 "fa-fast-forward": "\u25b6\u25b6|", "fa-plus": "+"}


def offline_jshtml(html: str) -> str:
    """matplotlib's JavaScript animation without the Font Awesome stylesheet it loads from a CDN (the
    notebook and the site must work offline): each button's icon becomes a plain character."""
    import re

    html = re.sub(r"<link[^>]*font-awesome[^>]*>", "", html)
    html = html.replace('<i class="fa fa-play fa-flip-horizontal"></i>', "\u25c0")  # play backwards
    html = re.sub(r'<i class="fa (fa-[a-z-]+)"></i>', lambda m: _PLAYER_ICONS.get(m.group(1), "?"), html)
    if "http://" in html or "https://" in html:
        raise RuntimeError("animation_html: matplotlib's player refers to another host; update offline_jshtml")
    return html


def markdown_table(header: list[str], rows: list[list[Any]], align: str = "") -> Any:
    """A table the notebook renders as a table (and the site as HTML), not printed text.

    ``align`` has one letter per column, ``l`` or ``r`` (default: the first column left, the rest right).
    """
    from IPython.display import Markdown

    align = align or "l" + "r" * (len(header) - 1)
    if len(align) != len(header) or any(len(row) != len(header) for row in rows):
        raise ValueError(f"markdown_table: {len(header)} columns in the header, align {align!r}, "
                         f"rows of {sorted({len(row) for row in rows})} cells")
    rule = ["---:" if a == "r" else "---" for a in align]
    lines = ["| " + " | ".join(header) + " |", "| " + " | ".join(rule) + " |"]
    lines += ["| " + " | ".join(str(cell) for cell in row) + " |" for row in rows]
    return Markdown("\n".join(lines))
