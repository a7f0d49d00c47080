"""What a learner reads is what trains: `Agent.update` calls the functions the chapters teach, one per
equation, and nothing else computes those equations. Each is patched in turn, and the update must
call it and change with it."""

import numpy as np
import pytest
import torch

import dnper_edu.algorithms as algorithms
import dnper_edu.losses as losses
import dnper_edu.priority as priority
import dnper_edu.replay as replay
import dnper_edu.targets as targets
from dnper_edu import Config, Trainer
from dnper_edu.networks import Actor, Critics

from .conftest import tiny

#: equation -> (module the chapters import it from, function name)
TAUGHT = {
    "eq. 2": (losses, "critic_loss"),
    "eq. 3, 8, 9": (targets, "td_target"),
    "eq. 4": (losses, "actor_loss"),
    "eq. 5-6": (targets, "soft_update"),
    "eq. 8-9 noise": (targets, "target_actions"),
    "eq. 10": (targets, "td_error"),
    "eq. 11": (targets, "clipped_target"),
    "eq. 14": (priority, "dnper_priority"),
}


def updated(algo="dnper"):
    """A trainer past its warm-up, and the numbers of its next update."""
    trainer = Trainer(tiny(algo=algo, total_steps=2000, learning_starts=200))
    trainer.run(steps=260)
    return trainer


def one_update(trainer):
    """The numbers an update produces: both losses, the priorities written back, the target actor."""
    out = trainer.agent.update(trainer.buffer, 0.5, trace=True)
    tr = out["trace"]
    return (out["critic_loss"], tr["actor_loss"], tr["priority"],
            [p.detach().clone() for p in trainer.agent.actor_target.parameters()])


def same(a, b):
    return (a[0] == b[0] and a[1] == b[1] and np.array_equal(a[2], b[2])
            and all(torch.equal(x, y) for x, y in zip(a[3], b[3], strict=True)))


@pytest.mark.parametrize("equation", list(TAUGHT))
def test_the_update_calls_the_taught_function_of(equation, monkeypatch):
    module, name = TAUGHT[equation]
    taught = getattr(module, name)
    assert getattr(algorithms, name) is taught, f"{name}: the agent must call the taught function"
    reference, patched = updated(), updated()  # two identical trainers (same seed, same steps)
    calls = []

    def changed(*args, **kwargs):  # the taught function, then a visible change of its result
        calls.append(name)
        result = taught(*args, **kwargs)
        if result is None:  # soft_update works in place: move the targets a little further
            with torch.no_grad():
                for p in args[0]:
                    p.add_(1e-3)
            return None
        return result * 2 + 0.5

    expected = one_update(reference)
    monkeypatch.setattr(algorithms, name, changed)
    got = one_update(patched)
    assert calls, f"the update never called {name}"
    assert not same(got, expected), f"changing {name} changed nothing in the update"


def test_per_ddpg_calls_the_taught_td_priority(monkeypatch):
    assert algorithms.td_priority is priority.td_priority
    calls = []
    monkeypatch.setattr(algorithms, "td_priority",
                        lambda delta, eps: calls.append(1) or priority.td_priority(delta, eps))
    one_update(updated("per-ddpg"))
    assert calls


def test_the_buffer_weights_by_the_taught_eq_13(monkeypatch):
    trainer = updated()
    batch = trainer.buffer.sample(8, 0.5)
    np.testing.assert_array_equal(batch.weights.numpy(),
                                  replay.importance_weights(batch.probabilities, trainer.buffer.size, 0.5)
                                  .astype(np.float32))
    monkeypatch.setattr(replay, "importance_weights", lambda p, n, beta: np.full_like(p, 0.25))
    assert (trainer.buffer.sample(8, 0.5).weights.numpy() == 0.25).all()


def test_the_drawn_probabilities_are_the_taught_eq_12():
    trainer = updated()
    buffer = trainer.buffer
    batch = buffer.sample(16, 0.5)
    assert (batch.probabilities == replay.rank_probabilities(buffer.size, buffer.alpha, batch.ranks)).all()


def test_networks_forward_equals_their_modules():
    gen = torch.Generator().manual_seed(0)
    actor = Actor(3, np.array([-2.0]), np.array([2.0]), (16, 16), generator=gen)
    critics = Critics(3, 1, 2, (16, 16), generator=gen)
    obs, action = torch.randn(7, 3), torch.randn(7, 1)
    textbook = actor.action_bias + actor.action_scale * torch.tanh(actor.net(obs))
    assert torch.equal(actor(obs), textbook)
    x = torch.cat([obs, action], dim=-1).expand(2, 7, -1)
    for i, layer in enumerate(critics.layers):
        x = layer(x) if i == len(critics.layers) - 1 else torch.relu(layer(x))
    assert torch.equal(critics(obs, action), x.squeeze(-1))


def test_the_agent_module_has_one_update_path():
    import inspect

    source = inspect.getsource(algorithms)
    assert "textbook" not in source and "_fused_adam" not in source
    assert sum(1 for line in source.splitlines() if line.strip().startswith("def update(")) == 1


def test_a_run_with_the_sorted_sampler_is_the_same_run(tmp_path):
    """The one data structure that is compiled (the rank order) trains exactly as the textbook sort."""
    from dnper_edu.runs import read_csv

    runs = {}
    for sampler in ("indexed", "sorted"):
        config = Config(total_steps=900, learning_starts=200, batch_size=32, hidden_sizes=(32, 32), eval_every=450,
                        eval_episodes=2, log_every=20, checkpoint_every=0, seed=5, rank_sampler=sampler)
        Trainer(config, tmp_path / sampler).run()
        runs[sampler] = {name: read_csv(tmp_path / sampler / f"{name}.csv") for name in ("episodes", "updates", "eval")}
    for name, table in runs["indexed"].items():
        for column, values in table.items():
            if column != "wall_time":
                np.testing.assert_array_equal(values, runs["sorted"][name][column], err_msg=f"{name}.csv {column}")
