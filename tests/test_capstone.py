"""The capstone's checks accept the solutions and reject each known-wrong version, naming what differs."""

import numpy as np
import pytest
import torch

from dnper_edu.config import Config
from dnper_edu.course import capstone as cap


# -- wrong buffers --------------------------------------------------------------------------------
class IndependentDraws(cap.SolutionRankReplay):
    """Independent uniforms instead of one per segment."""

    def sample(self, batch_size, beta, rng):
        n = self.size
        order = np.lexsort((np.arange(n), -self.priority[:n]))
        cum = np.cumsum(np.arange(1, n + 1, dtype=np.float64) ** -self.alpha)
        u = rng.random(batch_size)
        rank_index = np.minimum(np.searchsorted(cum, u * cum[-1], side="right"), n - 1)
        p = (rank_index + 1.0) ** -self.alpha / cum[-1]
        w = (n * p) ** -beta
        idx = order[rank_index]
        return {"indices": idx, "ranks": rank_index + 1, "probabilities": p, "weights": w / w.max(),
                "obs": self.obs[idx], "action": self.action[idx], "reward": self.reward[idx],
                "next_obs": self.next_obs[idx], "terminated": self.terminated[idx]}


class NoWriteBack(cap.SolutionRankReplay):
    def update_priorities(self, indices, priorities):
        pass


class NewNotAtMax(cap.SolutionRankReplay):
    def add(self, *transition):
        slot = super().add(*transition)
        self.priority[slot] = 0.0
        return slot


class WeightsNotNormalised(cap.SolutionRankReplay):
    def sample(self, batch_size, beta, rng):
        out = super().sample(batch_size, beta, rng)
        out["weights"] = (self.size * out["probabilities"]) ** -beta
        return out


class SIsTheCapacity(cap.SolutionRankReplay):
    """Uses the capacity where S is the number stored (in eq. 12's normaliser and eq. 13)."""

    def sample(self, batch_size, beta, rng):
        size, self.size = self.size, self.capacity
        self.priority[size:] = -np.inf  # the empty slots rank last, but they are counted
        try:
            out = super().sample(batch_size, beta, rng)
        finally:
            self.size = size
        return out


class LastCopyWins(cap.SolutionRankReplay):
    """A slot drawn twice keeps only its last copy's priority."""

    def update_priorities(self, indices, priorities):
        self.priority[indices] = priorities
        self.max_priority = max(self.max_priority, float(priorities.max()))


def test_the_solution_buffer_passes(capsys):
    assert cap.check_replay(cap.SolutionRankReplay) is True


@pytest.mark.parametrize(("wrong", "says"), [
    (IndependentDraws, "batch"), (NoWriteBack, "batch"), (NewNotAtMax, "batch"),
    (WeightsNotNormalised, "W_j"), (SIsTheCapacity, ""), (LastCopyWins, "priorities"),
])
def test_a_wrong_buffer_fails_and_the_check_names_what_differs(wrong, says, capsys):
    assert cap.check_replay(wrong) is False
    out = capsys.readouterr().out
    assert out.startswith("not yet: replay buffer") and says in out


def test_a_stub_buffer_is_not_done_yet(capsys):
    class Stub:
        def __init__(self, *args):
            raise NotImplementedError

    assert cap.check_replay(Stub) is False
    assert "not done yet" in capsys.readouterr().out


# -- wrong targets --------------------------------------------------------------------------------
def shared_noise(reward, next_obs, terminated, actor_target, critics_target, gamma, std, clip, generator):
    action = actor_target(next_obs)
    scale, bias = actor_target.action_scale, actor_target.action_bias
    noise = (torch.randn(1, *action.shape, generator=generator) * std).clamp(-clip, clip) * scale
    a_next = torch.clamp(action + noise, bias - scale, bias + scale).expand(2, *action.shape)
    y_i = reward + gamma * (1.0 - terminated) * critics_target(next_obs, a_next)
    return y_i[0], y_i[1], y_i.min(dim=0).values


def no_terminal_mask(reward, next_obs, terminated, *args):
    return cap.solution_targets(reward, next_obs, torch.zeros_like(terminated), *args)


def test_the_solution_targets_pass():
    assert cap.check_targets(cap.solution_targets) is True


@pytest.mark.parametrize("wrong", [shared_noise, no_terminal_mask])
def test_wrong_targets_fail(wrong, capsys):
    assert cap.check_targets(wrong) is False
    out = capsys.readouterr().out
    assert "not yet: targets" in out and "differs first" in out


# -- wrong updates --------------------------------------------------------------------------------
def variant(**flags):
    """The solution update with one thing done wrong."""

    def update(nets, batch, config, generator):
        with torch.no_grad():
            y1, y2, y = cap.solution_targets(batch.reward, batch.next_obs, batch.terminated, nets.actor_target,
                                             nets.critics_target, config.gamma, config.target_noise,
                                             config.target_noise_clip, generator)
        q = nets.critics(batch.obs, batch.action)
        goal = torch.stack([y1, y2]) if flags.get("own_targets") else y
        weights = torch.ones_like(batch.weights) if flags.get("no_weights") else batch.weights
        loss_q = (weights * ((goal - q) ** 2).sum(dim=0)).mean()
        nets.critic_optimizer.zero_grad()
        loss_q.backward()
        nets.critic_optimizer.step()
        with torch.no_grad():
            delta = (y1 - q[0]).abs() + (y2 - q[1]).abs()
            priority = delta + batch.reward + config.priority_eps
        q_pi = nets.critics(batch.obs, nets.actor(batch.obs))
        loss_pi = -q_pi[0].mean() if flags.get("actor_q1") else -torch.minimum(q_pi[0], q_pi[1]).mean()
        nets.actor_optimizer.zero_grad()
        loss_pi.backward(inputs=list(nets.actor.parameters()))
        nets.actor_optimizer.step()
        tau = 1 - config.tau if flags.get("tau_swapped") else config.tau
        with torch.no_grad():
            for target, source in ((nets.actor_target, nets.actor), (nets.critics_target, nets.critics)):
                for t, s in zip(target.parameters(), source.parameters(), strict=True):
                    t.mul_(1 - tau).add_(tau * s)
        return {"y1": y1, "y2": y2, "y": y, "q1": q[0].detach(), "q2": q[1].detach(),
                "critic_loss": loss_q.item(), "delta": delta, "priority": priority, "actor_loss": loss_pi.item()}

    return update


def test_the_solution_update_passes():
    assert cap.check_update(cap.solution_update) is True


@pytest.mark.parametrize(("flag", "first"), [
    ("own_targets", "critic_loss"),  # each critic regresses to its own y_i instead of y
    ("no_weights", "critic_loss"),  # the IS weights of eq. 13 left out
    ("actor_q1", "actor_loss"),  # TD3's actor on Q1 alone
    ("tau_swapped", "_target"),  # eq. 5-6 with tau and 1 - tau swapped
])
def test_a_wrong_update_fails_where_it_goes_wrong(flag, first, capsys):
    assert cap.check_update(variant(**{flag: True})) is False
    out = capsys.readouterr().out
    assert "not yet: one update" in out and first in out, out


def test_training_from_scratch_runs():
    config = Config(total_steps=500, learning_starts=200, batch_size=16, hidden_sizes=(16, 16), seed=0)
    returns = cap.train_from_scratch(cap.SolutionRankReplay, cap.solution_update, config)
    assert len(returns) == 2 and all(np.isfinite(r) for _, r in returns)
