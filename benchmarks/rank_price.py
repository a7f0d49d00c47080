"""What rank-based replay costs over uniform replay in training, and how much a faster sampler could win back.

Three dnper trainers on Pendulum-v1, side by side in one process, in interleaved rounds (as
``throughput.py``):

* ``uniform``: dnper with uniform replay (no priorities, no importance weights);
* ``rank``: dnper with its default, exact rank-based replay;
* ``rank, sampler free``: dnper as ``rank`` (eq. 14 priorities computed, importance-weighted critic
  loss), but its buffer does no rank work: it draws uniformly, weights every sample 1 and ignores the
  write-back. No sampler can be faster than that, so its ratio to ``uniform`` is the most that any
  rank sampler could reach; the rest of the gap is the algorithm's own work in PyTorch.

Then one more stretch of steps per trainer with the buffer's calls timed: microseconds per
environment step spent in ``add``, ``sample`` and ``update_priorities``.

    python benchmarks/rank_price.py
    python benchmarks/rank_price.py --quick
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch

from common import markdown_table, write_results
from dnper_edu import Config, Trainer
from dnper_edu.replay import Batch, RankBasedReplay, UniformReplay


class SamplerFree(RankBasedReplay):
    """A rank-based buffer that does no rank work: uniform draws, weights of 1, no write-back."""

    def add(self, obs, action, reward, next_obs, terminated) -> int:
        return UniformReplay.add(self, obs, action, reward, next_obs, terminated)

    def sample(self, batch_size: int, beta: float = 1.0) -> Batch:
        return self._gather(self.rng.integers(0, self.size, size=batch_size), weights=self._ones[:batch_size])

    def update_priorities(self, indices: np.ndarray, priorities: np.ndarray) -> None:
        pass


def trainer(label: str, free: bool = False, **changes) -> tuple[str, Trainer]:
    config = Config(algo="dnper", total_steps=10**9, eval_every=0, checkpoint_every=0, **changes)
    t = Trainer(config)
    if free:
        t.buffer = SamplerFree(config.buffer_size, t.buffer.obs_dim, t.buffer.act_dim, config.alpha, config.seed)
        t.buffer._ones = torch.ones(config.batch_size)
    t.run(steps=config.learning_starts + 200)  # fill the buffer past learning_starts, start updating
    return label, t


def timed_calls(t: Trainer, steps: int) -> dict[str, float]:
    """Microseconds per environment step in each of the buffer's three calls, over ``steps`` steps."""
    spent = {"add": 0.0, "sample": 0.0, "update_priorities": 0.0}
    buffer = t.buffer
    for name in spent:
        call = getattr(buffer, name)

        def timed(*args, call=call, name=name):
            start = time.perf_counter()
            out = call(*args)
            spent[name] += time.perf_counter() - start
            return out

        setattr(buffer, name, timed)
    t.run(steps=steps)
    for name in spent:
        delattr(buffer, name)
    return {name: seconds / steps * 1e6 for name, seconds in spent.items()}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--rounds", type=int, default=9)
    parser.add_argument("--chunk", type=int, default=2000)
    args = parser.parse_args()
    rounds, chunk = (2, 100) if args.quick else (args.rounds, args.chunk)
    torch.set_num_threads(1)
    candidates = [trainer("uniform", replay="uniform"), trainer("rank"), trainer("rank, sampler free", free=True)]

    rates: dict[str, list[float]] = {label: [] for label, _ in candidates}
    for r in range(rounds):
        for label, t in candidates:
            start = time.perf_counter()
            t.run(steps=chunk)
            rates[label].append(chunk / (time.perf_counter() - start))
        print(f"round {r + 1}/{rounds}: " + ", ".join(f"{k} {v[-1]:.0f}" for k, v in rates.items()), flush=True)
    calls = {label: timed_calls(t, chunk) for label, t in candidates}

    median = {k: statistics.median(v) for k, v in rates.items()}
    uniform = rates["uniform"]
    per_round = {k: statistics.median([a / b for a, b in zip(v, uniform, strict=True)]) for k, v in rates.items()}
    rows = [[label, f"{median[label]:.0f}", f"{per_round[label]:.2f}",
             *(f"{calls[label][name]:.0f}" for name in ("add", "sample", "update_priorities"))]
            for label in rates]
    table = (f"dnper on Pendulum-v1, steps per second (median of {rounds} interleaved rounds of {chunk} steps), "
             "and microseconds per step in the buffer's calls (one more stretch of "
             f"{chunk} steps each):\n\n")
    table += markdown_table(["replay", "steps/s", "relative to uniform (median per round)", "`add` us",
                             "`sample` us", "`update_priorities` us"], rows)
    write_results("rank_price", {"rounds": rounds, "chunk": chunk, "steps_per_second": rates, "median": median,
                                 "relative_to_uniform": per_round, "call_us_per_step": calls}, table, args.quick)


if __name__ == "__main__":
    main()
