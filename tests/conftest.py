import os

import pytest

from dnper_edu.config import Config

os.environ.setdefault("MPLBACKEND", "Agg")


def tiny(**changes) -> Config:
    """A config that trains for a second: small networks, short warm-up, few evaluation episodes."""
    base = dict(
        total_steps=600, learning_starts=200, batch_size=32, hidden_sizes=(32, 32),
        eval_every=0, eval_episodes=2, log_every=50, checkpoint_every=0,
    )
    base.update(changes)
    return Config(**base)


@pytest.fixture
def tiny_config():
    return tiny
