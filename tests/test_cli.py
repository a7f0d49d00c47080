"""The dnper-edu command line: train, eval, plot, and one-line errors."""

import subprocess
import sys

import pytest

from dnper_edu.cli import main


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "dnper_edu.cli", *args], capture_output=True, text=True, timeout=120)


TINY = ["--total-steps", "400", "--learning-starts", "100", "--batch-size", "32", "--hidden-sizes", "16,16",
        "--eval-episodes", "2", "--eval-every", "0", "--quiet"]


def test_train_eval_plot(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["train", "--algo", "td3", "--seed", "3", "--out", str(out), *TINY]) == 0
    assert "final evaluation" in capsys.readouterr().out
    assert main(["eval", str(out), "--episodes", "2"]) == 0
    assert "td3 on Pendulum-v1, 2 episodes" in capsys.readouterr().out
    assert main(["plot", str(out)]) == 0
    assert (out / "learning_curve.png").stat().st_size > 10_000


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--env", "CartPole-v1"], "Discrete action space"),
        (["--env", "Pendulm-v1"], "unknown env 'Pendulm-v1'; did you mean 'Pendulum-v1'"),
        (["--env", "Pendulum-v0"], "in gymnasium it is 'Pendulum-v1'"),
        (["--buffer-size", "-5"], "buffer_size must be an integer > 0, got -5"),
        (["--buffer-size", "lots"], "--buffer-size must be an integer, got 'lots'"),
        (["--gamma", "1.5"], "gamma must be a number > 0.0 and <= 1.0"),
        (["--algo", "sac"], "algo must be one of"),
        (["--no-such-option"], "unrecognized arguments"),
    ],
)
def test_user_errors_are_one_line(tmp_path, args, message):
    result = run_cli("train", "--out", str(tmp_path / "r"), "--total-steps", "1100", *args)
    assert result.returncode != 0
    assert message in result.stderr
    assert "Traceback" not in result.stderr
    assert len(result.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "r").exists()  # nothing half-made is left behind


def test_eval_of_a_missing_run(tmp_path):
    result = run_cli("eval", str(tmp_path / "nothing"))
    assert result.returncode == 2 and "not a run folder" in result.stderr and "Traceback" not in result.stderr


def test_debug_shows_the_traceback(tmp_path):
    result = run_cli("--debug", "train", "--buffer-size", "-5", "--out", str(tmp_path / "r"))
    assert result.returncode != 0 and "Traceback" in result.stderr
