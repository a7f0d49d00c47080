"""Rank-based sampler speed on the path training takes: add one transition, sample 64, write 64 back.

For N = 10^4, 10^5, 10^6 stored transitions (a full buffer, so every add overwrites the oldest), the
default sampler (`RankBasedReplay`, an incrementally kept exact order) against the textbook one
(`SortedRankReplay`, a sort before every batch), both exact. Rounds alternate between the
samplers; each round times every batch; the table gives the median over rounds of each round's median
(the typical batch) and of each round's mean (which includes the occasional fold of the changes).

It also counts how often a new transition is drawn in its first 200 steps under both samplers on the
same sequence: an approximate order (the previous default re-sorted every N/100 batches) replayed
new transitions about 3.5 times too often; an exact one must match the reference.

    python benchmarks/sampler.py           # full, about 3 minutes
    python benchmarks/sampler.py --quick
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch

from common import markdown_table, write_results
from dnper_edu.replay import RankBasedReplay, SortedRankReplay

BATCH = 64
OBS = np.zeros(3, np.float32)
ACT = np.zeros(1, np.float32)


def full_buffer(cls: type, n: int, seed: int = 0) -> SortedRankReplay:
    """A full buffer with random priorities (eq. 14 priorities can be negative)."""
    buffer = cls(n, 3, 1, alpha=0.7, seed=seed)
    rng = np.random.default_rng(seed)
    state = buffer.state_dict()  # filled through a checkpoint, the public way in
    state.update(size=n, pos=0, data=torch.from_numpy(rng.normal(size=buffer.data.shape).astype(np.float32)),
                 priority=torch.from_numpy(rng.normal(size=n)))
    buffer.load_state_dict(state)
    return buffer


def time_steps(buffer: SortedRankReplay, steps: int, rng: np.random.Generator) -> list[float]:
    """Seconds per training-like step: add one transition, sample a batch, write its priorities."""
    new = rng.normal(size=(steps, BATCH))
    times = []
    for i in range(steps):
        t = time.perf_counter()
        buffer.add(OBS, ACT, -1.0, OBS, False)
        batch = buffer.sample(BATCH, beta=0.5)
        buffer.update_priorities(batch.indices, new[i])
        times.append(time.perf_counter() - t)
    return times


def new_transition_draws(cls: type, n: int, steps: int, window: int = 200, seed: int = 3) -> float:
    """Mean number of draws of a transition in its first ``window`` steps after it was added
    (over the transitions added in the first ``steps - window`` steps)."""
    buffer = full_buffer(cls, n, seed)
    rng = np.random.default_rng(seed)
    born = np.full(n, -1)
    draws = np.zeros(n, dtype=np.int64)
    counted: list[int] = []
    for step in range(steps):
        slot = buffer.pos
        if born[slot] >= 0:
            counted.append(int(draws[slot]))  # the transition it overwrites is done (n >= steps: never here)
        buffer.add(OBS, ACT, -1.0, OBS, False)
        born[slot], draws[slot] = step, 0
        batch = buffer.sample(BATCH, beta=0.5)
        young = (born[batch.indices] >= 0) & (step - born[batch.indices] < window)
        np.add.at(draws, batch.indices[young], 1)
        buffer.update_priorities(batch.indices, rng.normal(size=BATCH))
    old_enough = (born >= 0) & (born <= steps - window)
    return float(np.mean(counted + draws[old_enough].tolist()))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--rounds", type=int, default=7)
    args = parser.parse_args()
    sizes = [10**3, 10**4] if args.quick else [10**4, 10**5, 10**6]
    rounds = 2 if args.quick else args.rounds
    results, rows = [], []
    for n in sizes:
        samplers = [("default: indexed (RankBasedReplay)", RankBasedReplay)]
        if n <= 10**5:
            samplers.append(("reference: sort every batch (SortedRankReplay)", SortedRankReplay))
        buffers = {label: full_buffer(cls, n) for label, cls in samplers}
        steps = {label: (200 if args.quick else 3000) if cls is RankBasedReplay else (50 if n > 10**4 else 300)
                 for label, cls in samplers}
        medians: dict[str, list[float]] = {label: [] for label, _ in samplers}
        means: dict[str, list[float]] = {label: [] for label, _ in samplers}
        rng = np.random.default_rng(1)
        for label, _ in samplers:
            time_steps(buffers[label], 20, rng)  # warm up
        for _ in range(rounds):  # interleaved: a slow minute of the machine hits both samplers
            for label, _ in samplers:
                times = time_steps(buffers[label], steps[label], rng)
                medians[label].append(statistics.median(times) * 1e6)
                means[label].append(statistics.fmean(times) * 1e6)
        for label, _ in samplers:
            median, mean = statistics.median(medians[label]), statistics.median(means[label])
            results.append({"n": n, "sampler": label, "rounds": rounds, "steps_per_round": steps[label],
                            "median_us": median, "mean_us": mean, "round_medians_us": medians[label]})
            rows.append([f"{n:,}", label, f"{median:.0f}", f"{mean:.0f}",
                         f"{rounds} x {steps[label]}", " ".join(f"{m:.0f}" for m in medians[label])])
            print(rows[-1], flush=True)

    def default(n: int, key: str) -> float:
        return next(r[key] for r in results if r["n"] == n and r["sampler"].startswith("default"))

    lo, hi = sizes[0], sizes[-1]
    growth = {"median": default(hi, "median_us") / default(lo, "median_us"),
              "mean": default(hi, "mean_us") / default(lo, "mean_us")}
    n_draws = 10**3 if args.quick else 10**4
    draw_steps = 600 if args.quick else 1500
    draws = {"n": n_draws, "steps": draw_steps,
             "default": new_transition_draws(RankBasedReplay, n_draws, draw_steps),
             "reference": new_transition_draws(SortedRankReplay, n_draws, draw_steps)}
    table = ("One training step of the sampler, full buffer (every add overwrites the oldest): `add` one "
             "transition + `sample(64)` + `update_priorities` of those 64, microseconds:\n\n")
    table += markdown_table(["N", "sampler", "median us", "mean us (incl. folds)", "rounds x steps",
                             "median of each round"], rows)
    table += (f"\nGrowth of the default sampler from N = {lo:,} to N = {hi:,}: median {growth['median']:.1f}x, "
              f"mean {growth['mean']:.1f}x.\n\n")
    table += (f"Draws of a new transition in its first 200 steps (N = {n_draws:,}, {draw_steps} steps, random "
              f"priorities written back): default {draws['default']:.2f}, reference {draws['reference']:.2f} "
              f"(ratio {draws['default'] / draws['reference']:.3f}).\n")
    write_results("sampler", {"results": results, "growth": growth, "new_transition_draws": draws},
                  table, args.quick)


if __name__ == "__main__":
    main()
