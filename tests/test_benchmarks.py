"""Each benchmark runs on a tiny budget (no timing assertions: speed is measured, not tested)."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


@pytest.mark.parametrize(
    "script", ["sampler.py", "throughput.py", "time_to_solve.py", "tui_overhead.py", "cold_cache.py", "rank_price.py"]
)
def test_benchmark_runs_quick(script):
    result = subprocess.run([sys.executable, script, "--quick"], cwd=BENCH, capture_output=True, text=True,
                            timeout=600)
    assert result.returncode == 0, result.stderr[-2000:]
    name = script.removesuffix(".py")
    data = json.loads((BENCH / "results" / "quick" / f"{name}.json").read_text())
    assert data["machine"]["cores"] >= 1
    table = (BENCH / "results" / "quick" / f"{name}.md").read_text()
    assert table.startswith(("|", "One", "Env", "dnper", "Time", "Full"))
