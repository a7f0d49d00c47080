"""Portable kernels (dnper_edu.portable): chosen before torch loads, recorded, kept on resume."""

import json
import subprocess
import sys

import pytest

from dnper_edu.errors import ConfigError

ARGS = ["--total-steps", "260", "--learning-starts", "200", "--batch-size", "32", "--hidden-sizes", "16,16",
        "--eval-every", "0", "--eval-episodes", "1", "--checkpoint-every", "0", "--quiet"]


def cli(*args):
    return subprocess.run([sys.executable, "-m", "dnper_edu.cli", *args], capture_output=True, text=True, timeout=300)


def test_train_portable_records_it_and_a_resume_keeps_it(tmp_path):
    from dnper_edu.portable import PORTABLE_ENV

    run = tmp_path / "run"
    assert cli("train", "--portable", *ARGS, "--out", str(run)).returncode == 0
    assert json.loads((run / "config.json").read_text())["portable"] is True
    session = json.loads((run / "platform.json").read_text())["sessions"][0]
    assert session["environment"] == PORTABLE_ENV and session["cpu_capability"] == "DEFAULT"
    resumed = cli("train", "--resume", str(run), "--total-steps", "300", "--quiet")  # no flag: the config says
    assert resumed.returncode == 0, resumed.stderr
    sessions = json.loads((run / "platform.json").read_text())["sessions"]
    assert all(s["environment"] == PORTABLE_ENV for s in sessions)


def test_a_portable_config_in_a_process_that_chose_its_kernels_is_refused():
    from dnper_edu import Config, Trainer

    with pytest.raises(ConfigError, match="portable is set, but this process chose its kernels"):
        Trainer(Config(portable=True, total_steps=300, learning_starts=100))


def test_enable_refuses_once_numpy_is_loaded():
    code = ("import numpy; from dnper_edu.portable import enable\n"
            "try:\n    enable()\nexcept Exception as e:\n    print(type(e).__name__, e)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60).stdout
    assert out.startswith("ConfigError portable kernels must be chosen before numpy is imported")
