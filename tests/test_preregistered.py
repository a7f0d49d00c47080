"""The pre-registered experiment (experiments/preregistration.md): its plan is older than every cell, every
cell trained what the experiment's commit trains, and the committed analysis is what the cells give."""

from __future__ import annotations

import datetime as dt
import importlib.util
import json
import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CELLS = ROOT / "results" / "preregistered" / "cells"
RESULTS = ROOT / "results" / "preregistered"


def script(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "experiments" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def sessions() -> list[tuple[str, dict]]:
    return [(str(path.parent.relative_to(CELLS)), s) for path in sorted(CELLS.glob("*/*/seed*/platform.json"))
            for s in json.loads(path.read_text())["sessions"]]


PLANS = {"LunarLanderContinuous-v3": ("preregistration.md", "analysis.json"),
         "Pendulum-v1": ("preregistration_pendulum.md", "analysis_Pendulum-v1.json"),
         "MountainCarContinuous-v0": ("preregistration_mountaincar.md", "analysis_MountainCarContinuous-v0.json")}


@pytest.mark.parametrize("env", PLANS)
def test_the_plan_was_committed_before_any_cell_started(env):
    plan_file = f"experiments/{PLANS[env][0]}"
    added = subprocess.run(["git", "log", "--diff-filter=A", "--format=%ct", "--", plan_file],
                           cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    assert added, f"{plan_file} has no commit"
    plan = dt.datetime.fromtimestamp(int(added[-1]), dt.UTC)
    first = subprocess.run(["git", "log", "--diff-filter=A", "--format=%H", "--", plan_file], cwd=ROOT,
                           capture_output=True, text=True, check=True).stdout.split()[-1]
    cells = [(cell, session) for cell, session in sessions() if cell.startswith(env + "/")]
    planned = {f"{env}/{arm}/seed{seed}" for arm in ("dnper", "dnper-uniform") for seed in range(5, 15)}
    assert {cell for cell, _ in cells} <= planned, f"{env}: a cell the plan does not have"
    for cell, session in cells:
        # (the machine's local time, which is UTC on the machine that trained the cells)
        started = dt.datetime.strptime(session["started"], "%Y-%m-%d %H:%M:%S").replace(tzinfo=dt.UTC)
        assert started > plan, f"{cell} started at {started}, before the plan's commit ({plan})"
    for cell in {cell for cell, _ in cells}:  # and, as dates can be set by hand, its commit descends from the plan's
        landed = subprocess.run(["git", "log", "--diff-filter=A", "--format=%H", "--",
                                 f"results/preregistered/cells/{cell}/summary.json"], cwd=ROOT, capture_output=True,
                                text=True, check=True).stdout.split()[-1]
        ancestor = subprocess.run(["git", "merge-base", "--is-ancestor", first, landed], cwd=ROOT)
        assert ancestor.returncode == 0, f"{cell} landed in {landed[:7]}, which does not descend from the plan"


def test_every_session_trained_what_the_experiments_commit_trains():
    check = json.loads((RESULTS / "code_check.json").read_text())
    reference = script("prereg_code_check").REFERENCE
    assert check["reference"] == reference
    identical = {}
    for c in check["checks"]:
        identical.setdefault(c["commit"], []).append(c["identical"])
    for commit, same in check["same_code_as"].items():  # the same library code: checked once, as `same`
        assert check["library_fingerprint"][commit] == check["library_fingerprint"][same]
    recorded = sorted({session["commit"] for _, session in sessions()})
    for version in script("prereg_code_check").versions(recorded):  # every dnper_edu/ a process could import
        commit = check["same_code_as"].get(version, version)
        assert commit == reference or identical.get(commit) == [True] * 6, f"{version} was not checked"
    for cell, session in sessions():
        commit = check["same_code_as"].get(session["commit"], session["commit"])
        if commit != reference:  # each arm, from scratch and resumed both ways: 6 checks, all identical
            assert identical.get(commit) == [True] * 6, f"{cell}: a session at {commit}, not shown identical"


def test_the_check_catches_a_change_in_the_last_bits():
    control = json.loads((RESULTS / "code_check_control.json").read_text())
    assert control["negative_control"]["to"] != control["negative_control"]["from"]
    assert len(control["checks"]) == 6 and not any(c["identical"] for c in control["checks"]), control["checks"]


def test_the_recorded_fingerprints_are_the_commits_code(tmp_path):
    check = script("prereg_code_check")
    recorded = json.loads((RESULTS / "code_check.json").read_text())["library_fingerprint"]
    for commit, fingerprint in recorded.items():
        (tmp_path / commit).mkdir()
        assert check.code_of(commit, tmp_path / commit) == fingerprint, commit


def finished(env: str) -> int:
    return len(list(CELLS.glob(f"{env}/*/seed*/summary.json")))


@pytest.mark.parametrize("env", PLANS)
def test_the_committed_analysis_is_what_the_cells_give(env):
    path = RESULTS / PLANS[env][1]
    if not path.exists():  # the plan analyses only all 20 cells: until then there is nothing to check
        assert finished(env) < 20, f"{env}: all 20 cells are in, but their analysis is not committed"
        pytest.skip(f"{env}: {finished(env)} of 20 cells in, not analysed yet")
    analysis = json.loads(path.read_text())
    again = script("prereg_analysis").analyse(CELLS, env)
    assert again["measures"] == analysis["measures"]
    primary = analysis["measures"]["mean evaluation return (primary)"]
    assert primary["seeds"] == list(range(5, 15)), "the pre-registration's ten pairs"


def test_the_page_says_how_far_the_runs_are():
    page = (ROOT / "docs" / "reproduction.md").read_text()
    for env, (_, analysis) in PLANS.items():
        if not (RESULTS / analysis).exists():
            said = re.findall(r"(?<!\d)(\d+) of (?:the|its) 20 cells are in", page)
            assert said and set(said) == {str(finished(env))}, (env, said, finished(env))
        else:
            assert f"results/preregistered/{analysis[:-5]}.md" in page, f"{env}: the page does not show the result"


def test_the_mountaincar_plans_rates_are_its_models():
    """The rates the analysis quotes for the MountainCar plan are the ones its model gives (the plan's file
    quotes them too), and the model can tell a wrong answer: with no difference it rarely says "costs"."""
    from dnper_edu.study.metrics import DOES_NOT_HOLD

    power = script("prereg_power_mountaincar")
    quoted = script("prereg_analysis").PLANS["MountainCarContinuous-v0"]["model_costs_return"]
    for name, rate in quoted.items():
        assert abs(power.rates(*power.SCENARIOS[name])[DOES_NOT_HOLD] - rate) < 0.001, name
    assert power.rates(0.1, 0.1)[DOES_NOT_HOLD] < 0.03
    plan = (ROOT / "experiments" / "preregistration_mountaincar.md").read_text()
    assert all(f"{100 * rate:.1f}%" in plan for rate in quoted.values())
