"""Training throughput: environment steps per second, one update per step, on Pendulum-v1.

Candidates run side by side in one process, in interleaved rounds (so a slow minute of the machine
hits all of them alike); each round times ``--chunk`` steps after ``learning_starts``. Reported:
median steps/s over rounds and ratios.

* dnper-edu: ddpg, per-ddpg, td3, dnper with the defaults, and dnper with uniform replay
  (the price of prioritisation);
* Stable-Baselines3 TD3 configured like dnper (same hidden sizes, batch, buffer, learning rate,
  one update per step, policy delay 1), if stable-baselines3 is installed (the ``compare`` extra).

    python benchmarks/throughput.py                   # full: 7 rounds of 2000 steps
    python benchmarks/throughput.py --quick           # a smoke run
    python benchmarks/throughput.py --baseline REV    # also dnper and ddpg at commit REV, in the same rounds:
                                                      # the before/after ratio of a change

With ``--baseline`` the code of commit REV (``common.load_baseline``) trains beside the current code, in
the same process and the same interleaved rounds, and the table adds "now / REV" for dnper and ddpg.
"""

from __future__ import annotations

import argparse
import statistics
import time

import torch

from common import load_baseline, markdown_table, write_results
from dnper_edu import Config, Trainer


class DnperCandidate:
    def __init__(self, label: str, package=None, **changes) -> None:
        self.label = label
        make_config = Config if package is None else package.config.Config
        make_trainer = Trainer if package is None else package.training.Trainer
        self.config = make_config(total_steps=10**9, eval_every=0, checkpoint_every=0, **changes)
        self.trainer = make_trainer(self.config)
        self.trainer.run(steps=self.config.learning_starts + 200)  # fill the buffer, start updating

    def run(self, steps: int) -> float:
        t = time.perf_counter()
        self.trainer.run(steps=steps)
        return steps / (time.perf_counter() - t)


class SB3Candidate:
    def __init__(self, label: str, config: Config) -> None:
        import gymnasium as gym
        from stable_baselines3 import TD3

        self.label = label
        self.model = TD3(
            "MlpPolicy", gym.make(config.env_id), learning_rate=config.critic_lr,
            buffer_size=config.buffer_size, learning_starts=config.learning_starts,
            batch_size=config.batch_size, tau=config.tau, gamma=config.gamma, train_freq=1,
            gradient_steps=1, policy_delay=1, policy_kwargs={"net_arch": list(config.hidden_sizes)},
            seed=config.seed, device="cpu", verbose=0,
        )
        self.model.learn(config.learning_starts + 200)

    def run(self, steps: int) -> float:
        t = time.perf_counter()
        self.model.learn(steps, reset_num_timesteps=False)
        return steps / (time.perf_counter() - t)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--rounds", type=int, default=7)
    parser.add_argument("--chunk", type=int, default=2000)
    parser.add_argument("--baseline", default=None, metavar="REV", help="also run dnper and ddpg at commit REV")
    args = parser.parse_args()
    rounds, chunk = (2, 100) if args.quick else (args.rounds, args.chunk)
    torch.set_num_threads(1)

    candidates = [
        DnperCandidate("ddpg", algo="ddpg"),
        DnperCandidate("per-ddpg", algo="per-ddpg"),
        DnperCandidate("td3", algo="td3"),
        DnperCandidate("dnper", algo="dnper"),
        DnperCandidate("dnper, uniform replay", algo="dnper", replay="uniform"),
    ]
    baseline = None
    if args.baseline:
        baseline = load_baseline(args.baseline)
        candidates += [DnperCandidate(f"dnper at {baseline.sha}", baseline, algo="dnper"),
                       DnperCandidate(f"ddpg at {baseline.sha}", baseline, algo="ddpg")]
    try:
        candidates.append(SB3Candidate("SB3 TD3, configured alike", Config()))
    except ImportError:
        print("stable-baselines3 is not installed (pip install 'dnper-edu[compare]'): skipping it")

    rates: dict[str, list[float]] = {c.label: [] for c in candidates}
    for r in range(rounds):
        for c in candidates:
            rates[c.label].append(c.run(chunk))
        print(f"round {r + 1}/{rounds}: " + ", ".join(f"{k} {v[-1]:.0f}" for k, v in rates.items()))

    median = {k: statistics.median(v) for k, v in rates.items()}
    dnper = median["dnper"]
    rows = [[k, f"{v:.0f}", f"{v / dnper:.2f}"] for k, v in median.items()]
    table = "Environment steps per second on Pendulum-v1 (one update per step; median of "
    table += f"{rounds} rounds of {chunk} steps):\n\n"
    table += markdown_table(["candidate", "steps/s", "relative to dnper"], rows)
    checks = {"dnper rank / dnper uniform": dnper / median["dnper, uniform replay"]}
    if "SB3 TD3, configured alike" in median:
        checks["dnper / SB3 TD3 alike"] = dnper / median["SB3 TD3, configured alike"]
    if baseline is not None:
        for algo in ("dnper", "ddpg"):
            checks[f"{algo} now / at {baseline.sha}"] = median[algo] / median[f"{algo} at {baseline.sha}"]
    table += "\n" + markdown_table(["ratio", "value"], [[k, f"{v:.2f}"] for k, v in checks.items()])
    write_results("throughput", {"rounds": rounds, "chunk": chunk, "baseline": baseline and baseline.sha,
                                 "steps_per_second": rates,
                                 "median": median, "ratios": checks}, table, args.quick)


if __name__ == "__main__":
    main()
