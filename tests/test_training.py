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
    thread = threading.Thread(target=trainer.run, daemon=True)
    thread.start()
    try:
        _pause_step_stop(control, events, trainer, thread)
    finally:  # an assertion that fails must not leave the trainer running (it would hold the suite)
        control.stop()
        thread.join(timeout=30)


def _pause_step_stop(control, events, trainer, thread):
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


# -- the loop's decisions, each guarded (Table I, and what a real implementation most often gets wrong) --
class TruncatingEnv:
    """A wrapper that records every reset seed and lets a test end episodes by time limit or by termination."""

    def __init__(self, env, terminate_at=None):
        self.env, self.terminate_at, self.seeds, self.t = env, terminate_at, [], 0

    def reset(self, seed=None):
        self.seeds.append(seed)
        self.t = 0
        return self.env.reset(seed=seed)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.t += 1
        if self.terminate_at is not None and self.t == self.terminate_at:
            terminated = True
        return obs, reward, terminated, truncated, info

    def __getattr__(self, name):
        return getattr(self.env, name)


def test_only_true_terminations_are_stored_as_terminal():
    trainer = Trainer(tiny(total_steps=520, learning_starts=100))  # Pendulum: every episode is cut at 200
    trainer.env = TruncatingEnv(trainer.env, terminate_at=60)  # ... but here each one terminates at step 60
    trainer.run()
    terminal = trainer.buffer.terminated[: trainer.buffer.size]
    assert terminal.sum() == trainer.episode and trainer.episode == 8  # 520 // 60: terminated episodes only
    assert np.flatnonzero(terminal).tolist() == [59 + 60 * k for k in range(8)]
    pendulum = Trainer(tiny(total_steps=450, learning_starts=100))
    pendulum.run()  # time limits only: nothing stored is terminal
    assert pendulum.episode == 2 and pendulum.buffer.terminated[: pendulum.buffer.size].sum() == 0


def test_every_episode_starts_from_its_own_state_and_a_fresh_noise_path():
    from dnper_edu.training import episode_seed

    trainer = Trainer(tiny(total_steps=650, learning_starts=100))
    trainer.env = TruncatingEnv(trainer.env)
    resets = []
    reset = trainer.noise.reset
    trainer.noise.reset = lambda: (resets.append(trainer.step), reset())[1]
    trainer.run()
    assert trainer.env.seeds == [episode_seed(0, k) for k in range(4)] and len(set(trainer.env.seeds)) == 4
    assert resets == [0, 200, 400, 600]  # one fresh noise path per episode, at its start


def test_the_warm_up_is_random_and_updates_start_at_learning_starts():
    from dnper_edu import seeding

    trainer = Trainer(tiny(total_steps=300, learning_starts=120))
    acted = []
    act = trainer.agent.act
    trainer.agent.act = lambda obs, noise=None: (acted.append(trainer.step), act(obs, noise))[1]
    trainer.run(steps=119)
    assert trainer.agent.n_updates == 0 and not acted  # the warm-up: no update, no policy
    warm = seeding.numpy_generator(0, "warmup")
    expected = [warm.uniform(trainer.info.action_low, trainer.info.action_high).astype(np.float32) for _ in range(119)]
    np.testing.assert_array_equal(trainer.buffer.action[:119], np.array(expected))
    trainer.run(steps=1)
    assert trainer.agent.n_updates == 1 and not acted  # step 120, the last random one, is followed by an update
    trainer.run(steps=80)
    assert trainer.agent.n_updates == 81 and acted[0] == 120  # then the policy acts (eq. 1), one update a step


def test_evaluation_has_no_noise_and_its_own_start_states(monkeypatch):
    import dnper_edu.training as training
    from dnper_edu.evaluation import evaluation_seed

    trainer = Trainer(tiny(total_steps=400, learning_starts=100, eval_every=200, eval_episodes=3))
    trainer.eval_env = TruncatingEnv(trainer.eval_env)
    evaluating, noises = [False], []
    evaluate = training.evaluate

    def watched_evaluate(*args):
        evaluating[0] = True
        try:
            return evaluate(*args)
        finally:
            evaluating[0] = False

    act = trainer.agent.act

    def watched_act(obs, noise=None):
        if evaluating[0]:
            noises.append(noise)
        return act(obs, noise)

    monkeypatch.setattr(training, "evaluate", watched_evaluate)
    trainer.agent.act = watched_act
    trainer.run()
    assert trainer.eval_env.seeds == [evaluation_seed(0, i) for i in range(3)] * 2  # the same three, each time
    assert len(noises) == 6 * 200 and all(n is None for n in noises)  # every evaluation step without noise


def test_exploration_noise_is_in_units_of_the_half_range_and_targets_start_as_copies():
    import torch

    trainer = Trainer(tiny(total_steps=300))  # Pendulum: actions in [-2, 2], half-range 2
    obs = np.zeros(3, dtype=np.float32)
    base = trainer.agent.act(obs)
    nudged = trainer.agent.act(obs, np.array([0.1], dtype=np.float32))
    assert nudged[0] - base[0] == pytest.approx(0.2, abs=1e-6)  # 0.1 of the half-range
    agent = trainer.agent
    for target, online in ((agent.actor_target, agent.actor), (agent.critics_target, agent.critics)):
        for a, b in zip(target.parameters(), online.parameters(), strict=True):
            assert torch.equal(a, b) and a.data_ptr() != b.data_ptr()  # equal copies, not the same tensors


@pytest.mark.slow
@pytest.mark.parametrize("algo", ["ddpg", "td3", "dnper"])
def test_it_learns_pendulum(algo):
    """The learning test: each reaches -200 (a 5-episode evaluation without noise) within 12 000 steps on at
    least 2 of 3 seeds (with the defaults most seeds get there by step 4 000 to 6 000, docs/performance.md)."""
    from dnper_edu.config import Config

    solved = 0
    for seed in range(3):
        control = Control()

        def stop_when_solved(event, control=control):
            if isinstance(event, Evaluation) and event.mean_return >= -200:
                control.stop()

        trainer = Trainer(Config(algo=algo, seed=seed, total_steps=12_000, eval_every=1000, eval_episodes=5,
                                 checkpoint_every=0), observers=[stop_when_solved], control=control)
        result = trainer.run()
        solved += result.reason == "stopped" or (result.final_eval and result.final_eval.mean_return >= -200)
        if solved == 2:
            break
    assert solved >= 2, f"{algo} reached -200 on {solved} of 3 seeds within 12 000 steps"
