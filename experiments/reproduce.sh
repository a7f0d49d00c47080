#!/usr/bin/env bash
# The committed reproduction (docs/reproduction.md): every cell is a run folder under $GRID; the grid
# resumes where it stopped if run again (finished cells have a summary.json and are skipped), and the
# report goes to $GRID/report/. Budgets and per-environment settings: experiments/budgets.json.
# About 5.5 hours with two workers on a 2-core machine (LunarLander's 35 cells are most of it).
#
# To continue a grid in a fresh checkout, copy the committed finished cells back first:
#   mkdir -p runs/repro && cp -r results/reproduction/cells/* runs/repro/
set -euo pipefail
cd "$(dirname "$0")/.."
GRID=${GRID:-runs/repro}
WORKERS=${WORKERS:-2}
common=(--out "$GRID" --budgets experiments/budgets.json --seeds 0-4 --workers "$WORKERS")
dnper-edu compare "${common[@]}" --envs Pendulum-v1 \
  --algos dnper,ddpg,per-ddpg,td3,ppo,dnper-no-reward,dnper-actor-q1,dnper-uniform
dnper-edu compare "${common[@]}" --envs MountainCarContinuous-v0 \
  --algos dnper,ddpg,per-ddpg,td3,ppo,dnper-uniform
# which of DNPER-DDPG's two ideas carries it on LunarLander, and what eq. 14's reward term does there:
dnper-edu compare "${common[@]}" --envs LunarLanderContinuous-v3 \
  --algos dnper,ddpg,per-ddpg,td3,ppo,dnper-uniform,dnper-no-reward
dnper-edu report "$GRID"
python experiments/collect_results.py "$GRID" results/reproduction
