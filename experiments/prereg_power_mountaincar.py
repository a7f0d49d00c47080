"""The error rates that ``experiments/preregistration_mountaincar.md`` quotes, by simulation (run before the runs).

    python experiments/prereg_power_mountaincar.py

On MountainCarContinuous-v0 a run's evaluations either solve the task or keep pushing without arriving (-99.9;
the plan says "doing nothing", its amendment says what is meant), so the ten paired
differences are not normal, and ``verdict_rates`` (normal differences) would misstate the rule's error rates.
This models each run as seeds 0-4 of the committed grid show it: a run that fails has a mean evaluation return
of -97.9 (dnper seed 4); one that solves has 82.5 plus a seed's share N(0, 4.0) (the spread of the nine solved
runs' means between seeds) plus its own N(0, 2.4) (so that two solved runs of a seed differ by SD 3.4, as the
four solved pairs do). Each arm fails with its own probability, independently. The rule is the plan's,
``paired_verdict`` with no claimed size (applied to every simulated experiment by ``verdict_shares``): the
paired 95% t-interval of the ten differences (dnper minus dnper-uniform) above 0, below 0, or neither.
"""

from __future__ import annotations

import numpy as np

from dnper_edu.study.metrics import CANNOT_TELL, DOES_NOT_HOLD, HOLDS, verdict_shares

FAILED, SOLVED, SEED_SD, RUN_SD = -97.9, 82.5, 4.0, 2.4
WORDS = {HOLDS: "pays off", DOES_NOT_HOLD: "costs return", CANNOT_TELL: "no difference shown"}


def rates(p_dnper: float, p_uniform: float, shift: float = 0.0, n: int = 10, trials: int = 20_000,
          seed: int = 0) -> dict[str, float]:
    """How often the rule says each verdict (``paired_verdict``'s names) when dnper fails with probability
    ``p_dnper``, uniform replay with ``p_uniform``, and a solved dnper run scores ``shift`` more than a solved
    uniform one."""
    rng = np.random.default_rng(seed)
    base = SOLVED + rng.normal(0, SEED_SD, size=(trials, n))
    dnper = np.where(rng.random((trials, n)) < p_dnper, FAILED, base + shift + rng.normal(0, RUN_SD, (trials, n)))
    uniform = np.where(rng.random((trials, n)) < p_uniform, FAILED, base + rng.normal(0, RUN_SD, (trials, n)))
    return verdict_shares(dnper - uniform)


SCENARIOS = {
    "no difference, both fail 10%": (0.1, 0.1, 0.0),
    "no difference, neither fails": (0.0, 0.0, 0.0),
    "prioritisation fails 30%, uniform 10%": (0.3, 0.1, 0.0),
    "prioritisation fails 50%, uniform 10%": (0.5, 0.1, 0.0),
    "neither fails, prioritisation 3 lower when solved": (0.0, 0.0, -3.0),
    "both fail 10%, prioritisation 3 lower when solved": (0.1, 0.1, -3.0),
}

if __name__ == "__main__":
    for name, (p_dnper, p_uniform, shift) in SCENARIOS.items():
        r = rates(p_dnper, p_uniform, shift)
        print(f"{name}: " + ", ".join(f"{WORDS[k]} {100 * v:.1f}%" for k, v in r.items()))
