"""Nothing lost: a run killed at any moment and resumed ends exactly like the run left alone."""

import random
import signal
import subprocess
import sys
import time

import pytest
import torch

from dnper_edu.runs import load_checkpoint, read_csv

ARGS = ["--total-steps", "1500", "--learning-starts", "200", "--batch-size", "32", "--hidden-sizes", "32,32",
        "--eval-every", "500", "--eval-episodes", "2", "--log-every", "50", "--checkpoint-every", "150", "--quiet"]


def cli(*args):
    return [sys.executable, "-m", "dnper_edu.cli", "train", *args]


def logs_without_wall_time(run):
    out = {}
    for name in ("episodes", "updates", "eval"):
        table = read_csv(run / f"{name}.csv")
        table.pop("wall_time", None)
        out[name] = {k: [None if x != x else x for x in v.tolist()] for k, v in table.items()}  # NaN-safe
    return out


def final_weights(run):
    state = load_checkpoint(run / "checkpoint.pt")
    return state["agent"], state["counters"]["step"]


# dnper's replay holds 100 transitions, fewer than the first checkpoint's 150 steps: it resumes with a full
# buffer that has overwritten old transitions, as a long run does for all but its first steps
@pytest.mark.parametrize(("algo", "seed", "buffer"), [("dnper", 0, ["--buffer-size", "100"]), ("td3", 1, [])])
def test_sigkill_at_a_random_moment_then_resume_is_exact(tmp_path, algo, seed, buffer):
    ref, killed = tmp_path / "ref", tmp_path / "killed"
    common = ["--algo", algo, "--seed", str(seed), *ARGS, *buffer]
    subprocess.run(cli(*common, "--out", str(ref)), check=True, timeout=300)

    proc = subprocess.Popen(cli(*common, "--out", str(killed)))
    deadline = time.time() + 120
    while not (killed / "checkpoint.pt").exists() and proc.poll() is None and time.time() < deadline:
        time.sleep(0.01)
    time.sleep(random.uniform(0.0, 2.0))  # somewhere in the run: mid-episode, mid-write, anywhere
    proc.send_signal(signal.SIGKILL)
    proc.wait()
    subprocess.run(cli("--resume", str(killed)), check=True, timeout=300)

    assert logs_without_wall_time(killed) == logs_without_wall_time(ref)
    (a, step_a), (b, step_b) = final_weights(ref), final_weights(killed)
    assert step_a == step_b == 1500
    for part in ("actor", "critics", "actor_target", "critics_target"):
        for key in a[part]:
            torch.testing.assert_close(a[part][key], b[part][key], rtol=0, atol=0)


@pytest.mark.parametrize(("sig", "status"), [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_signal_stops_saves_and_says_how_to_resume(tmp_path, sig, status):
    run = tmp_path / "run"
    proc = subprocess.Popen(cli("--seed", "2", *ARGS, "--total-steps", "50000", "--out", str(run)),
                            stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while not (run / "episodes.csv").exists() and time.time() < deadline:
        time.sleep(0.02)
    time.sleep(1.0)
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == status
    assert "Traceback" not in err
    state = load_checkpoint(run / "checkpoint.pt")
    assert 0 < state["counters"]["step"] < 50000
    rows = read_csv(run / "episodes.csv")
    assert len(rows["step"]) == state["log_rows"]["episodes"]  # logs flushed up to the checkpoint
    # the printed command runs as printed, in a new shell here (a path where PATH would not find it)
    command = next(line for line in err.splitlines() if line.startswith("resume with: ")).removeprefix("resume with: ")
    assert command.endswith(f"train --resume {run}")
    more = str(max(state["counters"]["step"], state["config"]["learning_starts"]) + 20)
    resumed = subprocess.run(f"{command} --total-steps {more} --quiet", shell=True, capture_output=True, text=True,
                             timeout=300)
    assert resumed.returncode == 0, resumed.stderr


def test_resuming_a_finished_run_adds_nothing(tmp_path):
    run = tmp_path / "run"
    subprocess.run(cli(*ARGS, "--total-steps", "400", "--out", str(run)), check=True, timeout=300)
    before = {name: (run / f"{name}.csv").read_text() for name in ("episodes", "updates", "eval")}
    result = subprocess.run(cli("--resume", str(run)), capture_output=True, text=True, timeout=300)
    assert result.returncode == 0 and "already finished" in result.stdout
    assert {name: (run / f"{name}.csv").read_text() for name in before} == before
