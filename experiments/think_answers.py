"""The measurements behind the expected outcomes of the chapters' "think" exercises
(`dnper_edu/course/think.md`, the site's Solutions page).

Each answer runs what its exercise asks for, with the chapter's own code: the functions a chapter
defines (Chapter 2's ``measure_bias``, Chapter 3's ``updates_to_learn``, Chapter 6's ``train`` and
``goal_share``) are read from the notebook, so the answer and the chapter cannot drift apart.

    python experiments/think_answers.py 1.4 2.3 3.4 3.5 6.1 6.2 6.3 6.4   # prints each answer's numbers
    python experiments/think_answers.py 6.2 --seeds 0-2

It prints; it writes nothing. Full budgets (the chapters' full mode); about 30 minutes for all of them
on one core.
"""

from __future__ import annotations

import argparse
import ast
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))
os.environ.pop("DNPER_EDU_QUICK", None)  # the chapters' full budgets


def chapter_functions(notebook: str, names: set[str], namespace: dict) -> dict:
    """Define the named functions of a chapter's code cells (and the cells' imports) in ``namespace``;
    nothing else of the chapter runs."""
    import nbformat

    nb = nbformat.read(ROOT / "notebooks" / notebook, as_version=4)
    found: set[str] = set()
    for cell in nb.cells:
        if cell.cell_type != "code":
            continue
        tree = ast.parse(cell.source)
        keep = [node for node in tree.body if isinstance(node, ast.Import | ast.ImportFrom)
                or (isinstance(node, ast.FunctionDef) and node.name in names)]
        found |= {node.name for node in keep if isinstance(node, ast.FunctionDef)}
        exec(compile(ast.Module(body=keep, type_ignores=[]), notebook, "exec"), namespace)
    missing = names - found
    if missing:
        raise SystemExit(f"{notebook} defines no {sorted(missing)}: update experiments/think_answers.py")
    return namespace


def first_step_at(trainer, threshold: float) -> int | None:
    from dnper_edu import read_run

    run = read_run(trainer.run_dir.path)
    hits = [int(s) for s, r in zip(run.eval["step"], run.eval["mean_return"], strict=True) if r >= threshold]
    return hits[0] if hits else None


def answer_1_4(seeds: list[int]) -> None:
    """Chapter 1, exercise 4: OU against Gaussian exploration at equal stationary spread (and at equal sigma)."""
    import tempfile

    from dnper_edu import Config, Trainer

    for label, changes in [("OU sigma 0.2 (the chapter)", {}),
                           ("Gaussian sigma 0.38 (equal spread)", {"noise": "gaussian", "noise_sigma": 0.38}),
                           ("Gaussian sigma 0.2 (equal sigma)", {"noise": "gaussian", "noise_sigma": 0.2})]:
        finals, firsts = [], []
        for seed in seeds:
            config = Config(algo="ddpg", env_id="Pendulum-v1", seed=seed, total_steps=10_000, eval_every=1_000,
                            eval_episodes=10, learning_starts=1_000, checkpoint_every=0, **changes)
            trainer = Trainer(config, Path(tempfile.mkdtemp()) / "run")
            result = trainer.run()
            finals.append(result.final_eval.mean_return)
            firsts.append(first_step_at(trainer, -200.0))
        print(f"1.4 {label:36s} final " + ", ".join(f"{f:.1f}" for f in finals)
              + f" | first step at -200: {firsts}")


def answer_2_3(seeds: list[int]) -> None:
    """Chapter 2, exercise 3: put target smoothing, then the min-actor, back onto the twin critics."""
    from dnper_edu import Config

    ns = chapter_functions("02_twin_critics.ipynb", {"measure_bias"}, {})
    for seed in seeds:
        base = dict(seed=seed, total_steps=12_000, eval_every=1_000, eval_episodes=5, learning_starts=1_000,
                    checkpoint_every=0)
        twin = Config(algo="dnper", replay="uniform", actor_objective="q1", target_noise=0.0, **base)
        for label, config in [("twin critics (the chapter)", twin),
                              ("+ target smoothing 0.2", twin.replace(target_noise=0.2)),
                              ("+ actor on min (dnper, uniform)", twin.replace(target_noise=0.2,
                                                                               actor_objective="min"))]:
            points = ns["measure_bias"](config)
            half = len(points) // 2
            q1, qmin = points[half:, 1] - points[half:, 3], points[half:, 2] - points[half:, 3]
            print(f"2.3 seed {seed} {label:34s} bias over the second half: Q1 {q1.mean():+.2f}, "
                  f"min(Q1, Q2) {qmin.mean():+.2f}; true value at the end {points[-1, 3]:.1f}")


def answer_3_4() -> None:
    """Chapter 3, exercise 4: the two ends of alpha."""
    from dnper_edu.replay import importance_weights, rank_probabilities

    p0 = rank_probabilities(10_000, 0.0)
    w0 = importance_weights(p0[:64], 10_000, 1.0)
    print(f"3.4 alpha 0: P(j) from {p0.min():.6f} to {p0.max():.6f} (1/S = {1 / 10_000}); "
          f"weights {w0.min():.3f}..{w0.max():.3f}")
    for alpha in (0.7, 1.0):
        p = rank_probabilities(10_000, alpha)
        print(f"3.4 alpha {alpha}: top 1% of 10 000 ranks take {p[:100].sum():.1%} of the draws, rank 1 {p[0]:.2%}")


