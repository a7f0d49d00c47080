"""Every exercise check accepts the solution, rejects plausible wrong answers, and waits for a stub."""

import numpy as np
import pytest
import torch

from dnper_edu.course import exercises as ex
from dnper_edu.course import solutions as sol


def stub(*args):
    raise NotImplementedError


# (check, solution, wrong answers a learner might write)
CASES = {
    "soft_update": (ex.check_soft_update, sol.solution_soft_update, [
        lambda t, s, tau: [x.copy_(y) for x, y in zip(t, s, strict=True)],  # the paper's printed eq. 5: a copy
        lambda t, s, tau: [x.mul_(tau).add_((1 - tau) * y) for x, y in zip(t, s, strict=True)],  # tau swapped
        lambda t, s, tau: [x.add_(tau * y) for x, y in zip(t, s, strict=True)],  # forgets (1 - tau)
        lambda t, s, tau: [tau * y + (1 - tau) * x for x, y in zip(t, s, strict=True)],  # not in place
    ]),
    "td_target": (ex.check_td_target, sol.solution_td_target, [
        lambda r, q, d, g: r + g * q,  # the terminal mask ignored
        lambda r, q, d, g: r + (1 - d) * q,  # no discount
        lambda r, q, d, g: (r + g * (1 - d) * q).min(dim=0).values,  # shape (B,) instead of (K, B)
    ]),
    "ou_step": (ex.check_ou_step, sol.solution_ou_step, [
        lambda x, th, sg, dt, mu, e: x - th * x * dt + sg * np.sqrt(dt) * e,  # forgets mu
        lambda x, th, sg, dt, mu, e: x + th * (mu - x) * dt + sg * e,  # forgets sqrt(dt)
        lambda x, th, sg, dt, mu, e: x + th * (mu - x) + sg * np.sqrt(dt) * e,  # forgets dt in the drift
        lambda x, th, sg, dt, mu, e: th * (mu - x) * dt + sg * np.sqrt(dt) * e,  # the increment, not x
    ]),
    "clipped_target": (ex.check_clipped_target, sol.solution_clipped_target, [
        lambda y: y.max(dim=0).values,
        lambda y: y.mean(dim=0),
        lambda y: y[0],
    ]),
    "actor_loss": (ex.check_actor_loss, sol.solution_actor_loss, [
        lambda q: -q[0].mean(),  # TD3's Q1
        lambda q: q.min(dim=0).values.mean(),  # sign: maximises the loss
        lambda q: -q.max(dim=0).values.mean(),
        lambda q: -q.mean(),
    ]),
    "rank_probabilities": (ex.check_rank_probabilities, sol.solution_rank_probabilities, [
        lambda n, a: (1 / np.arange(1, n + 1)) / ((1 / np.arange(1, n + 1)) ** a).sum(),  # the paper's print
        lambda n, a: np.arange(1, n + 1, dtype=float) ** a / (np.arange(1, n + 1, dtype=float) ** a).sum(),
        lambda n, a: np.full(n, 1.0 / n),
    ]),
    "importance_weights": (ex.check_importance_weights, sol.solution_importance_weights, [
        lambda p, n, b: (n * p) ** -b,  # not normalised (the paper's form)
        lambda p, n, b: ((n * p) ** -b) / ((n * p) ** -b).sum(),  # normalised by the sum
        lambda p, n, b: ((len(p) * p) ** -b) / ((len(p) * p) ** -b).max(),  # S = batch size: same after max!
        lambda p, n, b: (p ** -b) / (p ** -b).max() * 0.5,
    ]),
    "beta": (ex.check_beta_schedule, sol.solution_beta, [
        lambda s, t, b0: b0 + s / t * (1 - b0),  # not clamped after total_steps
        lambda s, t, b0: b0,
        lambda s, t, b0: min(1.0, s / t),  # forgets beta0
    ]),
    "td_error": (ex.check_td_error, sol.solution_td_error, [
        lambda y, q: (y.min(dim=0).values - q).abs().sum(dim=0),  # against the shared target
        lambda y, q: (y - q).sum(dim=0),  # no absolute value
        lambda y, q: ((y - q) ** 2).sum(dim=0),
        lambda y, q: (y - q).abs()[0],  # one critic only
    ]),
    "priority": (ex.check_dnper_priority, sol.solution_priority, [
        lambda d, r, e: d + e,  # forgets the reward (PER-DDPG's priority)
        lambda d, r, e: d + r.abs() + e,
        lambda d, r, e: d + r,  # forgets eps
    ]),
    "value_added": (ex.check_value_added, sol.solution_value_added, [
        lambda b, d: float(np.mean(b) - np.mean(d)),  # the sign reversed
        lambda b, d: float(np.sum(d) - np.sum(b)),  # sums: right only when both have as many runs
        lambda b, d: float((np.mean(d) - np.mean(b)) / abs(np.mean(b)) * 100),  # a rate, not a difference
    ]),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_the_solution_is_correct(name, capsys):
    check, solution, _ = CASES[name]
    assert check(solution) is True
    assert "correct" in capsys.readouterr().out


@pytest.mark.parametrize(("name", "i"), [(n, i) for n, c in sorted(CASES.items()) for i in range(len(c[2]))])
def test_a_wrong_answer_is_rejected(name, i, capsys):
    check, _, wrong = CASES[name]
    if name == "importance_weights" and i == 2:
        # S cancels when the weights are divided by their maximum: (S P)^-beta / max = P^-beta / max(P^-beta);
        # this "wrong" S is in fact harmless, and the check rightly accepts it
        assert check(wrong[i]) is True
        return
    with torch.no_grad():
        assert check(wrong[i]) is False
    assert "not yet" in capsys.readouterr().out


@pytest.mark.parametrize("name", sorted(CASES))
def test_a_stub_is_not_done_yet_and_does_not_raise(name, capsys):
    check, _, _ = CASES[name]
    assert check(stub) is False
    assert "not done yet" in capsys.readouterr().out
