"""dnper-tui in a real terminal: tmux starts it, we read the screen, leave it every way a user can,
and check that the run was kept and that the printed resume command works."""

import os
import re
import shutil
import signal
import subprocess
import sys
import time
import uuid

import pytest

from dnper_edu.runs import load_checkpoint

pytestmark = pytest.mark.skipif(shutil.which("tmux") is None and not os.environ.get("CI"),
                                reason="needs tmux (.ci/run installs it)")
TUI = f"{sys.executable} -m dnper_tui.app"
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


@pytest.mark.parametrize(("how", "expected"), [("q", 0), ("C-q", 0), ("C-c", 0), ("SIGTERM", 143)])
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


def test_ppo_is_refused_before_the_screen_opens(tmp_path):
    result = subprocess.run([sys.executable, "-m", "dnper_tui.app", "--algo", "ppo", "--out", str(tmp_path / "r")],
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
        screen = term.wait_for("dnper-tui: keys")
        assert "one slot can appear twice" in screen.lower() or "Training [1]" in screen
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
