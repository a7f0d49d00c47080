r"""The control channel of a training loop: pause, resume, one update at a time, checkpoint, stop.

A UI (the terminal app, the notebook stepper, the CLI's signal handler) holds a `Control` and calls
its methods from its own thread; the loop (`dnper_edu.training.Trainer`) asks it before every
environment step whether to go on (`Control.gate`).
"""

from __future__ import annotations

import threading


class Control:
    """Thread-safe pause / resume / step-one-update / stop, for a UI driving the loop."""

    def __init__(self, paused: bool = False) -> None:
        self._cond = threading.Condition()
        self.state = "paused" if paused else "running"  # running | paused | stepping
        self.stop_requested = False
        self.checkpoint_requested = False

    @property
    def paused(self) -> bool:
        return self.state == "paused"

    def pause(self) -> None:
        with self._cond:
            if self.state == "running":
                self.state = "paused"

    def resume(self) -> None:
        with self._cond:
            self.state = "running"
            self._cond.notify_all()

    def step(self) -> None:
        """When paused, let the loop run until exactly one more update has happened."""
        with self._cond:
            if self.state == "paused":
                self.state = "stepping"
                self._cond.notify_all()

    def stop(self) -> None:
        with self._cond:
            self.stop_requested = True
            self._cond.notify_all()

    def request_checkpoint(self) -> None:
        """Ask the loop to write a checkpoint at its next safe point (also while paused)."""
        with self._cond:
            self.checkpoint_requested = True
            self._cond.notify_all()

    def take_checkpoint_request(self) -> bool:
        with self._cond:
            requested, self.checkpoint_requested = self.checkpoint_requested, False
            return requested

    def gate(self) -> bool:
        """Called by the loop before every env step: wait while paused; False once stop was asked."""
        with self._cond:
            while self.state == "paused" and not self.stop_requested and not self.checkpoint_requested:
                self._cond.wait(timeout=0.1)
            return not self.stop_requested

    def update_done(self) -> None:
        with self._cond:
            if self.state == "stepping":
                self.state = "paused"
