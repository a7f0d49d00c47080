"""A scripted session for dnper-tui: the events of a training run whose every number is fixed.

Snapshots of the app must test its layout, not the CPU that trained: numbers from a real run differ
in their last bits from one machine to the next (another instruction set, another library build), and
a drawn plot or a rounded table cell can follow them. Here every number is made from integers by
``+ - * /`` (correctly rounded in IEEE 754, so the same on every machine), and the session plays the
events a run would send (``Started``, episodes, update logs, evaluations, buffer snapshots, a traced
update when ``n`` is pressed, ``Finished`` on ``q``) through the interface of `dnper_tui.session`.
"""

from __future__ import annotations

import queue
from typing import Any

import numpy as np

from dnper_edu.algorithms import ALGORITHMS
from dnper_edu.config import Config
from dnper_edu.training import (
    Checkpointed,
    Control,
    EnvStep,
    EpisodeEnd,
    Evaluation,
    Finished,
    Paused,
    UpdateLog,
    UpdateTrace,
)
from dnper_tui.session import BufferSnapshot, Started

CAPACITY = 10_000
EPISODE = 200  # Pendulum's time limit
LEARNING_STARTS = 400


def lcg(n: int, seed: int) -> np.ndarray:
    """``n`` numbers in [0, 1) from a linear congruential generator: integer arithmetic, then one division."""
    out, x = np.empty(n), seed
    for i in range(n):
        x = (1103515245 * x + 12345) % 2**31
        out[i] = x / 2**31
    return out


def episode_return(k: int) -> float:
    """Episode ``k`` (1-based): from about -1500 up towards -150, with some spread."""
    return -1500.0 + 1350.0 * k / (k + 6.0) + 80.0 * (lcg(k, 7)[-1] - 0.5)


def update_row(update: int, step: int, twin: bool, prioritized: bool) -> dict[str, Any]:
    u = update / 1000.0
    row = {
        "critic_loss": 4.0 + 30.0 * u / (1.0 + u * u), "actor_loss": 8.0 + 40.0 * u,
        "q1_mean": -8.0 - 40.0 * u, "q2_mean": -8.5 - 40.0 * u if twin else None,
        "q_gap": 0.5 + 0.25 * u if twin else None, "beta": 0.5 + step / 10_000.0,
    }
    if prioritized:
        row.update(priority_min=-14.5, priority_mean=-4.25 + u, priority_max=12.0 + u)
    return row


def trace(algo: str, update: int, step: int, batch: int = 64) -> dict[str, Any]:
    """A traced update of ``algo`` whose numbers agree with each other as eq. 8 to 14 say
    (y = min(y1, y2), delta = |y1 - Q1| + |y2 - Q2|, p = delta + r + eps), from fixed inputs."""
    spec = ALGORITHMS[algo]
    twin, ranked = spec.n_critics == 2, spec.replay == "rank"
    r = -16.0 * lcg(batch, 1)
    q1 = -60.0 + 50.0 * lcg(batch, 2)
    q2 = q1 + 4.0 * (lcg(batch, 3) - 0.5)
    q1_next = -55.0 + 50.0 * lcg(batch, 4)
    q2_next = q1_next + 4.0 * (lcg(batch, 5) - 0.5)
    discount = np.full(batch, 0.99)
    y1, y2 = r + discount * q1_next, r + discount * q2_next  # eq. 8 and 9
    size = min(step, CAPACITY)  # what the buffer holds: slots and ranks stay inside it
    indices = (lcg(batch, 6) * size).astype(np.int64)
    indices[5] = indices[4]  # one slot drawn twice, as happens
    y = np.minimum(y1, y2) if twin else y1
    delta = np.abs(y1 - q1) + np.abs(y2 - q2) if twin else np.abs(y1 - q1)
    ranks = np.sort((lcg(batch, 8) * size).astype(np.int64) + 1) if ranked else None
    probabilities = 0.5 / (ranks + 9.0) if ranked else None
    weights = (ranks / size) * 0.75 + 0.25 if ranked else None
    priority = None
    if ranked:
        priority = delta + r + 1e-6 if spec.priority == "dnper" else delta + 1e-6
    shared = twin and spec.target_noise and not spec.independent_target_noise  # td3: one target action
    a1_next = np.clip(2.0 * lcg(batch, 12) - 1.0, -1, 1)[:, None].astype(np.float32)
    a2_next = a1_next.copy() if shared else np.clip(2.0 * lcg(batch, 13) - 1.0, -1, 1)[:, None].astype(np.float32)
    return {
        "update": update, "algo": algo, "beta": 0.5 + step / 10_000.0, "indices": indices, "ranks": ranks,
        "probabilities": probabilities, "uniforms": None if not ranked else (np.arange(batch) + 0.5) / batch,
        "weights": weights, "reward": r.astype(np.float32), "terminated": np.zeros(batch, dtype=np.float32),
        "gamma": 0.99, "discount": discount.astype(np.float32),
        "shared_noise": shared, "a1_next": a1_next, "a2_next": a2_next if twin else None,
        "q1_next": q1_next.astype(np.float32), "q2_next": q2_next.astype(np.float32) if twin else None,
        "y1": y1.astype(np.float32), "y2": y2.astype(np.float32) if twin else None, "y": y.astype(np.float32),
        "q1": q1.astype(np.float32), "q2": q2.astype(np.float32) if twin else None,
        "delta": delta.astype(np.float32), "priority": priority,
        "critic_loss": 12.5, "actor_loss": 31.25 if update % spec.policy_delay == 0 else None,
    }


