"""Rank-based sampler speed: one ``sample(64)`` plus one priority update of those 64, full buffer.

For N = 10^4, 10^5, 10^6 stored transitions, the exact sampler (re-sort before every batch,
``sampler_refresh=1``) against the fast one (re-sort every K batches; the default K is N // 100).
Reported per batch: the median, and the mean over all batches, which includes the share of the
periodic sorts (the honest cost per batch of the fast sampler).

    python benchmarks/sampler.py           # full
    python benchmarks/sampler.py --quick
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from common import markdown_table, write_results
from dnper_edu.replay import RankBasedReplay


def full_buffer(n: int, refresh: int, seed: int = 0) -> RankBasedReplay:
    buffer = RankBasedReplay(n, 3, 1, alpha=0.7, refresh_every=refresh, seed=seed)
    rng = np.random.default_rng(seed)
    buffer.data[:] = rng.normal(size=buffer.data.shape).astype(np.float32)
    buffer.priority[:] = rng.normal(size=n)  # eq. 14 priorities can be negative
    buffer.size, buffer.pos = n, 0
    return buffer


def time_batches(buffer: RankBasedReplay, batches: int, seed: int = 1) -> list[float]:
    rng = np.random.default_rng(seed)
    new = rng.normal(size=(batches, 64))
    times = []
    for i in range(batches):
        t = time.perf_counter()
        batch = buffer.sample(64, beta=0.5)
        buffer.update_priorities(batch.indices, new[i])
        times.append(time.perf_counter() - t)
    return times


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    sizes = [10**3, 10**4] if args.quick else [10**4, 10**5, 10**6]
    results, rows = [], []
    for n in sizes:
        candidates = [("exact (K = 1)", 1), (f"fast, K = N/100 = {n // 100} (default)", n // 100)]
        if n // 100 != 100:
            candidates.insert(1, ("fast, K = 100", 100))
        for label, refresh in candidates:
            buffer = full_buffer(n, refresh)
            time_batches(buffer, 3)  # warm up
            batches = max(20, min(20_000, int(2e6 / n))) if refresh == 1 else max(3 * refresh, 2000)
            if args.quick:
                batches = min(batches, 200)
            times = time_batches(buffer, batches)
            median, mean = statistics.median(times) * 1e6, statistics.fmean(times) * 1e6
            results.append({"n": n, "sampler": label, "refresh": refresh, "batches": batches,
                            "median_us": median, "mean_us": mean})
            rows.append([f"{n:,}", label, f"{median:.0f}", f"{mean:.0f}", batches])
            print(rows[-1], flush=True)

    def mean_of(n: int, refresh: int) -> float:
        return next(r["mean_us"] for r in results if r["n"] == n and r["refresh"] == refresh)

    lo, hi = sizes[0], sizes[-1]
    growth = {
        "exact": mean_of(hi, 1) / mean_of(lo, 1),
        "fast (K = N/100)": mean_of(hi, hi // 100) / mean_of(lo, lo // 100),
    }
    table = "One `sample(64)` + one priority update of those 64, full buffer, microseconds per batch:\n\n"
    table += markdown_table(["N", "sampler", "median us", "mean us (incl. sorts)", "batches timed"], rows)
    table += f"\nGrowth of the mean cost from N = {lo:,} to N = {hi:,}: "
    table += ", ".join(f"{k} {v:.1f}x" for k, v in growth.items()) + ".\n"
    write_results("sampler", {"results": results, "growth": growth}, table, args.quick)


if __name__ == "__main__":
    main()
