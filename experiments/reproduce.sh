#!/usr/bin/env bash
# The committed reproduction (docs/reproduction.md): every cell is a run folder under runs/repro,
# the grid resumes where it stopped if run again, and the report goes to runs/repro/report/.
# Budgets and per-environment settings: experiments/budgets.json. Takes about 4 hours on 2 cores.
set -euo pipefail
cd "$(dirname "$0")/.."
GRID=${GRID:-runs/repro}
dnper-edu compare --out "$GRID" --budgets experiments/budgets.json --envs Pendulum-v1 --seeds 0-4 \
  --algos dnper,ddpg,per-ddpg,td3,ppo,dnper-no-reward,dnper-actor-q1,dnper-uniform
dnper-edu compare --out "$GRID" --budgets experiments/budgets.json --seeds 0-2 \
  --envs MountainCarContinuous-v0,LunarLanderContinuous-v3 --algos dnper,ddpg,per-ddpg,td3,ppo
# which of DNPER-DDPG's two ideas carries it on LunarLander (where single-critic DDPG fails):
dnper-edu compare --out "$GRID" --budgets experiments/budgets.json --seeds 0-2 \
  --envs LunarLanderContinuous-v3 --algos dnper-uniform
dnper-edu report "$GRID"
python experiments/collect_results.py "$GRID" results/reproduction
