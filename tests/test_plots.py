"""The report's figures keep every run readable: a far outlier cuts the axis, a group never does."""

from __future__ import annotations

import numpy as np
import pytest

from dnper_edu.study.plots import band_limits, split_far_outliers
from dnper_edu.study.report import final_returns_figure


def test_one_diverged_run_is_far() -> None:
    # LunarLander's rerun: one PER-DDPG seed ends at -4696.7; the gap to the next (-474.7) is 4222,
    # more than the range of the rest (-474.7 to 268.2, 742.9)
    kept, far = split_far_outliers([245.4, -4696.7, 35.3, -474.7, 268.2, -271.1])
    assert far.tolist() == [-4696.7]
    assert kept.tolist() == [-474.7, -271.1, 35.3, 245.4, 268.2]


def test_a_group_of_failures_is_not_far() -> None:
    # MountainCar: two failed seeds at -99.9 and five do-nothing runs at 0 are results, not outliers
    kept, far = split_far_outliers([93.2, 93.5, -99.9, 93.4, -99.9, 0.0, 0.0, 0.0])
    assert far.size == 0 and kept.size == 8
    # two far values close together are a group too
    assert split_far_outliers([-5000.0, -4990.0, 0.0, 1.0, 2.0])[1].size == 0


def test_far_above_and_too_few() -> None:
    kept, far = split_far_outliers([0.0, 1.0, 2.0, 100.0])
    assert far.tolist() == [100.0] and kept.tolist() == [0.0, 1.0, 2.0]
    # one far value on each side: each is within the range that the other spans, so neither is cut
    assert split_far_outliers([-100.0, 0.0, 1.0, 2.0, 100.0])[1].size == 0
    assert split_far_outliers([0.0, 100.0])[1].size == 0  # two values: neither is "the rest"


def test_band_limits_by_hand() -> None:
    # means 0..10 (range 10); the bands reach -100 and 12: the low band is cut 2.5 below the means,
    # the high one kept at 12; then 5% of the 14.5 between them on each side
    low, high = band_limits(np.array([0.0, 10.0]), np.array([-100.0, 5.0]), np.array([12.0, 11.0]))
    assert low == pytest.approx(-2.5 - 0.725) and high == pytest.approx(12.0 + 0.725)


def test_final_returns_figure_with_a_far_run(tmp_path, monkeypatch) -> None:
    import matplotlib.axes

    limits = []
    set_ylim = matplotlib.axes.Axes.set_ylim
    def recorded(self, *args, **kwargs):
        limits.append(args)
        return set_ylim(self, *args, **kwargs)

    monkeypatch.setattr(matplotlib.axes.Axes, "set_ylim", recorded)
    variants = {"dnper": [{"final_return": v} for v in (245.4, 268.2, 136.7)],
                "per-ddpg": [{"final_return": v} for v in (-271.1, -113.4, -4696.7)]}
    path = final_returns_figure("LunarLanderContinuous-v3", variants, tmp_path, ["dnper", "per-ddpg"])
    assert path.stat().st_size > 10_000
    # the call that cuts the axis: at the others, -271.1 to 268.2, plus 12% of that range
    low, high = [a for a in limits if len(a) == 2][-1]
    assert low == pytest.approx(-271.1 - 0.12 * 539.3) and high == pytest.approx(268.2 + 0.12 * 539.3)


def test_a_run_that_never_got_there_counts_at_its_budget() -> None:
    from dnper_edu.study.report import comparison_table

    def runs(steps, finals):
        return [{"seed": seed, "threshold_step": s, "total_steps": 20_000, "steps": 20_000,
                 "convergence_episode": 30, "episodes": 100, "final_return": f, "mean_eval_return": f,
                 "terminated_share": 0.0} for seed, (s, f) in enumerate(zip(steps, finals, strict=True))]

    # DNPER-DDPG misses the threshold on seed 2; PPO on every seed: both count at the budget, 20 000 steps
    variants = {"dnper": runs([4000, 5000, None, 4000, 6000], [-150.0, -140.0, -210.0, -145.0, -152.0]),
                "ppo": runs([None] * 5, [-1200.0, -1100.0, -1300.0, -1150.0, -1250.0])}
    text, rows = comparison_table("Pendulum-v1", variants, ["ppo"], "t")
    first = rows[0]["threshold_step"]
    assert first["seeds"] == [0, 1, 2, 3, 4]
    assert first["differences"] == pytest.approx([np.log(5), np.log(4), 0.0, np.log(5), np.log(20 / 6)])
    final = rows[0]["final_return"]
    assert final["differences"] == pytest.approx([1050.0, 960.0, 1090.0, 1005.0, 1098.0])
    assert final["verdict"] == "holds" and "| ppo | " in text
