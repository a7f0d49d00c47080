"""Do the commits the pre-registered cells were trained at train exactly what the experiment's commit trains?

    python experiments/prereg_code_check.py results/preregistered/cells [more grid folders] [--out ...]

The experiment runs at one commit (``REFERENCE``). Its first sessions imported the repository's code at the
time instead (``python -m`` puts the working directory on ``sys.path`` before ``PYTHONPATH``), so some cells'
``platform.json`` record later commits. A process records the commit once, when it starts, and a module it
imports later comes from the tree as it is then: so the code to check is every version of ``dnper_edu/``
between ``REFERENCE`` and the newest commit a session recorded, not only the recorded ones. Versions with
the same library code (`library_fingerprint`: ``dnper_edu/`` without docstrings, as the chapters record it)
are checked once. For each version and each arm, on this machine:

- the cell from scratch, by the cells' own command (``dnper-edu compare``), against the same cell at
  ``REFERENCE``;
- half at ``REFERENCE`` and resumed by ``dnper-edu compare`` at the version, and the other way round, as the
  cells' sessions did;

and every log (wall-clock times left out), ``config.json`` and the final weights of every network must be
identical bit for bit. The runs are short (3 000 steps, 2 000 updates of the full-size networks), with a
replay capacity of 1 000 so that the buffer is full from step 1 000 on: they overwrite old transitions and
resume with a full buffer, as the 300 000-step cells did for all but their first 10 000 steps, and go
through environment steps, rank-based and uniform replay, eq. 8-14, evaluations, checkpoints and resume.

``--negative-control`` checks the check: it trains the reference's code with one change in the last bits (the
target noise's scale times 1.0000001, ``CONTROL``), and passes only if every comparison finds a difference
(``results/preregistered/code_check_control.json``).
"""

from __future__ import annotations

import argparse
import json
import signal
import subprocess
import sys
import tempfile
from pathlib import Path

REFERENCE = "3efef97"
ENV, ARMS, SEED = "LunarLanderContinuous-v3", ("dnper", "dnper-uniform"), 5
BUDGET = dict(total_steps=3000, eval_every=1000, eval_episodes=2, checkpoint_every=1500, buffer_size=1000)
HALF = 1500
#: the negative control: the reference's code with the target noise's scale changed in its last bits, a change
#: the check must catch (``--negative-control``)
CONTROL = ("dnper_edu/algorithms.py", "cfg.target_noise if spec.target_noise",
           "cfg.target_noise * 1.0000001 if spec.target_noise")
ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "docs"))
from build_chapters import library_fingerprint  # noqa: E402

SESSION = """
import sys
grid, arm, steps, budgets = sys.argv[1:5]
if steps == "all":  # the cells' own command: starts the cell, or resumes it from its checkpoint
    from dnper_edu.cli import main
    sys.exit(main(["compare", "--algos", arm, "--envs", {env!r}, "--seeds", "{seed}", "--budgets", budgets,
                   "--out", grid, "--workers", "1", "--quiet"]))
from dnper_edu.config import Config  # the first steps of the same cell, then a stop
from dnper_edu.study.grid import load_budgets, plan
from dnper_edu.training import Trainer
(cell,) = plan(grid, [arm], [{env!r}], [{seed}], load_budgets(budgets))
Trainer(Config.from_dict(cell.config), cell.path).run(int(steps))
"""


def recorded_commits(cells: Path) -> dict[str, list[str]]:
    """Every commit a session of a cell recorded, with the cells that recorded it."""
    seen: dict[str, list[str]] = {}
    for path in sorted(cells.glob("*/*/seed*/platform.json")):
        for session in json.loads(path.read_text())["sessions"]:
            seen.setdefault(session["commit"], []).append(str(path.parent.relative_to(cells)))
    return seen


