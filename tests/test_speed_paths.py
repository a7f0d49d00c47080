"""Every fast path computes the textbook form's numbers bit for bit (speed must not change a run)."""

import numpy as np
import pytest
import torch

from dnper_edu import Config, Trainer
from dnper_edu.networks import Actor, Critics
from dnper_edu.runs import load_checkpoint, read_csv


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


def train_run(tmp_path, name, textbook, **changes):
    config = Config(total_steps=900, learning_starts=200, batch_size=32, hidden_sizes=(32, 32), eval_every=450,
                    eval_episodes=2, log_every=20, checkpoint_every=0, seed=5, **changes)
    trainer = Trainer(config, tmp_path / name)
    trainer.agent.textbook = textbook  # optimizer.zero_grad() / .step() instead of optim.AdamStep
    trainer.run()
    return tmp_path / name


@pytest.mark.parametrize("algo", ["dnper", "per-ddpg", "td3"])
def test_a_run_is_bit_identical_on_the_fast_and_the_textbook_path(tmp_path, algo):
    fast, textbook = train_run(tmp_path, "fast", False, algo=algo), train_run(tmp_path, "textbook", True, algo=algo)
    for name in ("episodes", "updates", "eval"):
        a, b = read_csv(fast / f"{name}.csv"), read_csv(textbook / f"{name}.csv")
        a.pop("wall_time", None), b.pop("wall_time", None)
        for column in a:
            np.testing.assert_array_equal(a[column], b[column], err_msg=f"{name}.csv {column}")
    sa, sb = load_checkpoint(fast / "checkpoint.pt")["agent"], load_checkpoint(textbook / "checkpoint.pt")["agent"]
    for part in ("actor", "critics", "actor_target", "critics_target"):
        for key in sa[part]:
            assert torch.equal(sa[part][key], sb[part][key]), f"{part}.{key}"
    for part in ("actor_optimizer", "critic_optimizer"):
        for index, state in sa[part]["state"].items():
            for key in ("exp_avg", "exp_avg_sq", "step"):
                assert torch.equal(state[key], sb[part]["state"][index][key]), f"{part} {index} {key}"


def test_the_bit_identity_check_fails_on_a_different_step():
    """A fast path that is not the same step (here: Adam with another epsilon) is caught."""
    config = Config(hidden_sizes=(8, 8), batch_size=16, learning_starts=16, seed=1)
    a, b = Trainer(config), Trainer(config)
    b.agent.textbook = True
    b.agent.critic_optimizer.param_groups[0]["eps"] = 1e-7
    for trainer in (a, b):
        trainer.run(steps=40)
    assert not all(torch.equal(x, y) for x, y in zip(a.agent.critics.parameters(), b.agent.critics.parameters(),
                                                       strict=True))
