"""Keep the per-cell numbers of the committed reproduction before it is redone (results/reproduction/previous.json)."""
import json
from pathlib import Path

cells = {}
for s in sorted(Path("results/reproduction/cells").glob("*/*/seed*/summary.json")):
    d = json.loads(s.read_text())
    cells[f"{d['env_id']}/{d['variant']}/seed{d['seed']}"] = {
        k: d.get(k) for k in ("final_return", "threshold_step", "convergence_step", "steps", "episodes")}
grid = json.loads(Path("results/reproduction/grid.json").read_text())
out = {"about": "per-cell results of the first reproduction (dnper-edu 0.1: approximate rank sampler, "
                "seed + k random streams), kept to show what changed when it was redone",
       "commits": sorted({c.get("commit") for c in grid.get("commands", [])}), "cells": cells}
Path("results/reproduction/previous.json").write_text(json.dumps(out, indent=1) + "\n")
print(len(cells), "cells", out["commits"])
