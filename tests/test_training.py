"""The one training loop: events, determinism, control, run folder."""

import threading
import time

import numpy as np
import pytest

from dnper_edu import (
    Control,
    EpisodeEnd,
    Evaluation,
    Finished,
    Trainer,
    UpdateLog,
    UpdateTrace,
    read_run,
    train,
)
from dnper_edu.errors import CheckpointError
from dnper_edu.runs import COLUMNS

from .conftest import tiny


@pytest.mark.parametrize("algo", ["ddpg", "per-ddpg", "td3", "dnper"])
def test_smoke_each_algorithm(algo, tmp_path):
    events = []
    result = train(tiny(algo=algo), tmp_path / algo, observers=[events.append])
    assert result.steps == 600 and result.episodes == 3 and result.reason == "done"
    assert sum(isinstance(e, EpisodeEnd) for e in events) == 3
    assert sum(isinstance(e, UpdateLog) for e in events) == (600 - 200 + 1) // 50
    assert isinstance(events[-1], Finished) and result.final_eval is not None
    assert np.isfinite(result.final_eval.mean_return)


def test_same_seed_same_returns_different_seed_different():
    a = train(tiny(algo="dnper", total_steps=800)).episode_returns
    b = train(tiny(algo="dnper", total_steps=800)).episode_returns
    c = train(tiny(algo="dnper", total_steps=800, seed=1)).episode_returns
    assert a == b
    assert a != c


def test_run_folder_schema(tmp_path):
    train(tiny(algo="dnper", eval_every=300), tmp_path / "run")
    run = read_run(tmp_path / "run")
    for name, cols in COLUMNS.items():
        header = (tmp_path / "run" / f"{name}.csv").read_text().splitlines()[0].split(",")
        assert tuple(header) == cols
    assert list(run.episodes["episode"]) == [1, 2, 3]
    assert list(run.episodes["step"]) == [200, 400, 600]
    assert list(run.eval["step"]) == [300, 600]
    assert np.all(np.isfinite(run.updates["priority_max"]))
    assert (tmp_path / "run" / "checkpoint.pt").exists()
    assert run.config.algo == "dnper"


def test_refuses_to_mix_two_runs_in_one_folder(tmp_path):
    train(tiny(total_steps=300), tmp_path / "run")
    with pytest.raises(CheckpointError, match="already holds a run"):
        Trainer(tiny(total_steps=300), tmp_path / "run")


def test_pause_step_stop_from_another_thread():
    control = Control(paused=True)
    events = []
    trainer = Trainer(tiny(total_steps=5000, learning_starts=100), observers=[events.append], control=control)
    thread = threading.Thread(target=trainer.run)
    thread.start()
    time.sleep(0.3)
    assert trainer.step == 0  # paused before the first step
    control.step()  # no updates before learning_starts: runs to the first update, exactly one
    _wait(lambda: control.state == "paused" and trainer.agent.n_updates == 1)
    assert trainer.step == 100 and trainer.agent.n_updates == 1
    traces = [e for e in events if isinstance(e, UpdateTrace)]
    assert len(traces) == 1 and traces[0].trace["update"] == 1
    control.step()
    _wait(lambda: trainer.agent.n_updates == 2 and control.state == "paused")
    time.sleep(0.2)
    assert trainer.step == 101 and trainer.agent.n_updates == 2
    control.resume()
    _wait(lambda: trainer.step > 300)
    control.stop()
    thread.join(timeout=5)
    assert not thread.is_alive()
    assert isinstance(events[-1], Finished) and events[-1].reason == "stopped"


def test_evaluation_is_deterministic():
    trainer = Trainer(tiny())
    a, b = trainer.evaluate(), trainer.evaluate()
    assert isinstance(a, Evaluation) and a.returns == b.returns


def _wait(condition, timeout=10.0):
    end = time.time() + timeout
    while not condition():
        if time.time() > end:
            raise AssertionError("timed out")
        time.sleep(0.01)