def code_of(commit: str, work: Path) -> str:
    """The library fingerprint of ``dnper_edu/`` at ``commit``."""
    tree = work / f"code-{commit}"
    tree.mkdir()
    archive = subprocess.run(["git", "archive", commit, "dnper_edu"], cwd=ROOT, capture_output=True, check=True)
    subprocess.run(["tar", "-x", "-C", str(tree)], input=archive.stdout, check=True)
    return library_fingerprint(tree / "dnper_edu")


def versions(recorded: list[str]) -> list[str]:
    """``REFERENCE``, the recorded commits, and every commit that changed ``dnper_edu/`` between ``REFERENCE``
    and a recorded one."""
    out = {REFERENCE, *recorded}
    for commit in recorded:
        log = subprocess.run(["git", "log", "--format=%h", f"{REFERENCE}..{commit}", "--", "dnper_edu"], cwd=ROOT,
                             capture_output=True, text=True, check=True).stdout.split()
        out.update(log)
    short = {c: subprocess.run(["git", "rev-parse", "--short", c], cwd=ROOT, capture_output=True, text=True,
                               check=True).stdout.strip() for c in out}
    return sorted(set(short.values()))


def session(tree: Path, grid: Path, arm: str, steps: str, budgets: Path) -> None:
    """One training session in its own process, importing the code of the checkout ``tree``."""
    code = SESSION.format(env=ENV, seed=SEED)
    check = ("import dnper_edu, pathlib\n"
             "assert pathlib.Path(dnper_edu.__file__).resolve().is_relative_to(pathlib.Path.cwd()), dnper_edu.__file__")
    subprocess.run([sys.executable, "-c", f"{check}\n{code}", str(grid), arm, steps, str(budgets)], cwd=tree,
                   check=True, stdout=subprocess.DEVNULL)


def cell(grid: Path, arm: str) -> Path:
    return grid / ENV / arm / f"seed{SEED}"


def fingerprint(run: Path) -> dict:
    """What the run computed: its logs without wall-clock times, its config and its final weights."""
    import torch

    from dnper_edu.runs import load_checkpoint, read_csv

    logs = {}
    for name in ("episodes", "updates", "eval"):
        table = read_csv(run / f"{name}.csv")
        table.pop("wall_time", None)
        logs[name] = {k: v.tobytes() for k, v in table.items()}
    state = load_checkpoint(run / "checkpoint.pt")
    weights = {f"{part}.{k}": v.numpy().tobytes() for part in ("actor", "critics", "actor_target", "critics_target")
               for k, v in state["agent"][part].items() if isinstance(v, torch.Tensor)}
    return {"logs": logs, "config": json.loads((run / "config.json").read_text()), "weights": weights,
            "step": state["counters"]["step"]}


def first_difference(a: dict, b: dict) -> str | None:
    if a["step"] != b["step"]:
        return f"final step {a['step']} against {b['step']}"
    if a["config"] != b["config"]:
        return "config.json"
    for name in a["logs"]:
        for col in a["logs"][name]:
            if a["logs"][name][col] != b["logs"][name].get(col):
                return f"{name}.csv column {col}"
    for key in a["weights"]:
        if a["weights"][key] != b["weights"].get(key):
            return f"weights {key}"
    return None


