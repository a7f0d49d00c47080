"""Run every benchmark (``make bench``); each writes benchmarks/results/NAME.json and NAME.md.

    python benchmarks/run_all.py           # the full measurements (about 30 minutes on 2 cores)
    python benchmarks/run_all.py --quick   # every script on a tiny budget (the test suite does this)
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
SCRIPTS = ["sampler.py", "throughput.py", "time_to_solve.py", "tui_overhead.py", "cold_cache.py", "rank_price.py"]


def main() -> int:
    extra = sys.argv[1:]
    for script in SCRIPTS:
        print(f"== {script} {' '.join(extra)}", flush=True)
        result = subprocess.run([sys.executable, str(HERE / script), *extra], cwd=HERE, check=False)
        if result.returncode != 0:
            print(f"{script} failed with status {result.returncode}", file=sys.stderr)
            return result.returncode
    return 0


if __name__ == "__main__":
    sys.exit(main())
