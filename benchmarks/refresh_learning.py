"""Does re-sorting the ranks only every K batches change learning? (chooses ``sampler_refresh``)

dnper on Pendulum-v1 with its defaults, seeds 0-4, for several K; for each run: the first step at
which the deterministic 10-episode evaluation (every 1000 steps) reaches -200, and the final
evaluation. Runs are spread over a process pool (one per core).

    python benchmarks/refresh_learning.py            # K = 1, 10, 100, 1000; 5 seeds; 15 000 steps
    python benchmarks/refresh_learning.py --quick
"""

from __future__ import annotations

import argparse
import statistics
from concurrent.futures import ProcessPoolExecutor

from common import markdown_table, write_results
from dnper_edu import Config, Evaluation, Trainer


def one_run(args: tuple[int, int, int]) -> dict:
    refresh, seed, steps = args
    evals: list[tuple[int, float]] = []
    config = Config(algo="dnper", seed=seed, total_steps=steps, sampler_refresh=refresh,
                    eval_every=1000, eval_episodes=10, checkpoint_every=0)
    Trainer(config, observers=[lambda e: evals.append((e.step, e.mean_return))
                               if isinstance(e, Evaluation) else None]).run()
    solved = next((step for step, ret in evals if ret >= -200), None)
    return {"refresh": refresh, "seed": seed, "solved_step": solved, "final": evals[-1][1], "evals": evals}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--workers", type=int, default=2)
    args = parser.parse_args()
    refreshes, seeds, steps = ([1, 100], [0], 1500) if args.quick else ([1, 10, 100, 1000], range(5), 15_000)
    jobs = [(k, s, steps) for k in refreshes for s in seeds]
    with ProcessPoolExecutor(args.workers) as pool:
        results = list(pool.map(one_run, jobs))
    rows = []
    for k in refreshes:
        mine = [r for r in results if r["refresh"] == k]
        solved = [r["solved_step"] for r in mine]
        reached = [s for s in solved if s is not None]
        rows.append([
            k, " ".join("-" if s is None else str(s) for s in solved),
            f"{statistics.median(reached):.0f}" if reached else "-",
            " ".join(f"{r['final']:.0f}" for r in mine),
            f"{statistics.mean(r['final'] for r in mine):.1f}",
        ])
    table = (f"dnper on Pendulum-v1, seeds {list(seeds)}, {steps} steps: first evaluation step at -200 or "
             "better, and the final evaluation (10 episodes, no noise), by re-sort interval K:\n\n")
    header = ["K (sampler_refresh)", "step reaching -200, per seed", "median", "final return, per seed", "mean"]
    table += markdown_table(header, rows)
    write_results("refresh_learning", {"steps": steps, "runs": results}, table, args.quick)


if __name__ == "__main__":
    main()
