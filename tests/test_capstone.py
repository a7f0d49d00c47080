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


class ActionNotStored(cap.SolutionRankReplay):
    def add(self, obs, action, reward, next_obs, terminated):
        return super().add(obs, np.zeros_like(action), reward, next_obs, terminated)


class TerminalNotStored(cap.SolutionRankReplay):
    def add(self, obs, action, reward, next_obs, terminated):
        return super().add(obs, action, reward, next_obs, False)


class NextStateForState(cap.SolutionRankReplay):
    def add(self, obs, action, reward, next_obs, terminated):
        return super().add(next_obs, action, reward, next_obs, terminated)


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
    (ActionNotStored, "action of the drawn slots"), (TerminalNotStored, "terminated of the drawn slots"),
    (NextStateForState, "obs of the drawn slots"),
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


def targets_with(clip_noise=True, clip_action=True):
    def targets(reward, next_obs, terminated, actor_target, critics_target, gamma, std, clip, generator):
        action = actor_target(next_obs)
        scale, bias = actor_target.action_scale, actor_target.action_bias
        noise = torch.randn(2, *action.shape, generator=generator) * std
        noise = (noise.clamp(-clip, clip) if clip_noise else noise) * scale
        a_next = torch.clamp(action + noise, bias - scale, bias + scale) if clip_action else action + noise
        y_i = reward + gamma * (1.0 - terminated) * critics_target(next_obs, a_next)
        return y_i[0], y_i[1], torch.minimum(y_i[0], y_i[1])

    return targets


def test_the_solution_targets_pass():
    assert cap.check_targets(cap.solution_targets) is True


@pytest.mark.parametrize("wrong", [shared_noise, no_terminal_mask, targets_with(clip_noise=False),
                                   targets_with(clip_action=False)])
def test_wrong_targets_fail(wrong, capsys):
    assert cap.check_targets(wrong) is False
    out = capsys.readouterr().out
    assert "not yet: targets" in out and "differs first" in out


# -- wrong updates --------------------------------------------------------------------------------
def variant(**flags):
    """The solution update with one thing done wrong."""

    def update(nets, batch, config, generator):
        targets = targets_with(not flags.get("noise_unclipped"), not flags.get("action_unclipped"))
        with torch.no_grad():
            y1, y2, y = targets(batch.reward, batch.next_obs, batch.terminated, nets.actor_target,
                                nets.critics_target, config.gamma, config.target_noise, config.target_noise_clip,
                                generator)
        q = nets.critics(batch.obs, batch.action)
        goal = torch.stack([y1, y2]) if flags.get("own_targets") else y
        weights = torch.ones_like(batch.weights) if flags.get("no_weights") else batch.weights
        loss_q = (weights * ((goal - q) ** 2).sum(dim=0)).mean()
        if not flags.get("critic_grads_kept"):
            nets.critic_optimizer.zero_grad()
        loss_q.backward()
        nets.critic_optimizer.step()
        with torch.no_grad():
            delta = (y1 - q[0]).abs() + (y2 - q[1]).abs()
            priority = delta + batch.reward + config.priority_eps
        q_pi = nets.critics(batch.obs, nets.actor(batch.obs))
        loss_pi = -q_pi[0].mean() if flags.get("actor_q1") else -torch.minimum(q_pi[0], q_pi[1]).mean()
        tau = 1 - config.tau if flags.get("tau_swapped") else config.tau

        def soft_update():
            with torch.no_grad():
                for target, source in ((nets.actor_target, nets.actor), (nets.critics_target, nets.critics)):
                    for t, s in zip(target.parameters(), source.parameters(), strict=True):
                        t.mul_(1 - tau).add_(tau * s)

        if flags.get("soft_update_first"):
            soft_update()
        if not flags.get("actor_grads_kept"):
            nets.actor_optimizer.zero_grad()
        loss_pi.backward(inputs=list(nets.actor.parameters()))
        nets.actor_optimizer.step()
        if not flags.get("soft_update_first"):
            soft_update()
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
    ("critic_grads_kept", "update 2: "),  # no critic_optimizer.zero_grad(): gradients accumulate
    ("actor_grads_kept", "update 2: "),  # no actor_optimizer.zero_grad()
    ("noise_unclipped", "y1"),  # the target noise not clipped to +-c
    ("action_unclipped", "y1"),  # the target action not clipped to the action bounds
    ("soft_update_first", "actor_target"),  # the soft update before the actor's step
])
def test_a_wrong_update_fails_where_it_goes_wrong(flag, first, capsys):
    assert cap.check_update(variant(**{flag: True})) is False
    out = capsys.readouterr().out
    assert "not yet: 3 updates in a row" in out and first in out, out
    if flag.endswith("grads_kept"):  # the first update agreed: the message points at what carried over
        assert "update 1 agreed" in out and "a gradient not zeroed?" in out, out


