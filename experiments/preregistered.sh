#!/usr/bin/env bash
# The pre-registered experiment of experiments/preregistration.md: dnper against dnper-uniform on
# LunarLanderContinuous-v3, seeds 5-14, 20 cells (about 13 minutes each on one core of this 2-core
# machine). Resumable: run it again and finished cells are skipped, started ones resume from their checkpoint.
set -euo pipefail
cd "$(dirname "$0")/.."
GRID=${GRID:-runs/prereg}
WORKERS=${WORKERS:-2}
BIN=${BIN:-.venv/bin}
"$BIN/dnper-edu" compare --algos dnper,dnper-uniform --envs LunarLanderContinuous-v3 --seeds 5-14 \
  --budgets experiments/budgets.json --out "$GRID" --workers "$WORKERS" ${PORTABLE:+--portable}
"$BIN/python" experiments/prereg_analysis.py "$GRID"
