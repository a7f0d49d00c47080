"""dnper-tui in a real terminal: tmux starts it, we read the screen, press q, check what is left."""

import re
import shutil
import subprocess
import sys
import time
import uuid

import pytest

from dnper_edu.runs import load_checkpoint

pytestmark = pytest.mark.skipif(shutil.which("tmux") is None, reason="needs tmux (.ci/run installs it)")


def tmux(socket, *args):
    return subprocess.run(["tmux", "-L", socket, *args], capture_output=True, text=True, check=False)


def test_start_watch_quit_in_tmux(tmp_path):
    socket = f"dnper-{uuid.uuid4().hex[:8]}"
    run, status = tmp_path / "run", tmp_path / "status"
    command = (f"{sys.executable} -m dnper_tui.app --out {run} --total-steps 100000 --hidden-sizes 32,32 "
               f"--learning-starts 300; echo $? > {status}")
    tmux(socket, "new-session", "-d", "-s", "e2e", "-x", "100", "-y", "30", command)
    try:
        screen = ""
        for _ in range(240):
            time.sleep(0.25)
            screen = tmux(socket, "capture-pane", "-t", "e2e", "-p").stdout
            match = re.search(r"step ([\d,]+)/100,000", screen)
            if "RUNNING" in screen and match and int(match.group(1).replace(",", "")) > 500:
                break
        else:
            pytest.fail(f"dnper-tui did not show a running training:\n{screen}")
        assert "dnper Pendulum-v1" in screen and "q quit" in screen and "returns" in screen, screen
        tmux(socket, "send-keys", "-t", "e2e", "q")
        for _ in range(120):
            time.sleep(0.25)
            if status.exists() and status.read_text().strip():
                break
        assert status.read_text().strip() == "0"
        state = load_checkpoint(run / "checkpoint.pt")
        assert state["counters"]["step"] > 500
        assert (run / "episodes.csv").read_text().count("\n") > 2
    finally:
        tmux(socket, "kill-server")