def answer_3_5(seeds: list[int]) -> None:
    """Chapter 3, exercise 5: alpha in the Blind Cliffwalk."""
    ns = chapter_functions("03_prioritized_replay.ipynb", {"cliffwalk_memory", "updates_to_learn"}, {})
    from dnper_edu.replay import RankBasedReplay

    ns["RankBasedReplay"] = RankBasedReplay
    uniform = [ns["updates_to_learn"](10, "uniform", seed) for seed in seeds]
    print(f"3.5 n = 10, uniform: {uniform} (median {np.median(uniform):.0f})")
    for alpha in (0.0, 0.4, 0.7, 1.0):
        counts = [ns["updates_to_learn"](10, "rank", seed, alpha=alpha) for seed in seeds]
        print(f"3.5 n = 10, rank-based alpha {alpha}: {counts} (median {np.median(counts):.0f})")


def answer_6_1() -> None:
    """Chapter 6, exercise 1: the trap in numbers."""
    import gymnasium as gym

    env = gym.make("MountainCarContinuous-v0")
    for a in (0.0, 1.0):
        obs, _ = env.reset(seed=0)
        total, steps, done, highest = 0.0, 0, False, -2.0
        while not done:
            obs, reward, terminated, truncated, _ = env.step(np.array([a], dtype=np.float32))
            total, steps, done, highest = total + reward, steps + 1, terminated or truncated, max(highest, obs[0])
        print(f"6.1 action {a:+.0f} every step: return {total:.1f} over {steps} steps, goal reached {terminated}, "
              f"highest position {highest:.2f} (the goal is at 0.45)")


def _chapter6(seed: int) -> dict:
    """Chapter 6's ``train`` and ``goal_share``; its ``train`` fixes seed 0, so other seeds go in
    through the ``Config`` it calls."""
    from dnper_edu import Config

    ns = chapter_functions("06_beyond_pendulum.ipynb", {"goal_share", "train"}, {})
    ns["Config"] = lambda **settings: Config(**(settings | {"seed": seed}))
    return ns


def _mountaincar(label: str, seeds: list[int], **changes) -> None:
    for seed in seeds:
        history: list = []
        trainer = _chapter6(seed)["train"]("MountainCarContinuous-v0", 30_000, history, **changes)
        reached = sum(r > 50 for r in trainer.episode_returns)
        late = [h for h in history if h[0] >= 15_000 and h[1] > 0]
        share = np.mean([h[3] for h in late]) if late else float("nan")
        buffer_share = np.mean([h[2] for h in late]) if late else float("nan")
        print(f"{label} seed {seed}: reached the goal in {reached} of {len(trainer.episode_returns)} training "
              f"episodes; final evaluation {trainer.last_eval.mean_return:.1f}; in the second half, goal "
              f"transitions were {buffer_share:.2%} of the buffer and got {share:.1%} of the replay probability")


def answer_6_2(seeds: list[int]) -> None:
    """Chapter 6, exercise 2: Gaussian noise of OU sigma 0.5's stationary spread on MountainCar."""
    _mountaincar("6.2 OU sigma 0.5 (the chapter)", seeds, noise_sigma=0.5)
    _mountaincar("6.2 Gaussian sigma 0.95", seeds, noise="gaussian", noise_sigma=0.95)


def answer_6_3(seeds: list[int]) -> None:
    """Chapter 6, exercise 3: DNPER-DDPG with |delta| + eps as its priority on MountainCar."""
    _mountaincar("6.3 priority td, OU sigma 0.5", seeds, noise_sigma=0.5, priority="td")


def answer_6_4(seeds: list[int]) -> None:
    """Chapter 6, exercise 4: a buffer of 100 000 on LunarLander."""
    for buffer_size in (10_000, 100_000):
        for seed in seeds:
            trainer = _chapter6(seed)["train"]("LunarLanderContinuous-v3", 60_000, buffer_size=buffer_size)
            print(f"6.4 buffer {buffer_size} seed {seed}: last 20 training episodes "
                  f"{np.mean(trainer.episode_returns[-20:]):.1f}, final evaluation {trainer.last_eval.mean_return:.1f}")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("answers", nargs="+", choices=["1.4", "2.3", "3.4", "3.5", "6.1", "6.2", "6.3", "6.4"])
    parser.add_argument("--seeds", default="0", help="e.g. 0-2 or 0,3 (default 0, the chapters' seed)")
    args = parser.parse_args()
    if "-" in args.seeds:
        lo, hi = (int(x) for x in args.seeds.split("-"))
        seeds = list(range(lo, hi + 1))
    else:
        seeds = [int(x) for x in args.seeds.split(",")]
    runs = {"1.4": lambda: answer_1_4(seeds), "2.3": lambda: answer_2_3(seeds), "3.4": answer_3_4,
            "3.5": lambda: answer_3_5(seeds), "6.1": answer_6_1, "6.2": lambda: answer_6_2(seeds),
            "6.3": lambda: answer_6_3(seeds), "6.4": lambda: answer_6_4(seeds)}
    for key in args.answers:
        start = time.perf_counter()
        runs[key]()
        print(f"({key}: {time.perf_counter() - start:.0f} s)", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
