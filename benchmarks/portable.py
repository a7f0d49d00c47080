"""Can training give the same bits on every x86 processor? And what does it cost?

    python benchmarks/portable.py           # about 25 minutes on 2 cores (emulated processors are slow)
    python benchmarks/portable.py --quick   # a tiny run of every configuration

A training run's last bits depend on the kernels the libraries choose for the processor. This script
trains the same short DNPER-DDPG run (Pendulum-v1, seed 0) under several processors and settings and
compares a digest of everything it produced (every episode return, every network weight):

* processors: this machine, and two it is not, emulated by QEMU's user mode (``qemu-x86_64 -cpu``):
  ``Nehalem`` (an Intel of 2008: SSE4.2, no AVX) and ``Haswell`` (an Intel of 2013: AVX2 and FMA). Torch,
  MKL and NumPy see the emulated processor's CPUID (vendor, model, features) and choose their kernels
  for it, as they would on that machine;
* settings: the default (each library takes the best kernels for the processor), and the *portable*
  environment of `dnper_edu.portable` (every library pinned to the kernels every x86-64 processor has).

Speed: the same run, native, default against portable, alternated in separate processes (the settings
are read when the libraries load), ``ROUNDS`` times each; reported as medians and their ratio.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import statistics
import subprocess
import sys

from common import markdown_table, write_results
from dnper_edu.portable import PORTABLE_ENV

QUICK = "--quick" in sys.argv
STEPS, WARMUP = (300, 200) if QUICK else (2_500, 1_000)
SPEED_STEPS = 400 if QUICK else 6_000
ROUNDS = 1 if QUICK else 5
EMULATED = ["Nehalem", "Haswell"]

CHILD = r"""
import hashlib, json, sys, time
import torch
from dnper_edu import Config, Trainer
steps, warmup = int(sys.argv[1]), int(sys.argv[2])
trainer = Trainer(Config(total_steps=steps, learning_starts=warmup, eval_every=0, eval_episodes=2, seed=0))
t0 = time.perf_counter()
result = trainer.run()
seconds = time.perf_counter() - t0
digest = hashlib.sha256()
for value in result.episode_returns + [result.final_eval.mean_return]:
    digest.update(repr(value).encode())
for p in [*trainer.agent.actor.parameters(), *trainer.agent.critics.parameters()]:
    digest.update(p.detach().numpy().tobytes())
capability = torch.backends.cpu.get_cpu_capability()
print(json.dumps({"digest": digest.hexdigest()[:16], "seconds": seconds, "steps": steps,
                  "final_eval": result.final_eval.mean_return, "cpu_capability": capability}))
"""


def run(portable: bool, cpu: str | None = None, steps: int = STEPS, warmup: int = WARMUP) -> dict:
    env = dict(os.environ)
    for name in PORTABLE_ENV:
        env.pop(name, None)
    if portable:
        env.update(PORTABLE_ENV)
    command = [sys.executable, "-c", CHILD, str(steps), str(warmup)]
    if cpu is not None:
        command = ["qemu-x86_64", "-cpu", cpu, *command]
    out = subprocess.run(command, env=env, capture_output=True, text=True, check=False, timeout=3600)
    if out.returncode != 0:
        raise RuntimeError(f"{' '.join(command[:4])}: {out.stderr[-1500:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def main() -> None:
    qemu = shutil.which("qemu-x86_64")
    processors = [None] + (EMULATED if qemu else [])
    rows, runs = [], []
    for cpu in processors:
        for portable in (False, True):
            result = run(portable, cpu)
            runs.append({"processor": cpu or "native", "portable": portable, **result})
            rows.append([cpu or "this machine (native)", "portable" if portable else "default",
                         result["cpu_capability"], result["digest"], f"{result['final_eval']:.4f}"])
            print(rows[-1], flush=True)
    default = {r["digest"] for r in runs if not r["portable"]}
    portable = {r["digest"] for r in runs if r["portable"]}
    times: dict[bool, list[float]] = {False: [], True: []}
    for _ in range(ROUNDS):
        for mode in (False, True):
            result = run(mode, None, SPEED_STEPS, min(1_000, SPEED_STEPS // 2))
            times[mode].append(result["seconds"])
    median = {mode: statistics.median(values) for mode, values in times.items()}
    cost = median[True] / median[False]
    table = markdown_table(["processor", "kernels", "torch capability", "digest of returns and weights",
                            "final evaluation"], rows)
    table += (f"\nDistinct digests: default {len(default)} over {len([r for r in runs if not r['portable']])} "
              f"processors, portable {len(portable)} over {len([r for r in runs if r['portable']])}. "
              f"Speed of a {SPEED_STEPS}-step run, native, median of {ROUNDS}: default {median[False]:.2f} s, "
              f"portable {median[True]:.2f} s (portable takes {cost:.2f}x the time).\n")
    if not qemu:
        table += "\n(qemu-x86_64 not found: no emulated processors; apt-get install qemu-user)\n"
    write_results("portable", {"steps": STEPS, "learning_starts": WARMUP, "runs": runs,
                               "speed": {"steps": SPEED_STEPS, "default_s": times[False], "portable_s": times[True],
                                         "ratio_of_medians": cost},
                               "portable_env": PORTABLE_ENV,
                               "identical_when_portable": len(portable) == 1,
                               "identical_by_default": len(default) == 1,
                               "sha": hashlib.sha256(json.dumps(runs, sort_keys=True).encode()).hexdigest()[:8]},
                  table, QUICK)


if __name__ == "__main__":
    main()
