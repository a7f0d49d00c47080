#!/usr/bin/env bash
# The pre-registered experiment (experiments/preregistration.md), for a machine whose sessions end every few
# hours: seed by seed, both arms of a seed in turn, and each finished cell's logs (not its checkpoint) copied
# into results/preregistered/cells/ and committed at once, so that an ended session loses only the cells it
# was running. Run one loop per core, each with its own seeds and grid folder:
#
#   SRC=/path/to/a/worktree/at/the/experiment's/commit experiments/preregistered_by_seed.sh a 5 6 7 8 9 &
#   SRC=... experiments/preregistered_by_seed.sh b 10 11 12 13 14 &
#
# SRC is a checkout of the commit the cells run at (git worktree add ../prereg-src 3efef97); the runs use its
# code and budgets. Python runs inside SRC: with `python -m` the working directory comes first on sys.path,
# before PYTHONPATH, so a PYTHONPATH=SRC run from this repository trains this repository's code (a mistake
# the first sessions of this experiment made; docs/reproduction.md says what it changed). Each run checks
# that the code it imports is SRC's. Finished cells are skipped, a started one resumes from its checkpoint.
set -uo pipefail
cd "$(dirname "$0")/.."
name=$1; shift
ENV=${ENV:-LunarLanderContinuous-v3}  # (Pendulum-v1: experiments/preregistration_pendulum.md)
SRC=${SRC:?set SRC to a checkout of the experiment commit}
GRID=$(realpath -m "${GRID:-../runs/prereg-$name}")
SRC=$(realpath "$SRC")
PY=$PWD/.venv/bin/python  # (not realpath: the venv is in the link)
(cd "$SRC" && "$PY" -c 'import sys, dnper_edu; from pathlib import Path
sys.exit(0 if Path(dnper_edu.__file__).resolve().is_relative_to(Path.cwd()) else f"imports {dnper_edu.__file__}")') \
  || { echo "the runs would not train SRC's code" >&2; exit 2; }
for seed in "$@"; do
  (cd "$SRC" && "$PY" -m dnper_edu.cli compare --algos dnper,dnper-uniform \
    --envs "$ENV" --seeds "$seed" --budgets experiments/budgets.json \
    --out "$GRID" --workers 1 --quiet) || echo "seed $seed: compare exited with status $?" >&2
  for arm in dnper dnper-uniform; do
    src=$GRID/$ENV/$arm/seed$seed
    dst=results/preregistered/cells/$ENV/$arm/seed$seed
    [ -f "$src/summary.json" ] || { echo "seed $seed $arm did not finish" >&2; continue; }
    mkdir -p "$dst" && cp "$src"/*.json "$src"/*.csv "$dst"/
    [ -z "$(git status --porcelain -- "$dst")" ] && continue  # committed already (a rerun of a finished seed)
    for try in 1 2 3 4 5 6 7 8 9 10; do  # (another loop, or a person, may hold git's index for a moment)
      git add "$dst" && git commit -q -m "Pre-registered experiment: $arm seed $seed on $ENV finished" -- "$dst" && break
      sleep 7
    done
  done
done
