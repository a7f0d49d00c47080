"""What watching costs: steps per second of the same training headless and under dnper-tui.

The app runs in Textual's headless test driver at 120 x 40 (it composes and renders every
frame as it would for a terminal), showing the Training tab and then the Buffer tab, for each
session backend: training in a thread of the UI's process, or in a child process. The rate is
taken over a window of steps after learning has started, from the trainer's own clock.

    python benchmarks/tui_overhead.py
    python benchmarks/tui_overhead.py --quick
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from common import markdown_table, write_results
from dnper_edu import Config, Trainer
from dnper_tui.app import DnperTui
from dnper_tui.session import make_session


def headless(config: Config, start: int, window: int) -> float:
    trainer = Trainer(config)
    trainer.run(steps=start)
    t = time.perf_counter()
    trainer.run(steps=window)
    return window / (time.perf_counter() - t)


def under_tui(config: Config, backend: str, start: int, window: int) -> float:
    session = make_session(backend, config=config)
    app = DnperTui(session)
    marks: dict[str, tuple[float, int]] = {}

    async def scenario() -> None:
        async with app.run_test(size=(120, 40)) as pilot:
            while True:
                await pilot.pause(0.05)
                snap = app.model.snapshot
                if snap is None:
                    continue
                if "start" not in marks and snap.step >= start:
                    marks["start"] = (snap.wall_time, snap.step)
                if "start" in marks and snap.step >= marks["start"][1] + window // 2 and "tab" not in marks:
                    marks["tab"] = (0.0, 0)
                    await pilot.press("2")  # the buffer panels cost more to draw: half the window each
                if "start" in marks and snap.step >= marks["start"][1] + window:
                    marks["end"] = (snap.wall_time, snap.step)
                    break
            await pilot.press("q")
            await pilot.pause(0.5)

    asyncio.run(scenario())
    session.join(timeout=30)
    (t0, s0), (t1, s1) = marks["start"], marks["end"]
    return (s1 - s0) / (t1 - t0)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--rounds", type=int, default=3)
    args = parser.parse_args()
    torch.set_num_threads(1)
    rounds, start, window = (1, 300, 300) if args.quick else (args.rounds, 1500, 4000)
    config = Config(total_steps=10**7, eval_every=0, checkpoint_every=0,
                    **({"learning_starts": 200, "hidden_sizes": (32, 32)} if args.quick else {}))
    rates: dict[str, list[float]] = {"headless": [], "dnper-tui, thread": [], "dnper-tui, process": []}
    for r in range(rounds):
        rates["headless"].append(headless(config, start, window))
        rates["dnper-tui, thread"].append(under_tui(config, "thread", start, window))
        rates["dnper-tui, process"].append(under_tui(config, "process", start, window))
        print(f"round {r + 1}: " + ", ".join(f"{k} {v[-1]:.0f}" for k, v in rates.items()), flush=True)
    median = {k: statistics.median(v) for k, v in rates.items()}
    rows = [[k, f"{v:.0f}", f"{v / median['headless']:.2f}"] for k, v in median.items()]
    table = (f"dnper on Pendulum-v1, steps per second over {window} steps after step {start} "
             f"(median of {rounds} rounds):\n\n")
    table += markdown_table(["how", "steps/s", "relative to headless"], rows)
    write_results("tui_overhead", {"rates": rates, "median": median}, table, args.quick)


if __name__ == "__main__":
    main()
