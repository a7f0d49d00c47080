"""dnper-tui in a real terminal: tmux starts it, we read the screen, leave it every way a user can,
and check that the run was kept and that the printed resume command works."""

import contextlib
import os
import re
import shutil
import signal
import subprocess
import sys
import time
import uuid
from pathlib import Path

import pytest

from dnper_edu.runs import load_checkpoint

pytestmark = pytest.mark.skipif(shutil.which("tmux") is None and not os.environ.get("CI"),
                                reason="needs tmux (.ci/run installs it)")
TUI = f"{sys.executable} -m dnper_tui.cli"
TINY = "--total-steps 100000 --hidden-sizes 32,32 --learning-starts 300"


class Terminal:
    """One tmux session running one command; ``screen()`` is what a user sees."""

    def __init__(self, tmp_path, command: str, size=(100, 30)) -> None:
        self.socket = f"dnper-{uuid.uuid4().hex[:8]}"
        self.status = tmp_path / f"status-{self.socket}"
        # (Textual draws on stderr: no redirection); the pane stays open so that its last words can be read
        wrapped = f"{command}; echo $? > {self.status}; sleep 120"
        self.tmux("new-session", "-d", "-s", "t", "-x", str(size[0]), "-y", str(size[1]), wrapped)

    def tmux(self, *args):
        return subprocess.run(["tmux", "-L", self.socket, *args], capture_output=True, text=True, check=False)

    def screen(self) -> str:
        return self.tmux("capture-pane", "-t", "t", "-p", "-J").stdout  # -J: wrapped lines joined

    def keys(self, *keys: str) -> None:
        self.tmux("send-keys", "-t", "t", *keys)

    def pid(self) -> int:
        """The app's process (the pane runs a shell, which runs the app)."""
        shell = int(self.tmux("display-message", "-p", "-t", "t", "#{pane_pid}").stdout.strip())
        children = subprocess.run(["pgrep", "-P", str(shell)], capture_output=True, text=True).stdout.split()
        return int(children[0])

    def wait_for(self, pattern: str, timeout: float = 90.0) -> str:
        deadline, screen = time.time() + timeout, ""
        while time.time() < deadline:
            screen = self.screen()
            if re.search(pattern, screen):
                return screen
            time.sleep(0.2)
        raise AssertionError(f"timed out waiting for {pattern!r}; the screen:\n{screen}")

    def exit_status(self, timeout: float = 60.0) -> int:
        deadline = time.time() + timeout
        while time.time() < deadline:
            if self.status.exists() and self.status.read_text().strip():
                return int(self.status.read_text())
            time.sleep(0.1)
        raise AssertionError(f"the app did not exit; the screen:\n{self.screen()}")

    def close(self) -> None:
        self.tmux("kill-server")


def wait_running(term, past: int = 500) -> None:
    deadline = time.time() + 120
    while time.time() < deadline:
        screen = term.screen()
        match = re.search(r"step ([\d,]+)/100,000", screen)
        if "RUNNING" in screen and match and int(match.group(1).replace(",", "")) > past:
            return
        time.sleep(0.25)
    raise AssertionError(f"dnper-tui did not show a running training:\n{term.screen()}")


@pytest.mark.parametrize(("how", "expected"), [("q", 0), ("C-q", 0), ("C-c", 130), ("SIGTERM", 143)])
def test_every_way_out_keeps_the_run(tmp_path, how, expected):
    run = tmp_path / "run"
    term = Terminal(tmp_path, f"{TUI} --out {run} {TINY}")
    try:
        wait_running(term)
        assert "dnper Pendulum-v1" in term.screen()
        started = time.time()
        if how == "SIGTERM":
            os.kill(term.pid(), signal.SIGTERM)
        else:
            term.keys(how)
        assert term.exit_status() == expected
        assert time.time() - started < 5.0  # (measured under a second on an idle machine)
        state = load_checkpoint(run / "checkpoint.pt")
        assert state["counters"]["step"] > 500
        screen = term.screen()
        assert f"dnper-tui --resume {run}" in screen  # the terminal is back, with the way to go on
        resumed = subprocess.run([sys.executable, "-m", "dnper_edu.cli", "train", "--resume", str(run),
                                  "--total-steps", str(state["counters"]["step"] + 300), "--quiet"],
                                 capture_output=True, text=True, timeout=300)
        assert resumed.returncode == 0, resumed.stderr
    finally:
        term.close()


