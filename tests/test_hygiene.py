"""Core hygiene: independent random streams, one trainer per run folder, honest settings, no global side effects."""

import ast
import errno
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest
import torch

from dnper_edu import seeding
from dnper_edu.algorithms import Agent, resolve_spec
from dnper_edu.config import Config
from dnper_edu.errors import ConfigError, RunFolderError
from dnper_edu.runs import RunDir, read_csv
from dnper_edu.training import Trainer, flush_denormal_enabled, train

ROOT = Path(__file__).resolve().parents[1]


# -- 1. independent streams -------------------------------------------------------------------
def first_draws(make) -> dict:
    """The first 8 draws of every (seed, role) stream, for seeds 0-9."""
    return {(seed, role): tuple(make(seed, role)) for seed in range(10) for role in seeding.ROLES}


def shared_streams(draws: dict) -> list:
    """Pairs of (seed, role) whose streams start alike (a shared or shifted stream)."""
    by_value: dict = {}
    for key, values in draws.items():
        for v in values:
            by_value.setdefault(v, set()).add(key)
    return [keys for keys in by_value.values() if len(keys) > 1]


def test_no_two_roles_of_seeds_0_to_9_share_a_stream():
    numpy_draws = first_draws(lambda s, r: seeding.numpy_generator(s, r).integers(0, 2**62, 8))
    torch_draws = first_draws(
        lambda s, r: torch.randint(0, 2**62, (8,), generator=seeding.torch_generator(s, r)).tolist())
    assert shared_streams(numpy_draws) == [] and shared_streams(torch_draws) == []
    episodes = {seeding.episode_seed(s, role, e) for s in range(10) for role in ("episodes", "evaluation")
                for e in range(50)}
    assert len(episodes) == 10 * 2 * 50


def test_the_check_catches_seed_plus_k():
    """The old scheme (role k of run s seeded s + k) shares streams across runs: the check says so."""
    old = first_draws(lambda s, r: np.random.default_rng(s + seeding.ROLES.index(r)).integers(0, 2**62, 8))
    assert shared_streams(old)


def test_building_an_agent_leaves_torch_global_rng_alone():
    config = Config(hidden_sizes=(8, 8))
    before = torch.get_rng_state()
    a = Agent(resolve_spec(config), config, 3, np.array([-2.0]), np.array([2.0]))
    assert torch.equal(before, torch.get_rng_state())
    b = Agent(resolve_spec(config), config, 3, np.array([-2.0]), np.array([2.0]))
    torch.testing.assert_close(a.actor.state_dict(), b.actor.state_dict(), rtol=0, atol=0)  # from the seed alone


def test_training_restores_threads_and_denormal_mode(tiny_config):
    torch.set_num_threads(2)
    torch.set_flush_denormal(False)
    before_rng = torch.get_rng_state()
    train(tiny_config(total_steps=300, threads=1))
    assert torch.get_num_threads() == 2 and not flush_denormal_enabled()
    assert torch.equal(before_rng, torch.get_rng_state())
    if torch.set_flush_denormal(True):  # a caller that flushes keeps flushing
        train(tiny_config(total_steps=300))
        assert flush_denormal_enabled()
        torch.set_flush_denormal(False)


# -- 2. one trainer per run folder ------------------------------------------------------------
def cli(*args):
    return [sys.executable, "-m", "dnper_edu.cli", "train", *args]


def start_trainer(run: Path) -> subprocess.Popen:
    proc = subprocess.Popen(cli("--out", str(run), "--total-steps", "200000", "--hidden-sizes", "16,16",
                                "--eval-every", "0", "--checkpoint-every", "300", "--quiet"),
                            stderr=subprocess.PIPE, text=True)
    deadline = time.time() + 120
    while not (run / "checkpoint.pt").exists() and time.time() < deadline:
        assert proc.poll() is None, proc.stderr.read()
        time.sleep(0.05)
    return proc


