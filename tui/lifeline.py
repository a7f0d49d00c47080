r"""When the terminal goes away, the app still ends: the checkpoint written, the process gone, within seconds.

The app's screen is drawn by Textual, which hands every frame to a writer thread through a queue of 30.
When the terminal is gone (its window closed, its pty shut, its output a pipe nobody reads or one
that was closed), that writer blocks or dies, the queue fills, and the main thread blocks for ever on
the next frame: the asyncio event loop, and every handler it would run, never come back. A `Lifeline`
does not depend on that loop:

* SIGHUP and SIGTERM are taken by a thread of the lifeline's own, with ``sigwait``: the command blocks
  them (`hold_signals`) before any other thread starts, so every thread inherits the block and the kernel
  delivers them to none (a plain Python handler runs only in the main thread, and only when the signal
  reaches that thread: delivered to Textual's writer thread, it waited for a main thread stuck on the
  queue). That thread asks the app to quit the usual way and starts the ending below. Where there is no
  ``pthread_sigmask`` (Windows) plain handlers are used;
* a watch thread starts the ending on its own when Textual's writer thread has died (its output is
  broken), or when the main thread has not drawn for ``stall`` seconds while the writer's queue is full;
* the ending, in that thread: ask training to stop (it writes its checkpoint), wait until the training
  side has ended (reading what it still sends, which no one else may be reading), give the app
  ``grace`` seconds to leave the usual way (restoring the terminal, printing the resume command), and
  if it has not, end the process with ``os._exit``.
"""

from __future__ import annotations

import contextlib
import os
import signal
import threading
import time
from typing import Any

HANGUP = getattr(signal, "SIGHUP", None)  # (Windows has none)


def _signals() -> tuple[int, ...]:
    return tuple(sig for sig in (signal.SIGTERM, HANGUP) if sig is not None)


def hold_signals() -> bool:
    """Block SIGTERM and SIGHUP in the calling thread, and so in every thread it starts later (call it in
    the main thread before any other thread exists). False, and nothing blocked, without
    ``pthread_sigmask`` or when another thread already runs. A child process inherits the block: it
    calls `release_signals`."""
    if not hasattr(signal, "pthread_sigmask") or _other_threads():
        return False  # (a thread already running would not inherit the block: plain handlers then)
    signal.pthread_sigmask(signal.SIG_BLOCK, _signals())
    return True


def _other_threads() -> bool:
    """Whether this process already runs another thread (C ones included, as NumPy's BLAS pool, where the
    system lists them)."""
    try:
        return len(os.listdir("/proc/self/task")) > 1
    except OSError:
        return threading.active_count() > 1


def hold_signals_again() -> None:
    """Block them again in this thread after something unblocked them (multiprocessing's resource tracker
    does, in the thread that starts it), before that thread starts others."""
    signal.pthread_sigmask(signal.SIG_BLOCK, _signals())


_TERMINAL: tuple[int, list] | None = None  # (fd, termios attributes) before `hide_typing`


def hide_typing() -> None:
    """Stop the terminal echoing keys while the app starts (imports, the environment): a key typed before the
    first frame would land on the shell's screen. Textual reads the keys once it runs; `restore_typing`
    gives the terminal back as it was."""
    global _TERMINAL
    try:
        import termios
    except ImportError:  # (Windows)
        return
    fd = 0
    try:
        if not os.isatty(fd):  # (no terminal: nothing to hide)
            return
        attrs = termios.tcgetattr(fd)
        quiet = list(attrs)
        quiet[3] &= ~termios.ECHO  # (lflag: no echo; lines are still gathered until Textual takes the keys)
        termios.tcsetattr(fd, termios.TCSANOW, quiet)
        _TERMINAL = (fd, attrs)
    except (OSError, termios.error):
        return


def restore_typing() -> None:
    """The terminal's settings from before `hide_typing` (echo back on)."""
    global _TERMINAL
    if _TERMINAL is not None:
        import termios

        with contextlib.suppress(OSError, termios.error):
            termios.tcsetattr(_TERMINAL[0], termios.TCSANOW, _TERMINAL[1])  # (NOW: DRAIN waits on a stalled terminal)
        _TERMINAL = None


def release_signals() -> None:
    """Undo `hold_signals` in this thread (a training child process, which inherited the block)."""
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, _signals())


class Lifeline:
    """Ends ``app`` and its training ``session`` when the terminal goes away (see the module's text)."""

    def __init__(self, app: Any, session: Any, grace: float = 2.5, stall: float = 10.0,
                 check_every: float = 0.25, held: bool = False) -> None:
        self.app, self.session, self.held = app, session, held
        self.grace, self.stall, self.check_every = grace, stall, check_every
        self.status: int | None = None
        self.reason = ""
        self._ending = threading.Event()
        self._thread = threading.Thread(target=self._watch, name="dnper-lifeline", daemon=True)
        self.heartbeat = time.monotonic()
        self.leaving = False  # set by the app when it leaves the usual way

    def install(self) -> None:
        """Take SIGHUP and SIGTERM (plain handlers, and a thread with ``sigwait`` if `hold_signals` blocked
        them) and start the watch."""
        for sig in _signals():  # (also with the thread: a thread that missed the block still cannot kill us)
            signal.signal(sig, self._on_signal)
        if self.held:
            threading.Thread(target=self._take_signals, name="dnper-signals", daemon=True).start()
        self._thread.start()

    def _take_signals(self) -> None:
        while True:
            self._on_signal(signal.sigwait(_signals()), None)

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
        deadline = time.monotonic() + 60.0
        while time.monotonic() < deadline:
            # the training side hands its last events over before it ends; with the main thread stuck,
            # nobody else reads them, their pipe fills and the child would wait on it for ever: read them here
            with contextlib.suppress(Exception):
                self.session.drain()
            try:
                if self.session.join(timeout=0.1):
                    break
            except Exception:
                break
        time.sleep(self.grace)  # the usual way out, if it can: the terminal restored, the resume command shown
        with contextlib.suppress(Exception):
            self.session.terminate()
        restore_typing()
        os._exit(self.status if self.status is not None else 1)