def test_keys_typed_before_the_first_frame_are_not_echoed_on_the_shell(tmp_path):
    run = tmp_path / "run"
    term = Terminal(tmp_path, f"{TUI} --out {run} {TINY}")
    try:
        deadline = time.time() + 30
        while time.time() < deadline:  # the app's process has started (before it, the shell owns the keys)
            with contextlib.suppress(IndexError, ValueError):
                term.pid()
                break
            time.sleep(0.05)
        time.sleep(0.5)
        term.keys("x", "y", "z")  # while the app imports torch and builds the trainer: no frame drawn yet
        time.sleep(0.5)
        assert "xyz" not in term.screen()
        wait_running(term)
        term.keys("q")
        assert term.exit_status() == 0
        assert "xyz" not in term.screen()  # nor left on the shell's screen once the app is gone
    finally:
        term.close()


def test_q_during_the_start_leaves_at_once_and_keeps_no_empty_run(tmp_path):
    """q before training has started: the header says so at once, the app leaves without building the
    trainer, and the new run folder, which would hold nothing but a step-0 checkpoint, is not kept."""
    run = tmp_path / "run"
    term = Terminal(tmp_path, f"{TUI} --out {run} {TINY}")
    try:
        term.wait_for(r"importing torch|building Pendulum", timeout=60)
        term.keys("q")
        pressed = time.time()
        term.wait_for(r"leaving: training had not started|nothing was trained", timeout=5)
        assert term.exit_status() == 0
        assert time.time() - pressed < 3.0  # (it no longer waits for the trainer to be built)
        assert not run.exists() and f"nothing was trained: the new run folder {run} was removed" in term.screen()
        assert "--resume" not in term.screen()
    finally:
        term.close()


def test_the_printed_resume_command_works_from_any_folder(tmp_path):
    """Started with a relative --out, the app prints the run folder's absolute path: a new shell starts
    in another folder, where ``--resume runs/NAME`` would not be found."""
    term = Terminal(tmp_path, f"cd {tmp_path} && {TUI} --out relative/run {TINY}")
    try:
        wait_running(term)
        term.keys("q")
        assert term.exit_status() == 0
        assert f"dnper-tui --resume {(tmp_path / 'relative' / 'run').resolve()}" in term.screen()
    finally:
        term.close()


def test_ppo_is_refused_before_the_screen_opens(tmp_path):
    result = subprocess.run([sys.executable, "-m", "dnper_tui.cli", "--algo", "ppo", "--out", str(tmp_path / "r")],
                            capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)
    assert result.returncode == 2
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "algo ppo comes from Stable-Baselines3" in lines[0]
    assert "dnper-edu train --algo ppo" in lines[0]
    assert not (tmp_path / "r").exists()


def test_a_resumed_finished_run_says_done_with_its_final_evaluation(tmp_path):
    run = tmp_path / "run"
    subprocess.run([sys.executable, "-m", "dnper_edu.cli", "train", "--out", str(run), "--total-steps", "1200",
                    "--hidden-sizes", "16,16", "--learning-starts", "300", "--eval-episodes", "2", "--quiet"],
                   check=True, timeout=300)
    term = Terminal(tmp_path, f"{TUI} --resume {run}", size=(120, 30))
    try:
        screen = term.wait_for(r"DONE")
        assert "1,200/1,200" in screen and "final eval" in screen, screen
        term.keys("3")
        screen = term.wait_for("Training has ended")
        term.keys("q")
        assert term.exit_status() == 0
    finally:
        term.close()


def test_question_mark_opens_the_help(tmp_path):
    term = Terminal(tmp_path, f"{TUI} --out {tmp_path / 'run'} {TINY} --paused")
    try:
        term.wait_for(r"PAUSED")
        term.keys("?")
        term.wait_for("dnper-tui: keys")
        term.wait_for("The header. Line 1")
        term.wait_for("esc close help")
        term.keys("Escape")
        time.sleep(0.5)
        assert "dnper-tui: keys" not in term.screen()
        term.keys("q")
        assert term.exit_status() == 0
    finally:
        term.close()


def test_closing_the_terminal_keeps_the_run_and_the_app_ends(tmp_path):
    """A closed window (SIGHUP, the terminal gone): the checkpoint is written and the app does not hang
    in its shutdown writing to a terminal that no longer exists (it once did, for ever)."""
    run = tmp_path / "run"
    term = Terminal(tmp_path, f"{TUI} --out {run} {TINY}")
    try:
        wait_running(term)
        app = term.pid()
        term.tmux("kill-session", "-t", "t")  # the pane and its terminal go: the app gets SIGHUP
        deadline = time.time() + 20
        while time.time() < deadline and subprocess.run(["kill", "-0", str(app)], capture_output=True).returncode == 0:
            time.sleep(0.2)
        assert subprocess.run(["kill", "-0", str(app)], capture_output=True).returncode != 0, "the app still runs"
        assert load_checkpoint(run / "checkpoint.pt")["counters"]["step"] > 500
        lingering = subprocess.run(["pgrep", "-f", f"--out {run}"], capture_output=True, text=True).stdout.split()
        assert not lingering, f"processes of the run still alive: {lingering}"
    finally:
        term.close()


