"""Every user-facing error: one clear line, non-zero exit, nothing run or lost."""

import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch
from gymnasium.envs.classic_control.pendulum import PendulumEnv

from dnper_edu import Trainer, train
from dnper_edu.cli import main
from dnper_edu.envs import make_env
from dnper_edu.errors import CheckpointError, EnvironmentSpecError, NumericalError
from dnper_edu.runs import load_checkpoint

from .conftest import tiny


class NanRewardPendulum(PendulumEnv):
    """Pendulum whose reward turns NaN after 300 steps."""

    def __init__(self, **kwargs):
        super().__init__(**kwargs)
        self.t = 0

    def step(self, action):
        obs, reward, terminated, truncated, info = super().step(action)
        self.t += 1
        return obs, (float("nan") if self.t > 300 else reward), terminated, truncated, info


class DictObsEnv(gym.Env):
    observation_space = gym.spaces.Dict({"x": gym.spaces.Box(-1, 1, (2,))})
    action_space = gym.spaces.Box(-1, 1, (1,))


for env_id, entry in [("NanPendulum-v0", NanRewardPendulum), ("DictObs-v0", DictObsEnv)]:
    if env_id not in gym.registry:
        gym.register(env_id, entry_point=entry, max_episode_steps=200)


def one_line(capsys):
    err = capsys.readouterr().err.strip()
    assert "Traceback" not in err and len(err.splitlines()) == 1, err
    return err


def test_observation_that_is_not_a_flat_box(capsys):
    with pytest.raises(EnvironmentSpecError, match="needs a flat vector"):
        make_env("DictObs-v0")
    assert main(["train", "--env", "DictObs-v0", "--quiet"]) == 2
    assert "needs a flat vector" in one_line(capsys)


def test_missing_box2d_says_which_extra(monkeypatch, capsys):
    def no_box2d(*args, **kwargs):
        raise gym.error.DependencyNotInstalled('Box2D is not installed, run `pip install "gymnasium[box2d]"`')

    monkeypatch.setattr(gym, "make", no_box2d)
    with pytest.raises(EnvironmentSpecError, match=r'pip install "dnper-edu\[box2d\]"'):
        make_env("LunarLanderContinuous-v3")
    assert main(["train", "--env", "LunarLanderContinuous-v3", "--quiet"]) == 2
    assert 'pip install "dnper-edu[box2d]"' in one_line(capsys)


def test_nan_stops_training_names_step_and_keeps_checkpoint(tmp_path, capsys):
    run = tmp_path / "run"
    config = tiny(env_id="NanPendulum-v0", total_steps=2000, checkpoint_every=250)
    with pytest.raises(NumericalError) as info:
        train(config, run)
    message = str(info.value)
    assert "training stopped at step" in message and "critic loss" in message
    assert "last good checkpoint is kept" in message
    state = load_checkpoint(run / "checkpoint.pt")  # the last good checkpoint, before the NaN
    assert state["counters"]["step"] == 250
    for tensor in state["agent"]["critics"].values():
        assert torch.isfinite(tensor).all()
    assert main(["train", "--config", str(run / "config.json"), "--out", str(tmp_path / "cli"), "--quiet"]) == 2
    assert "training stopped at step" in one_line(capsys)


@pytest.fixture(scope="module")
def finished_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("runs") / "dnper"
    train(tiny(total_steps=300), run)
    return run


def corrupt(run, tmp_path, data: bytes):
    bad = tmp_path / "bad"
    bad.mkdir()
    (bad / "config.json").write_text((run / "config.json").read_text())
    (bad / "checkpoint.pt").write_bytes(data)
    return bad


