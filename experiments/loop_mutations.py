"""Issue 31's mutation run: each one-line change to the training loop must make a library test fail.

    python experiments/loop_mutations.py [NAME ...]   (default: no change, then every mutation)

Each run copies the code into a temporary folder, makes one change, runs the loop's tests (not the slow
ones) and prints which test caught it; a mutation nobody catches prints caught: false."""
import json
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

MAIN = Path(__file__).resolve().parents[1]
OUT = Path(tempfile.mkdtemp(prefix="dnper-mutations-"))
MUTATIONS = {
    "truncation_as_terminal": ("dnper_edu/training.py",
        "self.buffer.add(self._obs, action, float(reward), next_obs, terminated)",
        "self.buffer.add(self._obs, action, float(reward), next_obs, terminated or truncated)"),
    "noise_never_reset": ("dnper_edu/training.py", "        self.noise.reset()\n", ""),
    "evaluation_with_noise": ("dnper_edu/evaluation.py", "env.step(agent.act(obs))",
        "env.step(agent.act(obs, np.random.default_rng().normal(0.0, 0.3, env.action_space.shape)))"),
    "same_evaluation_start": ("dnper_edu/evaluation.py", "evaluation_seed(run_seed, i)",
        "evaluation_seed(run_seed, 0)"),
    "same_episode_start": ("dnper_edu/training.py", "episode_seed(self.config.seed, self.episode)",
        "episode_seed(self.config.seed, 0)"),
    "no_warmup": ("dnper_edu/training.py", "if self.step < self.config.learning_starts:", "if False:"),
    "noise_not_scaled": ("dnper_edu/algorithms.py", "np.clip(action + scale * np.asarray(noise",
        "np.clip(action + np.asarray(noise"),
    "targets_not_copies": ("dnper_edu/algorithms.py",
        "self.critics_target = copy.deepcopy(self.critics).requires_grad_(False)",
        "self.critics_target = copy.deepcopy(self.critics).requires_grad_(False)\n"
        "        [p.data.mul_(0.5) for p in self.critics_target.parameters()]"),
    "first_update_late": ("dnper_edu/training.py", "if self.step >= cfg.learning_starts:",
        "if self.step > cfg.learning_starts:"),
}
TESTS = ["tests/test_training.py", "tests/test_algorithms.py", "tests/test_noise.py"]


def tree(name):
    dest = OUT / name
    shutil.rmtree(dest, ignore_errors=True)
    for part in ("dnper_edu", "tui", "tests", "pyproject.toml", "experiments", "benchmarks"):
        src = MAIN / part
        (shutil.copytree(src, dest / part, ignore=shutil.ignore_patterns("__pycache__")) if src.is_dir()
         else shutil.copy(src, dest / part))
    (dest / "dnper_tui").symlink_to(dest / "tui")
    return dest


def run(name, marker):
    dest = tree(name)
    if name != "none":
        path, old, new = MUTATIONS[name]
        text = (dest / path).read_text()
        assert text.count(old) == 1, (name, text.count(old))
        (dest / path).write_text(text.replace(old, new))
    start = time.time()
    result = subprocess.run([sys.executable, "-m", "pytest", "-q", "-p", "no:cacheprovider",
                             "--timeout", "300", "-m", marker, "-x", *TESTS], cwd=dest, capture_output=True, text=True,
                            env={"PYTHONPATH": str(dest), "PATH": "/usr/bin:/bin", "HOME": "/tmp"})
    failed = [line for line in result.stdout.splitlines() if line.startswith(("FAILED", "ERROR"))]
    summary = result.stdout.strip().splitlines()[-1] if result.stdout.strip() else result.stderr[-300:]
    return {"mutation": name, "caught": result.returncode != 0, "by": failed, "summary": summary,
            "seconds": round(time.time() - start)}


if __name__ == "__main__":
    marker = "not slow"
    names = sys.argv[1:] or ["none", *MUTATIONS]
    for name in names:
        out = run(name, marker)
        print(json.dumps(out), flush=True)
