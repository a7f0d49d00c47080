"""What rank-based replay costs over uniform replay in training, and how much a faster sampler could win back.

Three dnper trainers on Pendulum-v1, side by side in one process, in interleaved rounds (as
``throughput.py``):

* ``uniform``: dnper with uniform replay (no priorities, no importance weights);
* ``rank``: dnper with its default, exact rank-based replay;
* ``sampler-free rank``: dnper as ``rank`` (eq. 14 priorities computed, importance-weighted critic
  loss), but its buffer does no rank work: it draws uniformly, weights every sample 1 and ignores the
  write-back. No sampler can be faster than that, so its ratio to ``uniform`` is the most that any
  rank sampler could reach; the rest of the gap is the algorithm's own work in PyTorch.

Every round also times the buffer's three calls (``add``, ``sample``, ``update_priorities``), so the
time per step splits into what the buffer spends and what the rest of the step spends, from one
measurement. The buffer is full before the first round (10 000 steps of warm-up each).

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


CALLS = ("add", "sample", "update_priorities")


class Candidate:
    """One dnper trainer whose buffer's calls are timed (about 1 us per call for the timing itself)."""

    def __init__(self, label: str, warm_up: int | None, free: bool = False, **changes) -> None:
        self.label = label
        config = Config(algo="dnper", total_steps=10**9, eval_every=0, checkpoint_every=0, **changes)
        self.trainer = Trainer(config)
        if free:
            buffer = self.trainer.buffer
            self.trainer.buffer = SamplerFree(config.buffer_size, buffer.obs_dim, buffer.act_dim, config.alpha,
                                              config.seed)
            self.trainer.buffer._ones = torch.ones(config.batch_size)
        self.trainer.run(steps=warm_up or config.buffer_size)  # a full buffer, as training has most of the time
        self.spent = dict.fromkeys(CALLS, 0.0)
        for name in CALLS:
            setattr(self.trainer.buffer, name, self._timed(name, getattr(self.trainer.buffer, name)))

    def _timed(self, name: str, call):
        def timed(*args, **kwargs):
            start = time.perf_counter()
            try:
                return call(*args, **kwargs)
            finally:
                self.spent[name] += time.perf_counter() - start

        return timed

    def run(self, steps: int) -> dict[str, float]:
        """Microseconds per environment step over ``steps`` steps: in total and in each buffer call."""
        self.spent = dict.fromkeys(CALLS, 0.0)
        start = time.perf_counter()
        self.trainer.run(steps=steps)
        total = time.perf_counter() - start
        return {"total": total / steps * 1e6, **{k: v / steps * 1e6 for k, v in self.spent.items()}}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--rounds", type=int, default=9)
    parser.add_argument("--chunk", type=int, default=2000)
    args = parser.parse_args()
    rounds, chunk, warm_up = (2, 100, 1200) if args.quick else (args.rounds, args.chunk, None)
    torch.set_num_threads(1)
    candidates = [Candidate("uniform", warm_up, replay="uniform"), Candidate("rank", warm_up),
                  Candidate("sampler-free rank", warm_up, free=True)]

    us: dict[str, list[dict[str, float]]] = {c.label: [] for c in candidates}
    for r in range(rounds):
        for c in candidates:
            us[c.label].append(c.run(chunk))
        print(f"round {r + 1}/{rounds}: "
              + " | ".join(f"{k} {1e6 / v[-1]['total']:.0f} steps/s" for k, v in us.items()), flush=True)

    def median(label: str, key: str) -> float:
        return statistics.median(row[key] for row in us[label])

    def relative(label: str, to: str) -> float:  # median over rounds of the ratio of steps/s in one round
        return statistics.median(b["total"] / a["total"] for a, b in zip(us[label], us[to], strict=True))

    rows = []
    for label in us:
        in_calls = statistics.median(sum(row[k] for k in CALLS) for row in us[label])
        outside = statistics.median(row["total"] - sum(row[k] for k in CALLS) for row in us[label])
        rows.append([label, f"{1e6 / median(label, 'total'):.0f}", f"{relative(label, 'uniform'):.2f}",
                     f"{median(label, 'total'):.0f}", f"{in_calls:.0f}", f"{outside:.0f}"])
    table = (f"dnper on Pendulum-v1 with a full buffer, {rounds} interleaved rounds of {chunk} steps (medians over "
             "rounds). Microseconds per environment step, in total and in the buffer's three calls "
             "(`add`, `sample`, `update_priorities`):\n\n")
    table += markdown_table(["replay", "steps/s", "relative to uniform (per round)", "us per step",
                             "in the buffer's calls", "outside them"], rows)
    table += ("\nThe buffer's calls one by one, us per step (rank-based replay's `sample` includes storing the "
              "write-back and the new transition, which wait for the draw; `update_priorities` is then the "
              "check that keeps the write-back):\n\n")
    table += markdown_table(["replay", *(f"`{k}`" for k in CALLS)],
                            [[label, *("-" if median(label, k) < 0.05 else f"{median(label, k):.0f}" for k in CALLS)]
                             for label in us])
    steady = relative("sampler-free rank", "rank")
    table += f"\nSampler-free rank against rank, in the same round: {steady:.2f}x (median per round).\n"
    write_results("rank_price", {"rounds": rounds, "chunk": chunk, "us_per_step": us,
                                 "sampler_free_over_rank": steady}, table, args.quick)


if __name__ == "__main__":
    main()