def test_truncated_checkpoint(finished_run, tmp_path, capsys):
    data = (finished_run / "checkpoint.pt").read_bytes()
    bad = corrupt(finished_run, tmp_path, data[: len(data) // 2])
    with pytest.raises(CheckpointError, match="is not a readable dnper-edu checkpoint"):
        Trainer.resume(bad)
    assert main(["eval", str(bad)]) == 2
    assert str(bad / "checkpoint.pt") in one_line(capsys)


def test_garbage_checkpoint(finished_run, tmp_path, capsys):
    bad = corrupt(finished_run, tmp_path, np.random.default_rng(0).bytes(5000))
    assert main(["train", "--resume", str(bad), "--quiet"]) == 2
    assert "not a readable dnper-edu checkpoint" in one_line(capsys)


def test_foreign_checkpoint(finished_run, tmp_path):
    bad = tmp_path / "foreign.pt"
    torch.save({"weights": torch.zeros(3)}, bad)
    with pytest.raises(CheckpointError, match="is not a dnper-edu checkpoint"):
        load_checkpoint(bad)


class Exploit:
    def __reduce__(self):
        import os

        return (os.system, ("touch /tmp/dnper-edu-exploit-ran",))


def test_a_checkpoint_can_never_run_code(tmp_path):
    import os
    import pickle

    marker = "/tmp/dnper-edu-exploit-ran"
    if os.path.exists(marker):
        os.remove(marker)
    evil = tmp_path / "checkpoint.pt"
    with open(evil, "wb") as f:
        pickle.dump({"format": "dnper-edu-checkpoint", "x": Exploit()}, f)
    with pytest.raises(CheckpointError):
        load_checkpoint(evil)
    assert not os.path.exists(marker)


def test_checkpoint_of_another_algorithm_is_refused(finished_run, tmp_path, capsys):
    other = tmp_path / "td3"
    train(tiny(algo="td3", total_steps=300), other)
    (other / "checkpoint.pt").write_bytes((finished_run / "checkpoint.pt").read_bytes())
    with pytest.raises(CheckpointError, match="belongs to a run with algo 'dnper'"):
        Trainer.resume(other)
    assert main(["eval", str(other)]) == 2
    assert "belongs to a run with algo 'dnper', but " in one_line(capsys)


def test_resume_refuses_changed_settings(finished_run, capsys):
    assert main(["train", "--resume", str(finished_run), "--gamma", "0.9", "--quiet"]) == 2
    assert "only --total-steps may change" in one_line(capsys)


def test_resume_a_folder_without_checkpoint(tmp_path, capsys):
    (tmp_path / "empty").mkdir()
    assert main(["train", "--resume", str(tmp_path / "empty"), "--quiet"]) == 2
    assert "not a run folder" in one_line(capsys)


def test_unknown_setting_in_config_file(tmp_path, capsys):
    (tmp_path / "c.json").write_text('{"algo": "dnper", "buffer_sise": 100}')
    assert main(["train", "--config", str(tmp_path / "c.json"), "--quiet"]) == 2
    assert "unknown setting 'buffer_sise'" in one_line(capsys)


def test_wrong_type_in_config_file(tmp_path, capsys):
    (tmp_path / "c.json").write_text('{"batch_size": "sixty-four"}')
    assert main(["train", "--config", str(tmp_path / "c.json"), "--quiet"]) == 2
    assert "batch_size must be an integer" in one_line(capsys)


def without_module(monkeypatch, missing):
    """As if ``missing`` were not installed (the base install, without an extra)."""
    import importlib.util

    find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None if name == missing else find_spec(name, *a))


def test_ppo_without_the_compare_extra_is_one_line_and_creates_nothing(monkeypatch, tmp_path, capsys):
    without_module(monkeypatch, "stable_baselines3")
    assert main(["train", "--algo", "ppo", "--out", str(tmp_path / "ppo"), "--quiet"]) == 2
    assert 'pip install "dnper-edu[compare]"' in one_line(capsys)
    assert main(["compare", "--algos", "dnper,ppo", "--seeds", "0", "--out", str(tmp_path / "grid"), "--quiet"]) == 2
    assert 'pip install "dnper-edu[compare]"' in one_line(capsys)
    assert not (tmp_path / "ppo").exists() and not (tmp_path / "grid").exists()


def test_ray_without_the_ray_extra_is_one_line_and_creates_nothing(monkeypatch, tmp_path, capsys):
    without_module(monkeypatch, "ray")
    assert main(["compare", "--backend", "ray", "--seeds", "0", "--out", str(tmp_path / "grid"), "--quiet"]) == 2
    assert 'pip install "dnper-edu[ray]"' in one_line(capsys)
    assert not (tmp_path / "grid").exists()


def test_compare_and_report_need_no_git(monkeypatch, tmp_path, capsys):
    """Without git on PATH (an installed wheel, a machine without it) the grid records the package version and
    no commit, and the report says so."""
    import json

    from dnper_edu import __version__
    from dnper_edu.provenance import source_commit

    monkeypatch.setenv("PATH", str(tmp_path / "no-git-here"))
    source_commit.cache_clear()
    try:
        budgets = tmp_path / "budgets.json"
        budgets.write_text(json.dumps({"Pendulum-v1": {"total_steps": 300, "learning_starts": 100, "eval_every": 0,
                                                       "eval_episodes": 1, "checkpoint_every": 0}}))
        assert main(["compare", "--algos", "dnper", "--seeds", "0", "--budgets", str(budgets), "--workers", "1",
                     "--out", str(tmp_path / "grid"), "--quiet"]) == 0
        command = json.loads((tmp_path / "grid" / "grid.json").read_text())["commands"][0]
        assert command["version"] == __version__ and command["commit"] is None
        assert main(["report", str(tmp_path / "grid")]) == 0
        assert f"dnper-edu {__version__} (commit not known)" in (tmp_path / "grid" / "report" / "report.md").read_text()
    finally:
        source_commit.cache_clear()


def test_verify_cell_on_a_folder_that_is_no_run_is_one_line(tmp_path):
    script = Path(__file__).resolve().parents[1] / "experiments" / "verify_cell.py"
    result = subprocess.run([sys.executable, str(script), str(tmp_path / "nowhere")], capture_output=True, text=True)
    assert result.returncode == 2
    assert result.stderr.strip().splitlines()[-1] == f"verify_cell.py: error: {tmp_path / 'nowhere'} is not a run " \
        "folder (it has no config.json)"
    assert "Traceback" not in result.stderr