def test_a_second_trainer_is_refused_while_one_runs(tmp_path):
    run = tmp_path / "run"
    proc = start_trainer(run)
    try:
        second = subprocess.run(cli("--resume", str(run), "--quiet"), capture_output=True, text=True, timeout=120)
        assert second.returncode == 2
        line = second.stderr.strip()
        assert len(line.splitlines()) == 1 and str(run) in line and f"process {proc.pid}" in line
        tui = subprocess.run([sys.executable, "-m", "dnper_tui.cli", "--resume", str(run)],
                             capture_output=True, text=True, timeout=120, stdin=subprocess.DEVNULL)
        assert tui.returncode == 2 and f"process {proc.pid}" in tui.stderr and len(tui.stderr.strip().splitlines()) == 1
    finally:
        proc.send_signal(signal.SIGTERM)
        proc.wait(timeout=120)
    # the first one stopped and saved: the folder is free again
    resumed = subprocess.run(cli("--resume", str(run), "--total-steps", "2000", "--quiet"), capture_output=True,
                             text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr


def test_a_lock_left_by_a_killed_process_does_not_block(tmp_path):
    run = tmp_path / "run"
    proc = start_trainer(run)
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=60)
    assert (run / ".lock").read_text().strip() == str(proc.pid)  # the dead process's name is still there
    resumed = subprocess.run(cli("--resume", str(run), "--total-steps", "1500", "--quiet"), capture_output=True,
                             text=True, timeout=300)
    assert resumed.returncode == 0, resumed.stderr


def test_the_lock_is_released_when_a_run_ends(tmp_path, tiny_config):
    trainer = Trainer(tiny_config(total_steps=300), tmp_path / "run")
    with pytest.raises(RunFolderError, match="being trained by process"):
        Trainer.resume(tmp_path / "run")  # the first trainer holds it from its creation
    trainer.run()
    Trainer.resume(tmp_path / "run", total_steps=400).run()  # released by the end of run()


# -- 3. settings that conflict are refused ------------------------------------------------------
@pytest.mark.parametrize(("changes", "message"), [
    ({"replay": "uniform", "priority": "td"}, "priority td needs rank-based replay, but replay uniform"),
    ({"algo": "ddpg", "priority": "dnper"}, "priority dnper needs rank-based replay, but algo ddpg"),
])
def test_a_priority_without_rank_replay_is_refused(changes, message):
    with pytest.raises(ConfigError, match=message):
        resolve_spec(Config(**changes))


def test_a_run_without_a_single_update_is_refused():
    with pytest.raises(ConfigError, match=r"learning_starts \(5000\) must be below total_steps \(1000\)"):
        Config(learning_starts=5000, total_steps=1000)
    result = subprocess.run(cli("--learning-starts", "5000", "--total-steps", "1000"), capture_output=True, text=True)
    assert result.returncode == 2 and "learning_starts (5000) must be below total_steps (1000)" in result.stderr


# -- 4. folders that cannot be written ----------------------------------------------------------
def test_an_impossible_run_folder_is_one_line(tmp_path):
    result = subprocess.run(cli("--out", "/proc/nope/run", "--total-steps", "1100"), capture_output=True, text=True)
    assert result.returncode == 2
    assert result.stderr.strip() == ("dnper-edu train: error: cannot create the run folder /proc/nope/run "
                                     "(No such file or directory)")


def test_permission_denied_is_one_line(tmp_path, monkeypatch, tiny_config):
    def denied(self, *args, **kwargs):
        raise PermissionError(errno.EACCES, "Permission denied", str(self))

    monkeypatch.setattr(Path, "mkdir", denied)
    with pytest.raises(RunFolderError, match=r"cannot create the run folder .* \(Permission denied\)"):
        Trainer(tiny_config(), tmp_path / "run")


def test_a_full_disk_while_logging_is_one_line(tmp_path, tiny_config):
    run = tmp_path / "run"
    trainer = Trainer(tiny_config(total_steps=900, checkpoint_every=300), run)
    (run / "episodes.csv").unlink(missing_ok=True)
    (run / "episodes.csv").symlink_to("/dev/full")  # every write fails with ENOSPC, as on a full disk
    with pytest.raises(RunFolderError, match=r"cannot write a row of .*episodes.csv \(No space left on device"):
        trainer.run()


def test_a_full_disk_while_checkpointing_keeps_the_last_good_one(tmp_path, monkeypatch, tiny_config):
    run = tmp_path / "run"
    trainer = Trainer(tiny_config(total_steps=900, checkpoint_every=300), run)
    trainer.run(steps=300)  # one good checkpoint at step 300
    good = (run / "checkpoint.pt").read_bytes()

    def full(*args, **kwargs):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(torch, "save", full)
    with pytest.raises(RunFolderError, match=r"the last good checkpoint is kept: .*checkpoint.pt"):
        trainer.run()
    assert (run / "checkpoint.pt").read_bytes() == good
    assert not list(run.glob(".checkpoint.pt.*.tmp"))


