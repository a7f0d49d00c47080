r"""When the terminal goes away, the app still ends: the checkpoint written, the process gone, within seconds.

The app's screen is drawn by Textual, which hands every frame to a writer thread through a queue of 30.
When the terminal is gone (its window closed, its pty shut, its output a pipe nobody reads or one
that was closed), that writer blocks or dies, the queue fills, and the main thread blocks for ever on
the next frame: the asyncio event loop, and every handler it would run, never come back. A `Lifeline`
does not depend on that loop:

* SIGHUP and SIGTERM get plain signal handlers (they run in the main thread between two bytecodes, also
  while it waits on that queue) that ask the app to quit the usual way and start the ending below;
* a watch thread starts the ending on its own when Textual's writer thread has died (its output is
  broken), or when the main thread has not drawn for ``stall`` seconds while the writer's queue is full;
* the ending, in that thread: ask training to stop (it writes its checkpoint), wait until the training
  side has ended, give the app ``grace`` seconds to leave the usual way (restoring the terminal, printing
  the resume command), and if it has not, end the process with ``os._exit``.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from typing import Any

HANGUP = getattr(signal, "SIGHUP", None)  # (Windows has none)


class Lifeline:
    """Ends ``app`` and its training ``session`` when the terminal goes away (see the module's text)."""

    def __init__(self, app: Any, session: Any, grace: float = 2.5, stall: float = 10.0,
                 check_every: float = 0.25) -> None:
        self.app, self.session = app, session
        self.grace, self.stall, self.check_every = grace, stall, check_every
        self.status: int | None = None
        self.reason = ""
        self._ending = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="dnper-lifeline", daemon=True)
        self.heartbeat = time.monotonic()
        self.leaving = False  # set by the app when it leaves the usual way

    def install(self) -> None:
        """Take SIGHUP and SIGTERM (from the main thread) and start the watch."""
        for sig in (signal.SIGTERM, HANGUP):
            if sig is not None:
                signal.signal(sig, self._on_signal)
        self._thread.start()

    def beat(self) -> None:
        """The main thread is alive and drawing (called at every refresh)."""
        self.heartbeat = time.monotonic()

    # -- what starts the ending ------------------------------------------------------------------
    def _on_signal(self, signum: int, frame: Any) -> None:
        self.end(128 + int(signum), f"signal {signal.Signals(signum).name}")
        loop = getattr(self.app, "_loop", None)
        with contextlib.suppress(Exception):  # the usual way out, if the event loop still runs
            loop.call_soon_threadsafe(self.app.quit_on_signal, signum)

    def end(self, status: int, reason: str) -> None:
        if not self._ending.is_set():
            self.status, self.reason = status, reason
            self._ending.set()

    def _writer(self) -> Any:
        driver = getattr(self.app, "_driver", None)
        return getattr(driver, "_writer_thread", None)

    def _watch(self) -> None:
        while not self._ending.wait(self.check_every):
            if self.leaving:  # the app is leaving the usual way: its writer stops on purpose
                continue
            writer = self._writer()
            if writer is None:  # (not started yet, or a driver without one: the tests' headless one)
                continue
            queue = getattr(writer, "_queue", None)
            if not writer.is_alive():
                self.end(129, "the terminal's output is broken")
            elif queue is not None and queue.full() and time.monotonic() - self.heartbeat > self.stall:
                self.end(129, "the terminal takes no more output")
        self._finish()

    # -- the ending --------------------------------------------------------------------------------
    def _finish(self) -> None:
        with contextlib.suppress(Exception):
            self.session.stop()  # training stops at its next step and writes its checkpoint
        with contextlib.suppress(Exception):
            self.session.join(timeout=60)
        time.sleep(self.grace)  # the usual way out, if it can: the terminal restored, the resume command shown
        with contextlib.suppress(Exception):
            self.session.terminate()
        os._exit(self.status if self.status is not None else 1)
