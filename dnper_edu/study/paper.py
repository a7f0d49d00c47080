r"""The paper's own numbers (Tables IV to IX), for the reproduction report to set beside ours.

In the paper every comparison has its own five DNPER-DDPG runs ("the method of comparing one by
one"); ``PAPER[env][table][baseline]`` holds ``(baseline runs, DNPER runs, printed summary)``.
Convergence times are in episodes, rewards are the "cumulative reward" after training.

Printed values that do not follow from the runs are kept as printed and flagged in
`ERRATA` (Table VI: DDPG's runs average 1004, not 1192).
"""

from __future__ import annotations

# environment names as in gymnasium 1.x (the paper used gym's Pendulum-v0 and LunarLanderContinuous-v2)
PAPER: dict[str, dict[str, dict[str, tuple[list[float], list[float], float]]]] = {
    "Pendulum-v1": {
        "convergence": {  # Table IV, printed decrease rate (%)
            "ddpg": ([1460, 1450, 1460, 1465, 1480], [410, 400, 420, 430, 400], 71.8),
            "per-ddpg": ([1650, 1680, 1670, 1680, 1600], [500, 520, 530, 520, 500], 69.0),
            "td3": ([4000, 4050, 4080, 4050, 4000], [1000, 990, 1010, 1000, 1050], 75.0),
            "ppo": ([900, 950, 940, 960, 950], [300, 340, 320, 330, 340], 65.3),
        },
        "reward": {  # Table VII, printed value added
            "ddpg": ([-190, -200, -210, -210, -200], [-170, -180, -180, -190, -180], 22),
            "per-ddpg": ([-200, -205, -220, -210, -200], [-185, -190, -180, -188, -190], 20.4),
            "td3": ([-600, -650, -640, -645, -640], [-200, -220, -210, -220, -205], 424),
            "ppo": ([-200, -220, -230, -220, -240], [-160, -170, -160, -165, -150], 61),
        },
    },
    "MountainCarContinuous-v0": {
        "convergence": {  # Table V
            "ddpg": ([450, 430, 460, 450, 440], [230, 240, 260, 240, 250], 45.3),
            "per-ddpg": ([850, 840, 830, 850, 870], [200, 180, 210, 190, 210], 76.7),
            "td3": ([2100, 2150, 2100, 2200, 2250], [500, 520, 510, 530, 530], 76.0),
            "ppo": ([100, 120, 130, 120, 120], [100, 110, 90, 100, 100], 15.3),
        },
        "reward": {  # Table VIII
            "ddpg": ([0, 20, 0, 10, 20], [5, 25, 10, 15, 20], 5),
            "per-ddpg": ([0, 10, 20, 0, 15], [0, 20, 15, 10, 25], 5),
            "td3": ([-5, -10, -5, -8, -10], [-8, 0, -10, -5, 0], 3),
            "ppo": ([-15, 0, -20, -15, -20], [0, 10, 0, 15, 0], 19),
        },
    },
    "LunarLanderContinuous-v3": {
        "convergence": {  # Table VI
            "ddpg": ([1000, 1020, 960, 980, 1060], [320, 310, 320, 300, 290], 74.2),
            "per-ddpg": ([2000, 1900, 2050, 1950, 2100], [700, 780, 750, 800, 750], 62.2),
            "td3": ([2000, 2050, 2080, 1900, 2100], [1000, 1100, 950, 1000, 950], 50.6),
            "ppo": ([1500, 1600, 1550, 1500, 1400], [1100, 1000, 1200, 1000, 1100], 28.5),
        },
        "reward": {  # Table IX
            "ddpg": ([-250, -260, -250, -240, -260], [30, 50, 40, 40, 30], 290),
            "per-ddpg": ([-50, -80, -70, -90, -60], [50, 60, 50, 40, 55], 121),
            "td3": ([-250, -200, -260, -200, -230], [100, 80, 110, 100, 110], 328),
            "ppo": ([-200, -240, -220, -240, -250], [60, 40, 80, 50, 60], 61),  # printed; its runs give 288
        },
    },
}

#: printed numbers that contradict the paper's own runs
ERRATA = {
    ("LunarLanderContinuous-v3", "convergence", "ddpg"): (
        "Table VI prints DDPG's average convergence time as 1192 episodes and the decrease rate as 74.2%; "
        "its five runs (1000, 1020, 960, 980, 1060) average 1004, which gives a decrease rate of 69.3%."
    ),
    ("LunarLanderContinuous-v3", "reward", "ppo"): (
        "Table IX prints a value added of 61 against PPO; its own averages (-230 for PPO, 58 for DNPER-DDPG) "
        "give 288."
    ),
}

#: the paper's training lengths beside ours (Section IV.C; Tables V and VI imply at least their largest
#: convergence episode)
PAPER_BUDGETS = {
    "Pendulum-v1": "5 000 episodes of 200 steps (1 000 000 steps)",
    "MountainCarContinuous-v0": "at least 2 250 episodes (Table V's longest convergence time)",
    "LunarLanderContinuous-v3": "at least 2 100 episodes (Table VI's longest convergence time)",
}

TABLE_NUMBERS = {
    ("Pendulum-v1", "convergence"): "IV", ("MountainCarContinuous-v0", "convergence"): "V",
    ("LunarLanderContinuous-v3", "convergence"): "VI", ("Pendulum-v1", "reward"): "VII",
    ("MountainCarContinuous-v0", "reward"): "VIII", ("LunarLanderContinuous-v3", "reward"): "IX",
}


def decrease_rate(baseline: float, dnper: float) -> float:
    """The paper's "decrease rate" of convergence time, in percent: (T_base - T_dnper) / T_base."""
    return 100.0 * (baseline - dnper) / baseline


def value_added(baseline: float, dnper: float) -> float:
    """The paper's "value added" of cumulative reward: R_dnper - R_base."""
    return dnper - baseline