# -- 5. beta's horizon --------------------------------------------------------------------------
def test_resuming_a_finished_run_for_longer_keeps_beta_at_one(tmp_path, tiny_config):
    run = tmp_path / "run"
    train(tiny_config(total_steps=600, log_every=50), run)
    assert RunDir(run).config().beta_steps == 600  # fixed when the run started, in config.json
    Trainer.resume(run, total_steps=1200).run()
    beta = read_csv(run / "updates.csv")["beta"]
    step = read_csv(run / "updates.csv")["step"]
    assert beta[step > 600].min() == 1.0 and beta[step <= 600].min() < 1.0


# -- 7-9. packaging, repository, the house -------------------------------------------------------
def test_packaging():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert project["license"] == "MIT"  # an SPDX expression, not a table
    torch_req = next(d for d in project["dependencies"] if d.startswith("torch"))
    floor = tuple(int(x) for x in torch_req.split(">=")[1].split(",")[0].split("."))
    assert floor >= (2, 4), "Adam(fused=True) on CPU tensors needs torch 2.4"


def test_the_python_floor_is_the_one_tested():
    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    floor = tuple(int(x) for x in project["requires-python"].removeprefix(">=").split("."))
    assert floor <= sys.version_info[:2], "the suite must run on the lowest Python the package claims"
    assert f"Programming Language :: Python :: {floor[0]}.{floor[1]}" in project["classifiers"]
    assert {"Homepage", "Source", "Documentation"} <= set(project["urls"])


def test_the_commands_import_no_heavy_library_before_they_parse():
    """--help and a mistyped option answer at once: neither command imports torch, gymnasium, numba or
    textual before its arguments are parsed."""
    code = ("import sys, dnper_edu, dnper_edu.cli, dnper_tui.cli; "
            "print(sorted(m for m in ('torch', 'gymnasium', 'numba', 'textual', 'numpy') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.strip() == "[]"


def test_a_wheel_installs_and_both_commands_answer_help(tmp_path):
    """pip install of the package into a fresh virtual environment (without its dependencies: --help needs
    none), then both commands' --help; the sdist ships no tests (they need the repository)."""
    import shutil
    import tarfile
    import venv
    import zipfile

    source, dist = tmp_path / "source", tmp_path / "dist"  # (a copy: the build leaves build/ and egg-info)
    source.mkdir()
    for name in ("pyproject.toml", "README.md", "LICENSE", "MANIFEST.in", "dnper_edu", "tui", "tests"):
        copy = shutil.copytree if (ROOT / name).is_dir() else shutil.copy
        copy(ROOT / name, source / name, **({"ignore": shutil.ignore_patterns("__pycache__")}
                                            if (ROOT / name).is_dir() else {}))
    subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation", "-q", "-w",
                    str(dist), str(source)], check=True, capture_output=True, timeout=300)
    wheel = next(dist.glob("dnper_edu-*.whl"))
    venv.create(tmp_path / "venv", with_pip=True)
    bin_dir = tmp_path / "venv" / ("Scripts" if sys.platform == "win32" else "bin")
    subprocess.run([bin_dir / "python", "-m", "pip", "install", "-q", "--no-deps", str(wheel)], check=True,
                   capture_output=True, timeout=300)
    for command in ("dnper-edu", "dnper-tui"):
        out = subprocess.run([bin_dir / command, "--help"], capture_output=True, text=True, timeout=60)
        assert out.returncode == 0 and out.stdout.startswith(f"usage: {command}"), out.stderr
    with zipfile.ZipFile(wheel) as archive:  # the package data is in the wheel
        assert {"dnper_tui/app.tcss", "dnper_edu/course/think.md"} <= set(archive.namelist())
    sdist = subprocess.run([sys.executable, "-c", f"from setuptools import build_meta; "
                            f"print(build_meta.build_sdist({str(dist)!r}))"], cwd=source, capture_output=True,
                           text=True, timeout=300, check=True).stdout.split()[-1]
    with tarfile.open(dist / sdist) as archive:
        members = archive.getnames()
    assert not [m for m in members if "/tests/" in m] and any(m.endswith("/dnper_edu/training.py") for m in members)


