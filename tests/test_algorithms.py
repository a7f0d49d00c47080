"""The four algorithms as specs, and one update traced number by number."""

import copy

import numpy as np
import pytest
import torch

from dnper_edu.algorithms import ALGORITHMS, Agent, make_replay, resolve_spec
from dnper_edu.config import Config
from dnper_edu.replay import RankBasedReplay, UniformReplay, importance_weights, rank_probabilities


def test_spec_table():
    d, p, t, n = (ALGORITHMS[k] for k in ("ddpg", "per-ddpg", "td3", "dnper"))
    assert (d.n_critics, d.replay, d.priority, d.actor_objective, d.policy_delay, d.target_noise) == (
        1, "uniform", None, "q1", 1, False)
    assert (p.n_critics, p.replay, p.priority, p.policy_delay, p.target_noise) == (1, "rank", "td", 1, False)
    assert (t.n_critics, t.replay, t.actor_objective, t.policy_delay, t.target_noise,
            t.independent_target_noise) == (2, "uniform", "q1", 2, True, False)
    assert (n.n_critics, n.replay, n.priority, n.actor_objective, n.policy_delay,
            n.independent_target_noise) == (2, "rank", "dnper", "min", 1, True)


def test_overrides_for_ablations():
    assert resolve_spec(Config(algo="dnper", priority="td")).priority == "td"
    assert resolve_spec(Config(algo="dnper", actor_objective="q1")).actor_objective == "q1"
    uniform = resolve_spec(Config(algo="dnper", replay="uniform"))
    assert uniform.replay == "uniform" and uniform.priority is None and uniform.n_critics == 2
    assert resolve_spec(Config(algo="ddpg", replay="rank")).priority == "td"


def make(algo, n=300, **kw):
    cfg = Config(algo=algo, hidden_sizes=(16, 16), batch_size=8, learning_starts=8, seed=0, **kw)
    spec = resolve_spec(cfg)
    agent = Agent(spec, cfg, 3, np.array([-2.0]), np.array([2.0]))
    buffer = make_replay(spec, cfg, 3, 1, seed=1)
    rng = np.random.default_rng(0)
    for _ in range(n):
        s = rng.normal(size=3).astype(np.float32)
        buffer.add(s, rng.uniform(-2, 2, 1).astype(np.float32), float(-rng.random() * 10), s + 0.1,
                   bool(rng.random() < 0.05))
    return cfg, agent, buffer


@pytest.mark.parametrize("algo", ["ddpg", "per-ddpg", "td3", "dnper"])
def test_buffer_type(algo):
    _, _, buffer = make(algo, n=10)
    assert isinstance(buffer, RankBasedReplay) == (algo in ("per-ddpg", "dnper"))
    assert isinstance(buffer, UniformReplay)