# -- every way the terminal can go away ends the app within 5 s, the checkpoint written ---------------------
# Textual draws on standard error through a writer thread; when nothing reads that output (a stalled or closed
# terminal, a pipe nobody reads) the writer blocks, its queue fills, and the app's main thread blocks with it.
# Each test below makes the writer block (or its output break), then takes the terminal away.

def _alive(pid: int) -> bool:
    """The process runs (an ended one that its parent has not reaped yet, a zombie, does not)."""
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (FileNotFoundError, ProcessLookupError, IndexError):
        return subprocess.run(["kill", "-0", str(pid)], capture_output=True).returncode == 0
    return state != "Z"


def _ended_within(pid: int, seconds: float) -> float:
    start = time.time()
    while time.time() - start < seconds and _alive(pid):
        time.sleep(0.05)
    return time.time() - start


def _training(run, timeout=120.0) -> None:
    deadline = time.time() + timeout
    while time.time() < deadline:
        episodes = run / "episodes.csv"
        if episodes.exists() and len(episodes.read_text().splitlines()) >= 3:  # two episodes done: updating
            return
        time.sleep(0.2)
    raise AssertionError("training did not start")


def _writer_blocked(app: int, timeout: float = 60.0) -> None:
    """Wait until the app's main thread is blocked in textual's writer (``Queue.put`` under
    ``WriterThread.write``: its output is not read), as it was when the app once hung for good. py-spy
    (a dev dependency) reads the stack; without it, or without permission to trace, wait 20 s (at a few
    frames a second the writer's queue of 30 fills in about 10 s)."""
    spy = Path(sys.executable).with_name("py-spy")
    spy = str(spy) if spy.exists() else shutil.which("py-spy")
    if spy is None:
        time.sleep(20.0)
        return
    deadline = time.time() + timeout
    while time.time() < deadline:
        dump = subprocess.run([spy, "dump", "--pid", str(app)], capture_output=True, text=True)
        if dump.returncode != 0 and "ermission" in dump.stderr:
            time.sleep(20.0)
            return
        main = dump.stdout.split('"MainThread"', 1)[-1].split("Thread ", 1)[0]
        if "Queue.put" in main and "WriterThread.write" in main:
            return
        time.sleep(0.5)
    raise AssertionError(f"the app's writer never blocked; its stack:\n{dump.stdout}")


def _stall(term, app: int) -> int:
    """Stop the tmux server (nothing reads the app's terminal), wait for the app's writer to block; the
    server's pid, to be continued."""
    server = int(term.tmux("display-message", "-p", "#{pid}").stdout.strip())
    os.kill(server, signal.SIGSTOP)
    _writer_blocked(app)
    return server


def _reap(run) -> None:
    """Kill whatever of the run still lives (a failed test must not leave a hung app using CPU)."""
    pids = subprocess.run(["pgrep", "-f", f"--out {run}"], capture_output=True, text=True).stdout.split()
    for pid in pids:  # and the app's training process, whose command line does not name the run
        pids += subprocess.run(["pgrep", "-P", pid], capture_output=True, text=True).stdout.split()
    for pid in pids:
        with contextlib.suppress(ProcessLookupError):
            os.kill(int(pid), signal.SIGKILL)


def _kept(run) -> None:
    assert load_checkpoint(run / "checkpoint.pt")["counters"]["step"] > 400
    lingering = subprocess.run(["pgrep", "-f", f"--out {run}"], capture_output=True, text=True).stdout.split()
    assert not lingering, f"processes of the run still alive: {lingering}"


def test_a_stalled_terminal_that_hangs_up_ends_the_app(tmp_path):
    """tmux stops reading the app's terminal (its server is stopped), so the app's writer blocks; then the app
    gets SIGHUP, as a closed terminal sends it."""
    run = tmp_path / "run"
    term = Terminal(tmp_path, f"{TUI} --out {run} {TINY}")
    server = None
    try:
        wait_running(term)
        _training(run)
        app = term.pid()
        server = _stall(term, app)  # nothing reads the pty now: the app's writes block once it is full
        os.kill(app, signal.SIGHUP)
        assert _ended_within(app, 15.0) < 5.0, "the app still runs"
        _kept(run)
    finally:
        if server is not None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(server, signal.SIGCONT)
        term.close()
        _reap(run)