def test_without_sighup_and_fcntl_the_app_starts_and_the_folder_locks(tmp_path, monkeypatch):
    """What Windows lacks (no SIGHUP, no fcntl): the run folder still locks, and the app still starts."""
    import asyncio
    import importlib

    import dnper_edu.runs as runs

    monkeypatch.delattr(signal, "SIGHUP")
    monkeypatch.setitem(sys.modules, "fcntl", None)  # `import fcntl` fails from here on
    for name in [m for m in sys.modules if m == "filelock" or m.startswith("filelock.")]:
        monkeypatch.delitem(sys.modules, name)  # filelock chooses its lock when imported: import it afresh
    monkeypatch.setattr(runs, "filelock", importlib.import_module("filelock"))
    folder = RunDir(tmp_path / "run")
    (tmp_path / "run").mkdir()
    folder.lock()
    with pytest.raises(RunFolderError, match="is being trained by process"):
        RunDir(tmp_path / "run").lock()
    folder.unlock()
    RunDir(tmp_path / "run").lock()  # free again

    from dnper_tui.app import DnperTui
    from dnper_tui.session import ThreadSession

    from .conftest import tiny

    session = ThreadSession(config=tiny(total_steps=2000), run_dir=str(tmp_path / "app"))
    app = DnperTui(session)

    async def scenario():
        async with app.run_test(size=(100, 30)) as pilot:
            for _ in range(400):
                await pilot.pause(0.05)
                if app.model.meta is not None:
                    break
            assert app.model.meta is not None
            await pilot.press("q")

    asyncio.run(scenario())
    assert session.join(timeout=30)
    assert (tmp_path / "app" / "checkpoint.pt").exists()


def test_the_repository_tracks_no_archives():
    if not (ROOT / ".git").exists():
        pytest.skip("not a git checkout")
    files = subprocess.run(["git", "ls-files"], cwd=ROOT, capture_output=True, text=True, check=True).stdout.split()
    assert [f for f in files if f.endswith((".whl", ".tar.gz", ".tgz", ".zip"))] == []


def imports_of(path: Path) -> set[str]:
    """The dnper_edu modules a file imports (relative imports resolved)."""
    tree = ast.parse(path.read_text())
    package = ".".join(path.relative_to(ROOT).with_suffix("").parts[:-1])
    out = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - node.level + 1]
                name = ".".join(base + ([node.module] if node.module else []))
            else:
                name = node.module or ""
            out.add(name)
    return {n for n in out if n.startswith("dnper_edu")}


def test_the_algorithm_does_not_depend_on_study_or_course_tooling():
    for path in (ROOT / "dnper_edu").glob("*.py"):
        if path.name in ("cli.py", "__init__.py"):  # the CLI dispatches to the study commands
            continue
        bad = {m for m in imports_of(path) if m.startswith(("dnper_edu.study", "dnper_edu.course"))}
        assert not bad, f"{path.name} imports {bad}"


def test_evaluation_and_sb3_import_no_circle():
    assert not any(m.startswith("dnper_edu.study") for m in imports_of(ROOT / "dnper_edu" / "evaluation.py"))


def test_no_module_sets_global_torch_state_without_restoring():
    offenders = []
    for path in (ROOT / "dnper_edu").rglob("*.py"):
        text = path.read_text()
        for call in ("torch.manual_seed(", "torch.set_num_threads(", "np.random.seed(", "random.seed("):
            # training.py's torch_settings sets the thread count and restores it on exit
            if call in text and not (path.name == "training.py" and call == "torch.set_num_threads("):
                offenders.append(f"{path.name}: {call}")
    assert offenders == [], offenders


def long_classes(root: Path, limit: int = 250) -> list[str]:
    """Classes of more than ``limit`` lines under ``root`` (issue 30: rooms that show their job)."""
    found = []
    for path in sorted(root.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ClassDef) and node.end_lineno - node.lineno + 1 > limit:
                found.append(f"{path.name}:{node.name} {node.end_lineno - node.lineno + 1} lines")
    return found


def test_no_class_is_over_250_lines():
    root = Path(__file__).resolve().parents[1]
    assert not long_classes(root / "dnper_edu") + long_classes(root / "tui")


def test_the_class_size_check_sees_a_long_class(tmp_path):
    (tmp_path / "big.py").write_text("class Big:\n" + "    x = 1\n" * 260)
    assert long_classes(tmp_path) == ["big.py:Big 261 lines"]