def test_dnper_trace_every_number_recomputed():
    cfg, agent, buffer = make("dnper")
    for _ in range(3):
        agent.update(buffer, beta=0.6)
    before = copy.deepcopy(agent)  # the networks and generator as they are before the traced update
    sampler = copy.deepcopy(buffer)
    out = agent.update(buffer, beta=0.6, trace=True)
    tr = out["trace"]
    idx = tr["indices"]
    n = len(buffer)
    # eq. (12)-(13): the ranks, P(j) and W_j of the batch
    np.testing.assert_array_equal(tr["ranks"], sampler.ranks()[idx])
    np.testing.assert_allclose(tr["probabilities"], rank_probabilities(n, cfg.alpha)[tr["ranks"] - 1])
    np.testing.assert_allclose(tr["weights"], importance_weights(tr["probabilities"], n, 0.6), rtol=1e-6)
    # eq. (8)-(9): y_i = r + gamma (1 - d) Q'_i(s', mu'(s') + N_ti), with the same noise draws
    s, a = torch.from_numpy(buffer.obs[idx]), torch.from_numpy(buffer.action[idx])
    s2, r, d = torch.from_numpy(buffer.next_obs[idx]), buffer.reward[idx], buffer.terminated[idx]
    with torch.no_grad():
        mu2 = before.actor_target(s2)
        eps = torch.randn(2, len(idx), 1, generator=before.generator)
        noise = (eps * cfg.target_noise).clamp(-cfg.target_noise_clip, cfg.target_noise_clip) * 2.0
        a2 = torch.clamp(mu2 + noise, -2.0, 2.0)
        q_next = before.critics_target(s2, a2).numpy()
        q = before.critics(s, a).numpy()
    y1 = r + cfg.gamma * (1 - d) * q_next[0]
    y2 = r + cfg.gamma * (1 - d) * q_next[1]
    np.testing.assert_allclose(tr["y1"], y1, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(tr["y2"], y2, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(tr["y"], np.minimum(y1, y2), rtol=1e-5, atol=1e-5)  # eq. (11)
    np.testing.assert_allclose(tr["q1"], q[0], rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(tr["q2"], q[1], rtol=1e-5, atol=1e-5)
    delta = np.abs(y1 - q[0]) + np.abs(y2 - q[1])  # eq. (10)
    np.testing.assert_allclose(tr["delta"], delta, rtol=1e-4, atol=1e-4)
    np.testing.assert_allclose(tr["priority"], delta + r + cfg.priority_eps, rtol=1e-4, atol=1e-4)  # eq. (14)
    np.testing.assert_allclose(buffer.priority[idx], tr["priority"], rtol=1e-6)  # written back
    # eq. (2), IS-weighted, against the shared target
    expected_loss = np.mean(tr["weights"] * ((tr["y"] - q[0]) ** 2 + (tr["y"] - q[1]) ** 2))
    assert tr["critic_loss"] == pytest.approx(expected_loss, rel=1e-4)
    assert tr["actor_loss"] is not None


def test_per_ddpg_priority_is_abs_td_error():
    cfg, agent, buffer = make("per-ddpg")
    tr = agent.update(buffer, trace=True)["trace"]
    assert tr["y2"] is None and tr["q2"] is None
    np.testing.assert_allclose(tr["priority"], np.abs(tr["y1"] - tr["q1"]) + cfg.priority_eps, rtol=1e-5)
    np.testing.assert_allclose(tr["y"], tr["y1"])


def test_ddpg_trace_has_no_priorities():
    _, agent, buffer = make("ddpg")
    tr = agent.update(buffer, trace=True)["trace"]
    assert tr["priority"] is None and tr["weights"] is None and tr["ranks"] is None


def test_td3_delays_the_actor_and_targets():
    _, agent, buffer = make("td3")
    target_before = copy.deepcopy(agent.actor_target.state_dict())
    first = agent.update(buffer)
    assert "actor_loss" not in first  # update 1: critics only
    for k, v in agent.actor_target.state_dict().items():
        torch.testing.assert_close(v, target_before[k])
    second = agent.update(buffer)
    assert "actor_loss" in second


def test_actor_step_does_not_change_critics():
    _, agent, buffer = make("dnper")
    agent.update(buffer)
    critic = copy.deepcopy(agent.critics.state_dict())
    q_pi = agent.critics(torch.randn(4, 3), agent.actor(torch.randn(4, 3)))
    agent.actor_optimizer.zero_grad()
    (-q_pi.min(0).values.mean()).backward(inputs=agent._actor_params)
    agent.actor_optimizer.step()
    for k, v in agent.critics.state_dict().items():
        torch.testing.assert_close(v, critic[k])


def test_act_is_bounded_and_deterministic_without_noise():
    _, agent, _ = make("dnper", n=1)
    s = np.zeros(3, dtype=np.float32)
    a = agent.act(s)
    assert a.shape == (1,) and np.array_equal(a, agent.act(s))
    assert np.all(np.abs(agent.act(s, np.array([50.0]))) <= 2.0)


def test_a_switch_changes_one_piece():
    """--replay rank on an algorithm without a priority gives it PER's |delta| + eps, not eq. 14: the replay is
    the one piece that changes; --priority says otherwise explicitly."""
    from dnper_edu.config import Config

    assert resolve_spec(Config(algo="td3", replay="rank")).priority == "td"
    assert resolve_spec(Config(algo="ddpg", replay="rank")).priority == "td"
    assert resolve_spec(Config(algo="td3", replay="rank", priority="dnper")).priority == "dnper"
    assert resolve_spec(Config(algo="dnper", replay="uniform")).priority is None
    td3 = resolve_spec(Config(algo="td3", replay="rank"))
    assert (td3.n_critics, td3.policy_delay, td3.actor_objective, td3.target_noise) == (2, 2, "q1", True)


def test_train_records_what_ran(tmp_path):
    import json

    from dnper_edu.cli import main

    run = tmp_path / "td3-rank"
    assert main(["train", "--algo", "td3", "--replay", "rank", "--total-steps", "250", "--learning-starts", "200",
                 "--eval-every", "0", "--eval-episodes", "1", "--quiet", "--out", str(run)]) == 0
    config = json.loads((run / "config.json").read_text())
    assert (config["replay"], config["priority"], config["policy_delay"]) == ("rank", "td", 2)


def test_the_module_table_is_the_algorithms_table():
    """The table at the top of dnper_edu.algorithms says what ALGORITHMS holds (one knowledge, checked)."""
    import dnper_edu.algorithms as algorithms

    rows = [line for line in algorithms.__doc__.splitlines() if line.startswith("| ") and "---" not in line][1:]
    shown = {r.split("|")[1].strip(): [c.strip() for c in r.split("|")[2:-1]] for r in rows}
    assert set(shown) == set(ALGORITHMS)
    for name, spec in ALGORITHMS.items():
        critics, replay, actor, delay, noise = shown[name]
        assert int(critics) == spec.n_critics and int(delay) == spec.policy_delay
        assert replay.startswith("uniform" if spec.replay == "uniform" else "rank-based")
        assert ("eq. 14" in replay) == (spec.priority == "dnper") and ("delta" in replay) == (spec.priority == "td")
        assert ("min" in actor) == (spec.actor_objective == "min")
        assert noise == ("none" if not spec.target_noise else
                         "clipped, one per critic" if spec.independent_target_noise else "clipped, shared")