def main() -> int:
    signal.signal(signal.SIGTERM, lambda *_: sys.exit(143))  # a kill ends the sessions and removes the checkouts
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("grids", type=Path, nargs="+", help="folders of cells (committed, or still training)")
    parser.add_argument("--out", type=Path, help="default: results/preregistered/code_check.json (or "
                        "code_check_control.json for the negative control)")
    parser.add_argument("--commits", help="check these commits (comma-separated) too")
    parser.add_argument("--arms", default=",".join(ARMS), help="the arms to check (default: both)")
    parser.add_argument("--negative-control", action="store_true",
                        help="check only the reference's code with CONTROL's change: every check must differ")
    args = parser.parse_args()
    commits: dict[str, list[str]] = {}
    for grid in args.grids:
        for commit, cells in recorded_commits(grid).items():
            commits.setdefault(commit, []).extend(c for c in cells if c not in commits.get(commit, []))
    for commit in args.commits.split(",") if args.commits else []:
        commits.setdefault(commit, ["(asked for)"])
    if args.negative_control:
        commits = {}
    args.out = args.out or ROOT / "results/preregistered" / (
        "code_check_control.json" if args.negative_control else "code_check.json")
    result: dict = {"reference": REFERENCE, "env": ENV, "seed": SEED, "budget": BUDGET, "half": HALF,
                    "recorded": commits, "checks": []}
    with tempfile.TemporaryDirectory() as tmp:
        work = Path(tmp)
        budgets = work / "budgets.json"
        budgets.write_text(json.dumps({ENV: BUDGET}))
        result["versions"] = versions(sorted(commits))
        code = {c: code_of(c, work) for c in result["versions"]}
        result["library_fingerprint"] = code
        first = {}
        for c in sorted(code, key=lambda c: c != REFERENCE):
            first.setdefault(code[c], c)
        result["same_code_as"] = {c: first[code[c]] for c in code if first[code[c]] != c}
        others = sorted(c for c in first.values() if c != REFERENCE)
        for c, same in result["same_code_as"].items():
            print(f"{c} has the library code of {same}: checked as {same}", flush=True)
        trees = {}
        for commit in [REFERENCE, *others]:
            trees[commit] = work / f"tree-{commit}"
            subprocess.run(["git", "worktree", "add", "-q", "--detach", str(trees[commit]), commit], cwd=ROOT,
                           check=True)
        if args.negative_control:
            trees["control"] = work / "tree-control"
            subprocess.run(["git", "worktree", "add", "-q", "--detach", str(trees["control"]), REFERENCE], cwd=ROOT,
                           check=True)
            path, old, new = CONTROL
            text = (trees["control"] / path).read_text()
            assert text.count(old) == 1, f"the control's change does not apply to {path}"
            (trees["control"] / path).write_text(text.replace(old, new))
            result["negative_control"] = {"file": path, "from": old, "to": new}
            result["library_fingerprint"]["control"] = library_fingerprint(trees["control"] / "dnper_edu")
            others = ["control"]
        try:
            for arm in args.arms.split(","):
                ref = work / f"{arm}-{REFERENCE}"
                session(trees[REFERENCE], ref, arm, "all", budgets)
                expected = fingerprint(cell(ref, arm))
                for commit in others:
                    plans = {"from scratch": [(commit, "all")],
                             f"{REFERENCE} then {commit}": [(REFERENCE, str(HALF)), (commit, "all")],
                             f"{commit} then {REFERENCE}": [(commit, str(HALF)), (REFERENCE, "all")]}
                    for plan, sessions in plans.items():
                        out = work / f"{arm}-{commit}-{len(result['checks'])}"
                        for at, steps in sessions:
                            session(trees[at], out, arm, steps, budgets)
                        diff = first_difference(fingerprint(cell(out, arm)), expected)
                        result["checks"].append({"arm": arm, "commit": commit, "plan": plan, "identical": diff is None,
                                                 "first_difference": diff})
                        verdict = "identical" if diff is None else f"DIFFERS: {diff}"
                        print(f"{arm:14s} {commit}  {plan:28s} {verdict}", flush=True)
        finally:
            for tree in trees.values():
                subprocess.run(["git", "worktree", "remove", "--force", str(tree)], cwd=ROOT, check=False)
    from dnper_edu.provenance import platform_record

    result["platform"] = platform_record(threads=1)
    result["all_identical"] = all(c["identical"] for c in result["checks"])
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    if args.negative_control:  # the control passes when the check caught its change every time
        return 0 if not any(c["identical"] for c in result["checks"]) else 1
    return 0 if result["all_identical"] else 1


if __name__ == "__main__":
    sys.exit(main())
