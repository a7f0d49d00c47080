"""Config: the paper's defaults, validation with one-line messages, files."""

import json

import pytest

from dnper_edu.config import Config
from dnper_edu.errors import ConfigError


def test_paper_defaults():
    c = Config()
    assert (c.buffer_size, c.batch_size, c.gamma, c.actor_lr, c.critic_lr, c.tau, c.noise) == (
        10_000, 64, 0.99, 5e-4, 1e-3, 0.005, "ou",
    )
    assert c.alpha == 0.7 and c.beta0 == 0.5


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"buffer_size": -5}, "buffer_size must be an integer > 0, got -5"),
        ({"batch_size": 0}, "batch_size must be an integer > 0"),
        ({"batch_size": 128, "buffer_size": 100, "learning_starts": 200}, "batch_size must be at most buffer_size"),
        ({"gamma": 0.0}, "gamma must be a number > 0.0 and <= 1.0"),
        ({"gamma": 1.5}, "gamma must be"),
        ({"tau": 0.0}, "tau must be"),
        ({"alpha": -0.1}, "alpha must be a number >= 0.0"),
        ({"beta0": 1.2}, "beta0 must be"),
        ({"actor_lr": 0.0}, "actor_lr must be a number > 0.0"),
        ({"critic_lr": -1e-3}, "critic_lr must be"),
        ({"learning_starts": 10}, "learning_starts must be at least batch_size"),
        ({"algo": "sac"}, "algo must be one of ddpg, per-ddpg, td3, dnper"),
        ({"noise": "pink"}, "noise must be one of ou, gaussian"),
        ({"batch_size": 2.5}, "batch_size must be an integer"),
        ({"batch_size": True}, "batch_size must be an integer"),
        ({"gamma": "high"}, "gamma must be a number"),
        ({"gamma": float("nan")}, "gamma must be a finite number"),
        ({"hidden_sizes": [64, -1]}, "hidden_sizes must be a non-empty list of positive integers"),
        ({"hidden_sizes": []}, "hidden_sizes must be"),
        ({"env_id": 3}, "env_id must be a string"),
        ({"policy_delay": 0}, "policy_delay must be"),
        ({"replay": "prioritized"}, "replay must be one of uniform, rank"),
    ],
)
def test_invalid_values_name_the_field(changes, message):
    with pytest.raises(ConfigError) as info:
        Config(**changes)
    assert message in str(info.value)
    assert "\n" not in str(info.value)


def test_coercion():
    c = Config(hidden_sizes="32, 16", batch_size=32.0, gamma=1)
    assert c.hidden_sizes == (32, 16) and c.batch_size == 32 and isinstance(c.gamma, float)


def test_dict_and_file_round_trip(tmp_path):
    c = Config(algo="td3", seed=3, hidden_sizes=(32, 32))
    assert Config.from_dict(c.to_dict()) == c
    c.save(tmp_path / "c.json")
    assert Config.load(tmp_path / "c.json") == c


def test_file_errors(tmp_path):
    with pytest.raises(ConfigError, match="unknown setting 'bufer_size'"):
        Config.from_dict({"bufer_size": 10})
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(ConfigError, match="not valid JSON"):
        Config.load(tmp_path / "bad.json")
    with pytest.raises(ConfigError, match="does not exist"):
        Config.load(tmp_path / "missing.json")
    (tmp_path / "list.json").write_text(json.dumps([1, 2]))
    with pytest.raises(ConfigError, match="must be a mapping"):
        Config.load(tmp_path / "list.json")
