import os

import pytest

from dnper_edu.config import Config

os.environ.setdefault("MPLBACKEND", "Agg")

#: the files whose tests train agents: `make test-kernels` runs them again under torch's portable kernels
#: (ATEN_CPU_CAPABILITY=default), so that a test which holds only for one CPU's floating-point results fails
TRAINING_TESTS = {"test_tui.py", "test_training.py", "test_algorithms.py", "test_capstone.py", "test_stepper.py",
                  "test_exercises.py", "test_cli.py", "test_grid.py"}


def pytest_collection_modifyitems(config, items):
    for item in items:
        if item.path.name in TRAINING_TESTS:
            item.add_marker(pytest.mark.trains)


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