@pytest.mark.parametrize("command", ["kill-window", "kill-session"])
def test_a_killed_window_or_session_ends_the_app(tmp_path, command):
    """The app's writer blocked (tmux not reading), then its window or session killed: tmux closes the pty,
    the app gets SIGHUP with its main thread stuck in the writer (it once stayed so for good)."""
    run = tmp_path / "run"
    term = Terminal(tmp_path, f"{TUI} --out {run} {TINY}")
    server = None
    try:
        wait_running(term)
        _training(run)
        app = term.pid()
        server = _stall(term, app)
        killer = subprocess.Popen(["tmux", "-L", term.socket, command, "-t", "t"])  # waits for the server
        time.sleep(0.5)
        os.kill(server, signal.SIGCONT)
        killer.wait(timeout=10)
        assert _ended_within(app, 15.0) < 5.0, "the app still runs"
        _kept(run)
    finally:
        if server is not None:
            with contextlib.suppress(ProcessLookupError):
                os.kill(server, signal.SIGCONT)
        term.close()
        _reap(run)


def _start_detached(run, stdin, stderr, stdout=subprocess.DEVNULL):
    return subprocess.Popen([sys.executable, "-m", "dnper_tui.cli", "--out", str(run), *TINY.split()],
                            stdin=stdin, stdout=stdout, stderr=stderr, start_new_session=True)


def test_a_pty_closed_under_it_ends_the_app(tmp_path):
    """The app on a pty of its own whose other end nobody reads (the writer blocks), then closed (SIGHUP)."""
    import pty

    run = tmp_path / "run"
    master, slave = pty.openpty()
    os.set_blocking(master, False)

    def own_terminal():  # the pty becomes the app's controlling terminal: closing it hangs the app up
        import fcntl
        import termios

        fcntl.ioctl(0, termios.TIOCSCTTY, 0)

    proc = subprocess.Popen([sys.executable, "-m", "dnper_tui.cli", "--out", str(run), *TINY.split()],
                            stdin=slave, stdout=slave, stderr=slave, start_new_session=True, preexec_fn=own_terminal)
    os.close(slave)
    try:
        _training(run)
        _writer_blocked(proc.pid)  # nobody reads the master: the pty fills, the app's writer blocks
        os.close(master)
        assert _ended_within(proc.pid, 15.0) < 5.0, "the app still runs"
        proc.wait(timeout=10)
        _kept(run)
    finally:
        if proc.poll() is None:
            proc.kill()
        _reap(run)


def test_output_to_a_closed_pipe_ends_the_app(tmp_path):
    run = tmp_path / "run"
    proc = _start_detached(run, subprocess.DEVNULL, subprocess.PIPE)
    try:
        _training(run)
        proc.stderr.close()  # the reading end goes: every write now fails (EPIPE)
        assert _ended_within(proc.pid, 15.0) < 5.0, "the app still runs"
        proc.wait(timeout=10)
        _kept(run)
    finally:
        if proc.poll() is None:
            proc.kill()
        _reap(run)


def test_sigterm_with_no_terminal_and_output_nobody_reads_ends_the_app(tmp_path):
    """As `timeout 60 dnper-tui ... </dev/null` with its output piped: SIGTERM while the writer is blocked."""
    run = tmp_path / "run"
    proc = _start_detached(run, subprocess.DEVNULL, subprocess.PIPE)  # a pipe nobody reads: it fills, then blocks
    try:
        _training(run)
        _writer_blocked(proc.pid)
        proc.send_signal(signal.SIGTERM)
        assert _ended_within(proc.pid, 15.0) < 5.0, "the app still runs"
        assert proc.wait(timeout=10) == 143
        _kept(run)
    finally:
        proc.stderr.close()
        if proc.poll() is None:
            proc.kill()
        _reap(run)


def test_kill_9_of_the_app_puts_no_warning_on_the_screen_and_training_stops(tmp_path):
    run = tmp_path / "run"
    term = Terminal(tmp_path, f"{TUI} --out {run} {TINY}")
    try:
        wait_running(term)
        app = term.pid()
        children = subprocess.run(["pgrep", "-P", str(app)], capture_output=True, text=True).stdout.split()
        os.kill(app, signal.SIGKILL)
        deadline = time.time() + 20
        while time.time() < deadline and any(_alive(int(c)) for c in children):
            time.sleep(0.2)
        time.sleep(1.0)
        screen = term.screen()
        assert "leaked" not in screen and "resource_tracker" not in screen, screen
        assert (run / "checkpoint.pt").exists()  # the child saw its parent go, stopped and saved
    finally:
        term.close()