# -- wrong loops ----------------------------------------------------------------------------------
def loop_with(**flags):
    """The solution loop with one decision taken wrong."""

    def loop(kit):
        cfg = kit.config
        episodes, evaluations, episode = [], [], 0
        seed = (lambda k: kit.episode_seed(0)) if flags.get("same_start") else kit.episode_seed
        obs, _ = kit.env.reset(seed=seed(0))
        kit.noise.reset()
        total = 0.0
        for step in range(1, cfg.total_steps + 1):
            if step <= cfg.learning_starts and not flags.get("no_warmup"):
                action = kit.warmup.uniform(kit.low, kit.high).astype(np.float32)
            else:
                action = kit.agent.act(obs, kit.noise())
            next_obs, reward, terminated, truncated, _ = kit.env.step(action)
            stored = terminated or truncated if flags.get("truncation_terminal") else terminated
            kit.buffer.add(obs, action, float(reward), next_obs, stored)
            obs, total = next_obs, total + float(reward)
            if step > cfg.learning_starts if flags.get("late_update") else step >= cfg.learning_starts:
                kit.update(step)
            if (cfg.eval_every and step % cfg.eval_every == 0) or step == cfg.total_steps:
                returns = []
                for i in range(cfg.eval_episodes):
                    e_obs, _ = kit.eval_env.reset(seed=kit.evaluation_seed(0 if flags.get("same_eval") else i))
                    done, e_total = False, 0.0
                    while not done:
                        act = kit.agent.act(e_obs, kit.noise()) if flags.get("eval_noise") else kit.agent.act(e_obs)
                        e_obs, r, term, trunc, _ = kit.eval_env.step(act)
                        e_total, done = e_total + float(r), term or trunc
                    returns.append(e_total)
                evaluations.append((step, float(np.mean(returns))))
            if terminated or truncated:
                episode += 1
                episodes.append((step, total))
                obs, _ = kit.env.reset(seed=seed(episode))
                if not flags.get("no_noise_reset"):
                    kit.noise.reset()
                total = 0.0
        return {"episodes": episodes, "evaluations": evaluations}

    return loop


def test_the_solution_loop_passes():
    assert cap.check_loop(cap.solution_loop) is True
    assert cap.check_loop(loop_with()) is True  # (the wrong versions below differ from this one by one flag)


@pytest.mark.parametrize(("flag", "says"), [
    ("truncation_terminal", "step 200: the stored terminated differs"),  # a time limit stored as terminal
    ("no_noise_reset", "step 201: the stored action differs"),  # the noise never restarts at an episode's start
    ("eval_noise", "step 150: the evaluation gave"),  # evaluation with exploration noise
    ("same_eval", "step 150: the evaluation gave"),  # every evaluation episode from the same start state
    ("same_start", "step 201: the stored obs differs"),  # every training episode from the same start state
    ("no_warmup", "step 1: the stored action differs"),  # no random warm-up
    ("late_update", "step 100: 0 updates after it, the library 1"),  # the first update one step late
])
def test_a_wrong_loop_fails_and_the_check_names_what_differs(flag, says, capsys):
    assert cap.check_loop(loop_with(**{flag: True})) is False
    out = capsys.readouterr().out
    assert out.startswith("not yet: training loop") and says in out, out


def test_training_from_scratch_runs_your_whole_agent():
    config = Config(total_steps=500, learning_starts=200, batch_size=16, hidden_sizes=(16, 16), seed=0,
                    eval_every=250, eval_episodes=1)
    out = cap.train_from_scratch(cap.SolutionRankReplay, cap.solution_update, cap.solution_loop, config)
    assert len(out["episodes"]) == 2 and all(np.isfinite(r) for _, r in out["episodes"])
    assert [step for step, _ in out["evaluations"]] == [250, 500]
