"""Time to solve Pendulum-v1: wall time until a deterministic 10-episode evaluation first reaches -200.

Evaluations every 1000 environment steps (their time counts: it is what a learner waits for),
seeds 0-4, in one process, alternating candidates:

* dnper-edu's ``dnper`` with its defaults;
* Stable-Baselines3 TD3 on the RL Baselines3 Zoo Pendulum-v1 hyperparameters (gamma 0.98, buffer
  200 000, learning_starts 10 000, Gaussian action noise 0.1, lr 1e-3, net [400, 300], batch 256,
  one update per step), if stable-baselines3 is installed (``pip install "dnper-edu[compare]"``).

Both are evaluated by the same function, on the same start states (dnper_edu.evaluation).

The clock starts after the imports. The first training in a process pays one-time costs on top
(torch imports ``torch._dynamo``, about 1 s, the first time a ``torch.optim`` optimiser is built), so
before the timed seeds each candidate trains once, briefly, twice over: the difference between the
two warm-ups is reported as that candidate's one-time cost of a fresh process, and no seed pays it
(before, seed 0 alone did, and set the median).

    python benchmarks/time_to_solve.py
    python benchmarks/time_to_solve.py --quick
"""

from __future__ import annotations

import argparse
import math
import statistics
import time

import numpy as np
import torch

from common import markdown_table, write_results
from dnper_edu import Config, Control, Evaluation, Trainer
from dnper_edu.envs import make_env
from dnper_edu.evaluation import evaluation_seed

THRESHOLD = -200.0


def solve_dnper(seed: int, max_steps: int, eval_every: int) -> dict:
    control = Control()
    t0 = time.perf_counter()
    curve: list[tuple[int, float, float]] = []

    def watch(event) -> None:
        if isinstance(event, Evaluation):
            curve.append((event.step, event.mean_return, time.perf_counter() - t0))
            if event.mean_return >= THRESHOLD:
                control.stop()

    config = Config(algo="dnper", seed=seed, total_steps=max_steps, eval_every=eval_every, checkpoint_every=0)
    Trainer(config, observers=[watch], control=control).run()
    return _result("dnper (defaults)", seed, curve)


def solve_sb3_zoo(seed: int, max_steps: int, eval_every: int) -> dict:
    import gymnasium as gym
    from stable_baselines3 import TD3
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.noise import NormalActionNoise

    eval_env = make_env("Pendulum-v1")
    curve: list[tuple[int, float, float]] = []

    class EvalEvery(BaseCallback):
        def _on_training_start(self) -> None:
            self.t0 = time.perf_counter()

        def _on_step(self) -> bool:
            if self.num_timesteps % eval_every:
                return True
            returns = []
            for i in range(10):
                obs, _ = eval_env.reset(seed=evaluation_seed(seed, i))
                done, total = False, 0.0
                while not done:
                    action, _ = self.model.predict(obs, deterministic=True)
                    obs, reward, terminated, truncated, _ = eval_env.step(action)
                    total += float(reward)
                    done = terminated or truncated
                returns.append(total)
            mean = float(np.mean(returns))
            curve.append((self.num_timesteps, mean, time.perf_counter() - self.t0))
            return mean < THRESHOLD  # stop once solved

    env = gym.make("Pendulum-v1")
    model = TD3(
        "MlpPolicy", env, gamma=0.98, buffer_size=200_000, learning_starts=10_000,
        action_noise=NormalActionNoise(np.zeros(1), 0.1 * np.ones(1)), learning_rate=1e-3,
        train_freq=1, gradient_steps=1, policy_kwargs={"net_arch": [400, 300]}, seed=seed, device="cpu", verbose=0,
    )
    model.learn(max_steps, callback=EvalEvery())
    return _result("SB3 TD3 (RL Zoo hyperparameters)", seed, curve)


def warm_up_dnper() -> float:
    """Seconds of one short dnper training (1 000 random steps, 100 updates, one evaluation)."""
    t0 = time.perf_counter()
    Trainer(Config(algo="dnper", total_steps=1100, eval_every=1000, checkpoint_every=0)).run()
    return time.perf_counter() - t0


def warm_up_sb3() -> float:
    """Seconds of one short SB3 TD3 training (100 random steps, 100 updates)."""
    import gymnasium as gym
    from stable_baselines3 import TD3

    t0 = time.perf_counter()
    TD3("MlpPolicy", gym.make("Pendulum-v1"), learning_starts=100, seed=0, device="cpu", verbose=0).learn(200)
    return time.perf_counter() - t0


def _result(label: str, seed: int, curve: list[tuple[int, float, float]]) -> dict:
    hit = next((c for c in curve if c[1] >= THRESHOLD), None)
    return {"candidate": label, "seed": seed, "solved": hit is not None,
            "step": hit[0] if hit else None, "seconds": hit[2] if hit else None, "curve": curve}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    torch.set_num_threads(1)
    seeds, max_steps, eval_every = ([0], 1500, 500) if args.quick else ([0, 1, 2, 3, 4], 30_000, 1000)
    runners, warm_ups = [solve_dnper], {"dnper (defaults)": warm_up_dnper}
    try:
        import stable_baselines3  # noqa: F401

        runners.append(solve_sb3_zoo)
        warm_ups["SB3 TD3 (RL Zoo hyperparameters)"] = warm_up_sb3
    except ImportError:
        print("stable-baselines3 is not installed (pip install 'dnper-edu[compare]'): dnper only")
    one_time = {}
    for label, warm_up in warm_ups.items():
        first, second = warm_up(), warm_up()
        one_time[label] = first - second
        print(f"{label}: warm-up {first:.2f} s, again {second:.2f} s", flush=True)
    results = []
    for seed in seeds:
        for run in runners:
            results.append(run(seed, max_steps, eval_every))
            r = results[-1]
            print(f"{r['candidate']} seed {seed}: solved={r['solved']} step={r['step']} seconds={r['seconds']}",
                  flush=True)

    rows, medians = [], {}
    for label in dict.fromkeys(r["candidate"] for r in results):
        mine = [r for r in results if r["candidate"] == label]
        # a seed that never reaches the threshold counts as infinitely slow: the median needs half to solve
        secs = [r["seconds"] if r["solved"] else math.inf for r in mine]
        median = statistics.median(secs)
        medians[label] = None if math.isinf(median) else median
        rows.append([
            label,
            " ".join("not reached" if not r["solved"] else f"{r['seconds']:.1f} s (step {r['step']})" for r in mine),
            "-" if medians[label] is None else f"{medians[label]:.1f} s",
        ])
    table = (f"Time to solve Pendulum-v1 (first deterministic 10-episode evaluation at {THRESHOLD:.0f} or better, "
             f"evaluations every {eval_every} steps, at most {max_steps} steps), seeds {seeds}:\n\n")
    table += markdown_table(["candidate", "per seed", "median (not reached counts as infinitely slow)"], rows)
    table += ("\nOne-time cost of the first training in a fresh process (paid before the timed seeds; the "
              "first short warm-up minus the second, candidates in this order: what torch loads once is paid "
              "by the first): "
              + ", ".join(f"{label} {seconds:.1f} s" for label, seconds in one_time.items()) + ".\n")
    ratio = None
    values = list(medians.values())
    if len(values) == 2 and None not in values:
        ratio = values[0] / values[1]
        table += f"\nRatio of medians, dnper / SB3 Zoo TD3: {ratio:.2f}.\n"
    write_results("time_to_solve", {"results": results, "medians": medians, "ratio": ratio, "one_time_s": one_time},
                  table, args.quick)


if __name__ == "__main__":
    main()
