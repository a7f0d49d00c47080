"""Why the rank sampler costs more inside training than alone: the same calls after a cold cache.

On a full rank-based buffer of 10 000 (``RankBasedReplay``, the default), time ``sample(64)`` and
``update_priorities`` of those 64 when nothing runs before them, after a pass over 16 MB of other
data, and after ten backward passes of a tiny PyTorch layer (what training does between two calls).
Medians of ``--steps`` calls each.

    python benchmarks/cold_cache.py
    python benchmarks/cold_cache.py --quick
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch

from common import markdown_table, write_results
from dnper_edu.replay import RankBasedReplay


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--steps", type=int, default=1000)
    args = parser.parse_args()
    steps = 20 if args.quick else args.steps
    torch.set_num_threads(1)
    rng = np.random.default_rng(0)
    buffer = RankBasedReplay(10_000, 3, 1, seed=0)
    zero3, zero1 = np.zeros(3, np.float32), np.zeros(1, np.float32)
    for _ in range(10_000):
        buffer.add(zero3, zero1, 0.0, zero3, False)
    buffer.update_priorities(np.arange(10_000), rng.standard_normal(10_000))
    junk = np.zeros(2_000_000)  # 16 MB
    x, w = torch.randn(64, 128), torch.randn(128, 128, requires_grad=True)

    def before(mode: str) -> None:
        if mode == "a pass over 16 MB of other data":
            junk[::8] += 1
        elif mode == "ten backward passes of a tiny PyTorch layer":
            for _ in range(10):
                (x @ w).relu().sum().backward()

    rows, data = [], {}
    for mode in ("nothing", "a pass over 16 MB of other data", "ten backward passes of a tiny PyTorch layer"):
        t_sample, t_update = [], []
        for _ in range(steps):
            buffer.add(zero3, zero1, 0.0, zero3, False)
            before(mode)
            t = time.perf_counter()
            batch = buffer.sample(64, 0.5)
            t_sample.append(time.perf_counter() - t)
            before(mode)
            t = time.perf_counter()
            buffer.update_priorities(batch.indices, rng.standard_normal(64).astype(np.float32))
            t_update.append(time.perf_counter() - t)
        s, u = statistics.median(t_sample) * 1e6, statistics.median(t_update) * 1e6
        rows.append([mode, f"{s:.0f} us", f"{u:.0f} us"])
        data[mode] = {"sample_us": s, "update_us": u}
    table = (f"Full rank-based buffer of 10 000, median of {steps} calls each:\n\n"
             + markdown_table(["what runs just before", "`sample(64)`", "`update_priorities`"],
                              rows))
    print(table)
    write_results("cold_cache", {"steps": steps, "medians": data}, table, args.quick)


if __name__ == "__main__":
    main()