class ScriptedSession:
    """The interface of `dnper_tui.session.ThreadSession`, playing a fixed run of ``steps`` steps of ``algo``
    on Pendulum-v1 and then pausing (``paused``) or running on one step per poll."""

    backend = "scripted"

    def __init__(self, algo: str = "dnper", steps: int = 1400, total_steps: int = 5000, paused: bool = True,
                 run_dir: str | None = None, log_every: int = 25, eval_every: int = 700) -> None:
        self.algo, self.spec = algo, ALGORITHMS[algo]
        self.step_count, self.total_steps, self.run_dir = steps, total_steps, run_dir
        self.log_every, self.eval_every = log_every, eval_every
        self.control = Control(paused=paused)
        self.events: queue.Queue = queue.Queue()
        self.updates = max(0, steps - LEARNING_STARTS + 1)
        self.started = self._alive = False

    # -- what a run sends ------------------------------------------------------------------
    def _history(self) -> None:
        spec, put = self.spec, self.events.put
        put(Started(Config(algo=self.algo, total_steps=self.total_steps, log_every=self.log_every,
                           eval_every=self.eval_every, learning_starts=LEARNING_STARTS), spec, 0, 0, self.run_dir, ()))
        for step in range(1, self.step_count + 1):
            if step % EPISODE == 0:
                put(EpisodeEnd(step, step // EPISODE, episode_return(step // EPISODE), EPISODE, step / 500.0))
            update = step - LEARNING_STARTS + 1
            if update > 0 and update % self.log_every == 0:
                put(UpdateLog(step, update, update_row(update, step, spec.n_critics == 2, spec.replay == "rank")))
            if self.eval_every and step % self.eval_every == 0:
                put(Evaluation(step, step // EPISODE, episode_return(step // EPISODE + 3), 40.0, (0.0,)))
        self._frame()
        put(self.snapshot())
        if self.control.paused:
            put(Paused(self.step_count, self.updates))

    def _frame(self) -> None:
        angle = self.step_count % 7 / 7.0 - 0.5  # a fixed pose of the pendulum
        obs = np.array([1.0 - angle * angle / 2, angle, 0.5], dtype=np.float32)
        self.events.put(EnvStep(self.step_count, (self.step_count - 1) // EPISODE, obs, np.array([0.75], np.float32),
                                -1.5))

    def snapshot(self) -> BufferSnapshot:
        ranked, size = self.spec.replay == "rank", min(self.step_count, CAPACITY)
        last = trace(self.algo, self.updates, self.step_count)
        priorities = None
        if ranked:
            priorities = 30.0 * lcg(size, 9) - 14.0 - 10.0 * lcg(size, 10) * lcg(size, 11)
        return BufferSnapshot(self.step_count, self.step_count // EPISODE, self.updates, self.step_count / 500.0,
                              size, CAPACITY, size % CAPACITY, 0.5 + self.step_count / 10_000.0, priorities,
                              last["indices"], last["weights"], last["ranks"])

    # -- the session interface -------------------------------------------------------------
    def start(self) -> None:
        self.started = self._alive = True
        self._history()

    def poll(self) -> list[Any]:
        if self._alive and self.control.state == "running":  # one more step per refresh while running
            self.step_count += 1
            self.updates += 1
            self._frame()
            self.events.put(self.snapshot())
        items = []
        while True:
            try:
                items.append(self.events.get_nowait())
            except queue.Empty:
                return items

    def pause(self) -> None:
        self.control.pause()
        self.events.put(Paused(self.step_count, self.updates))

    def resume(self) -> None:
        self.control.resume()

    def step(self) -> None:
        self.control.step()
        if self.control.state == "stepping":
            self.step_count += 1
            self.updates += 1
            self._frame()
            self.events.put(UpdateTrace(self.step_count, trace(self.algo, self.updates, self.step_count)))
            self.events.put(self.snapshot())
            self.events.put(Paused(self.step_count, self.updates))

    def checkpoint(self) -> None:
        if self.run_dir:
            self.events.put(Checkpointed(self.step_count, f"{self.run_dir}/checkpoint.pt"))

    def stop(self) -> None:
        self.control.stop()
        if self._alive:
            self._alive = False
            self.events.put(Finished(self.step_count, "stopped", self.step_count / 500.0))

    def join(self, timeout: float | None = None) -> bool:
        return not self._alive

    def terminate(self) -> None:
        self._alive = False

    def abandon(self) -> None:
        self.abandoned, self._alive = True, False

    def last_log_line(self) -> str:
        return ""

    @property
    def alive(self) -> bool:
        return self._alive

    exitcode = None
