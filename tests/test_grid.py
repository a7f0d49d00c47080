"""compare / report: grids of run folders, resumable, parallel (local or Ray), metrics, statistics."""

import json
import os
import time

import numpy as np
import pytest

from dnper_edu import Trainer
from dnper_edu.cli import main
from dnper_edu.errors import ConfigError, DnperError
from dnper_edu.runs import read_run
from dnper_edu.study.grid import VARIANTS, load_budgets, parse_seeds, plan, run_grid
from dnper_edu.study.metrics import (
    CANNOT_TELL,
    DOES_NOT_HOLD,
    HOLDS,
    convergence_episode,
    overlap_verdict,
    summarize,
)
from dnper_edu.study.paper import PAPER, decrease_rate, value_added

TINY = {"Pendulum-v1": {"total_steps": 400, "eval_every": 200, "eval_episodes": 1, "learning_starts": 100,
                        "batch_size": 32, "hidden_sizes": [16, 16], "checkpoint_every": 200, "log_every": 50}}


def test_parse_seeds():
    assert parse_seeds("0-4") == [0, 1, 2, 3, 4]
    assert parse_seeds("0,2,5") == [0, 2, 5]
    assert parse_seeds("0-2,7") == [0, 1, 2, 7]
    for bad in ["", "a-b", "-3", "x"]:
        with pytest.raises(ConfigError, match="--seeds"):
            parse_seeds(bad)


def test_plan_applies_budgets_and_ablations(tmp_path):
    cells = plan(tmp_path, ["dnper", "dnper-no-reward", "dnper-actor-q1", "dnper-uniform"], ["Pendulum-v1"], [0, 1],
                 TINY)
    assert len(cells) == 8
    by = {(c.variant, c.seed): c for c in cells}
    assert by[("dnper-no-reward", 0)].config["priority"] == "td"
    assert by[("dnper-actor-q1", 1)].config["actor_objective"] == "q1"
    assert by[("dnper-uniform", 0)].config["replay"] == "uniform"
    assert all(c.config["algo"] == "dnper" and c.config["total_steps"] == 400 for c in cells)
    assert by[("dnper", 1)].path.endswith("Pendulum-v1/dnper/seed1")
    with pytest.raises(ConfigError, match="unknown algorithm 'sac'"):
        plan(tmp_path, ["sac"], ["Pendulum-v1"], [0], TINY)
    with pytest.raises(ConfigError, match="unknown setting 'buffer_sise'"):
        plan(tmp_path, ["dnper"], ["Pendulum-v1"], [0], {"Pendulum-v1": {"buffer_sise": 10}})
    assert set(VARIANTS) >= {"ddpg", "per-ddpg", "td3", "dnper", "ppo"}


def test_budgets_file_errors(tmp_path):
    (tmp_path / "b.json").write_text("[1, 2]")
    with pytest.raises(ConfigError, match="must map environment ids"):
        load_budgets(tmp_path / "b.json")
    with pytest.raises(ConfigError, match="does not exist"):
        load_budgets(tmp_path / "missing.json")


def test_compare_then_report_then_rerun_skips_finished_cells(tmp_path, capsys):
    grid, budgets = tmp_path / "grid", tmp_path / "budgets.json"
    budgets.write_text(json.dumps(TINY))
    args = ["compare", "--algos", "ddpg,dnper,ppo", "--envs", "Pendulum-v1", "--seeds", "0-1", "--budgets",
            str(budgets), "--out", str(grid), "--workers", "2", "--quiet"]
    assert main(args) == 0
    summaries = sorted(grid.glob("*/*/seed*/summary.json"))
    assert len(summaries) == 6
    run = read_run(grid / "Pendulum-v1" / "ppo" / "seed0")  # PPO's cells are run folders too
    assert run.config.algo == "ppo" and len(run.eval["step"]) >= 1 and len(run.episodes["step"]) == 2
    # its config.json holds only what PPO uses; sb3.json what SB3 ran
    written = json.loads((grid / "Pendulum-v1" / "ppo" / "seed0" / "config.json").read_text())
    assert "buffer_size" not in written and "actor_lr" not in written and written["gamma"] == 0.99
    sb3 = json.loads((grid / "Pendulum-v1" / "ppo" / "seed0" / "sb3.json").read_text())
    assert sb3["stable_baselines3"].count(".") == 2 and sb3["hyperparameters"]["clip_range"] == 0.2
    assert sb3["hyperparameters"]["n_epochs"] == 10 and sb3["policy"]["net_arch"] == written["hidden_sizes"]
    stamps = [p.stat().st_mtime for p in summaries]
    started = time.time()
    assert main(args) == 0  # finished cells are skipped
    assert time.time() - started < 20 and [p.stat().st_mtime for p in summaries] == stamps
    assert len(json.loads((grid / "grid.json").read_text())["commands"]) == 2

    assert main(["report", str(grid)]) == 0
    report = (grid / "report" / "report.md").read_text()
    for heading in ["Table IV", "Table VII", "decrease rate", "value added", "paper: mean", "IQM", "paired by seed",
                    "How a verdict is decided", "P(X>Y)", "window 20, tol. 0.2", "old rule"]:
        assert heading in report
    assert (grid / "report" / "figure6_Pendulum-v1.png").stat().st_size > 10_000
    results = json.loads((grid / "report" / "results.json").read_text())
    assert set(results["envs"]["Pendulum-v1"]["runs"]) == {"ddpg", "dnper", "ppo"}
    # an algorithm page's table for each algorithm the grid ran, and none (not a header alone) for the others
    assert sorted(p.name for p in (grid / "report").glob("algorithm_*.md")) == [
        "algorithm_ddpg.md", "algorithm_dnper.md", "algorithm_ppo.md"]
    assert "| Pendulum-v1 | 2 |" in (grid / "report" / "algorithm_ddpg.md").read_text()
    assert [v["baseline"] for v in results["envs"]["Pendulum-v1"]["comparisons"]] == ["ddpg", "ppo"]
    assert (grid / "report" / "summary.md").read_text().startswith("**The paper's claims, judged by the paired rule**")
    assert main(["eval", str(grid / "Pendulum-v1" / "dnper" / "seed1"), "--episodes", "1"]) == 0
    assert main(["eval", str(grid / "Pendulum-v1" / "ppo" / "seed1"), "--episodes", "1"]) == 0
    capsys.readouterr()


def test_an_interrupted_cell_resumes_from_its_checkpoint(tmp_path):
    cells = plan(tmp_path, ["dnper"], ["Pendulum-v1"], [3], TINY)
    cell = cells[0]
    from dnper_edu.config import Config

    trainer = Trainer(Config.from_dict(cell.config), cell.path)
    trainer.run(steps=200)  # interrupted after its first checkpoint (step 200)
    assert (tmp_path / "Pendulum-v1" / "dnper" / "seed3" / "checkpoint.pt").exists()
    [result] = run_grid(cells, workers=1)
    assert result["steps"] == 400
    assert list(read_run(cell.path).episodes["step"]) == [200, 400]  # continued, not restarted


def test_a_cell_that_cannot_resume_fails_alone(tmp_path, capsys):
    cells = plan(tmp_path, ["ddpg", "dnper"], ["Pendulum-v1"], [0], TINY)
    broken = tmp_path / "Pendulum-v1" / "ddpg" / "seed0"
    broken.mkdir(parents=True)
    (broken / "config.json").write_text(json.dumps(cells[0].config))
    (broken / "checkpoint.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(DnperError, match=r"1 of 2 cells failed.*ddpg.*seed 0.*not a readable"):
        run_grid(cells, workers=2)
    assert (tmp_path / "Pendulum-v1" / "dnper" / "seed0" / "summary.json").exists()  # the other cell finished
    assert (broken / "checkpoint.pt").read_bytes() == b"not a checkpoint"  # and nothing was deleted


def test_compare_errors_are_one_line(tmp_path, capsys):
    assert main(["compare", "--algos", "dnper,sac", "--out", str(tmp_path / "g"), "--quiet"]) == 2
    assert "unknown algorithm 'sac'" in capsys.readouterr().err
    assert main(["compare", "--envs", "CartPole-v1", "--out", str(tmp_path / "g"), "--quiet"]) == 2
    assert "Discrete action space" in capsys.readouterr().err
    assert main(["compare", "--seeds", "x", "--out", str(tmp_path / "g"), "--quiet"]) == 2
    assert main(["report", str(tmp_path / "nothing")]) == 2
    assert "no finished cells" in capsys.readouterr().err


def test_ray_backend_on_a_real_local_instance(tmp_path):
    ray = pytest.importorskip("ray") if not os.environ.get("CI") else __import__("ray")
    cells = plan(tmp_path, ["ddpg", "dnper"], ["Pendulum-v1"], [0], TINY)
    results = run_grid(cells, workers=2, backend="ray")
    assert not ray.is_initialized()  # the grid started its own instance and shut it down
    assert sorted(r["variant"] for r in results) == ["ddpg", "dnper"]
    local = plan(tmp_path / "local", ["dnper"], ["Pendulum-v1"], [0], TINY)
    [same] = run_grid(local, workers=1)
    ray_dnper = next(r for r in results if r["variant"] == "dnper")
    assert same["final_return"] == ray_dnper["final_return"]  # the same cell gives the same run anywhere


def test_convergence_episode_by_hand():
    flat_then_up = [-100.0] * 30 + list(np.linspace(-100, 0, 20)) + [0.0] * 50
    # final level 0, rise 100, band 10: the 10-episode average over episodes 44-53 is -11.05 (the ramp's
    # -31.6, -26.3, -21.1, -15.8, -10.5, -5.3 and four zeros), over 45-54 it is -7.9: episode 54
    assert convergence_episode(flat_then_up) == 54
    assert convergence_episode([1.0] * 10) is None  # too short to tell
    noisy = np.r_[np.full(40, -1000.0), np.full(60, -150.0)] + np.random.default_rng(0).normal(0, 20, 100)
    assert 45 <= convergence_episode(noisy) <= 50


def test_summarize_and_paper_arithmetic():
    s = summarize([1.0, 2.0, 3.0, 4.0, None])
    assert s["n"] == 4 and s["missing"] == 1 and s["mean"] == 2.5
    assert s["ci_low"] <= 2.5 <= s["ci_high"] and s["iqm"] == 2.5
    assert summarize([None])["n"] == 0
    assert decrease_rate(1463, 412) == pytest.approx(71.8, abs=0.05)  # Table IV, DDPG
    assert value_added(-635, -211) == 424  # Table VII, TD3
    runs = PAPER["LunarLanderContinuous-v3"]["convergence"]["ddpg"][0]
    assert np.mean(runs) == 1004  # not the printed 1192


def test_the_old_overlap_rule_by_hand():
    # kept only for the report's table of verdicts the change of rule moved
    # ours 4000 on every seed; theirs 4000/5000: the bootstrap interval of their mean is [4200, 5000],
    # above ours, so "faster" holds; with one of theirs at 4000 more it is (4000 + 4000 + 5000) / 3 with
    # an interval reaching 4000: cannot tell
    assert overlap_verdict([4000] * 5, [4000, 5000, 5000, 4000, 5000], higher_is_better=False) == HOLDS
    assert overlap_verdict([4000] * 3, [4000, 4000, 5000], higher_is_better=False) == CANNOT_TELL
    # their mean -147 is at least as good as our -150: the claim "higher return" does not hold
    assert overlap_verdict([-150.0, -140.0, -160.0], [-147.0, -137.0, -157.0], higher_is_better=True) == DOES_NOT_HOLD
    # one of our runs never reached the threshold: at most "cannot tell", even against worse runs
    assert overlap_verdict([10.0, None, 12.0], [None, None, None], False, censor=[100] * 6) == CANNOT_TELL
    # theirs never reached it within 100 steps, a lower bound above all of ours: holds
    assert overlap_verdict([10.0, 11.0, 12.0], [None, None, None], False, censor=[100] * 6) == HOLDS
    # they reach it on every seed and earlier than our censored mean (10 + 100 + 12) / 3: does not hold
    assert overlap_verdict([10.0, None, 12.0], [20.0, 25.0, 30.0], False, censor=[100] * 6) == DOES_NOT_HOLD
    with pytest.raises(ValueError, match="censor needs 6 budgets"):
        overlap_verdict([1.0, 2.0, 3.0], [1.0, 2.0, 3.0], False, censor=[100])


def load_verify_cell():
    import importlib.util
    from pathlib import Path

    script = Path(__file__).parents[1] / "experiments" / "verify_cell.py"
    spec = importlib.util.spec_from_file_location("verify_cell", script)
    verify_cell = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(verify_cell)
    return verify_cell


def verify_config(seed):
    from dnper_edu.config import Config

    return Config(algo="dnper", total_steps=600, learning_starts=200, eval_every=300, eval_episodes=1,
                  checkpoint_every=0, seed=seed)


def test_verify_cell_reruns_a_committed_cell(tmp_path, capsys):
    verify_cell = load_verify_cell()
    Trainer(verify_config(4), tmp_path / "cell").run()
    assert verify_cell.main(str(tmp_path / "cell")) == 0
    assert "same platform as the cell: checking row by row" in capsys.readouterr().out
    episodes = tmp_path / "cell" / "episodes.csv"
    episodes.write_text(episodes.read_text().replace(",200,", ",201,", 1))  # row 1: step 200 -> 201
    assert verify_cell.main(str(tmp_path / "cell")) == 1
    assert "episodes.csv differs from row 1" in capsys.readouterr().out


def test_verify_cell_on_another_platform_checks_the_final_return(tmp_path, capsys):
    import json

    verify_cell = load_verify_cell()
    grid = tmp_path / "Pendulum-v1" / "dnper"
    for seed in (0, 1, 2, 3):
        Trainer(verify_config(seed), grid / f"seed{seed}").run()
    cell = grid / "seed1"
    platform = json.loads((cell / "platform.json").read_text())
    # as if made on another machine: a CPU and a kernel choice that differ from this machine's, whatever it is
    here = platform["sessions"][-1]
    other_cpu = "Intel(R) Xeon(R) Platinum 8481C" if here["cpu"] != "Intel(R) Xeon(R) Platinum 8481C" else "AMD EPYC"
    other_capability = "AVX512" if here["cpu_capability"] != "AVX512" else "AVX2"
    for session in platform["sessions"]:
        session.update(cpu=other_cpu, cpu_capability=other_capability)
    (cell / "platform.json").write_text(json.dumps(platform))
    assert verify_cell.main(str(cell)) == 0  # the rerun is a run like the committed four
    out = capsys.readouterr().out
    assert f"another platform (cpu: {other_cpu} -> " in out
    assert f"cpu_capability: {other_capability} -> " in out and "holds" in out

    (cell / "platform.json").unlink()  # a cell made before platforms were recorded
    assert verify_cell.main(str(cell)) == 0
    assert "another platform (platform not recorded)" in capsys.readouterr().out

    for seed in (0, 2, 3):  # a wrong answer: the committed seeds all ended far above what this code reaches
        path = grid / f"seed{seed}" / "eval.csv"
        lines = path.read_text().splitlines()
        step, episode, _, std = lines[-1].split(",")
        lines[-1] = ",".join([step, episode, str(-100.0 - seed), std])
        path.write_text("\n".join(lines) + "\n")
    (cell / "eval.csv").write_text((grid / "seed0" / "eval.csv").read_text())
    assert verify_cell.main(str(cell)) == 1
    assert "does not hold" in capsys.readouterr().out


def test_the_prediction_interval_rule_errs_as_often_as_it_says():
    verify_cell = load_verify_cell()
    rng = np.random.default_rng(0)
    trials = 4000
    committed = rng.normal(size=(trials, 5))
    new = rng.normal(size=trials)
    false_alarms = power = 0
    for values, x in zip(committed, new, strict=True):
        low, high = verify_cell.prediction_interval(list(values))
        false_alarms += not low <= x <= high
        power += not low <= x + 10.0 <= high  # a run 10 spreads away: a broken update
    assert 0.005 < false_alarms / trials < 0.016  # 1%, as the 99% interval says
    assert power / trials > 0.9


def test_seeds_needed_grows_as_the_difference_shrinks():
    from dnper_edu.study.metrics import paired_seeds_needed, verdict_rates

    spread = np.array([-3.0, -1.0, 0.0, 1.0, 3.0])  # sd 2.24
    far = paired_seeds_needed(spread + 10)
    near = paired_seeds_needed(spread + 2)
    assert far is not None and near is not None and far < near  # a small difference needs more seeds
    assert paired_seeds_needed(spread) is None  # a mean of 0: no number of seeds tells it from 0
    # the nearer boundary decides: a mean of 2 with a claim of 2.5 is 0.5 from the claim, farther from 0
    assert paired_seeds_needed(spread + 2, claimed=2.5) > near
    # at the seeds it names, normal improvements of that mean and spread clear 0 about 80% of the time
    sd = float(spread.std(ddof=1))
    assert 0.76 < verdict_rates(near, 2.0, None, sd=sd)[HOLDS] < 0.86
    assert verdict_rates(near - 3, 2.0, None, sd=sd)[HOLDS] < 0.76  # fewer seeds fall short

    assert paired_seeds_needed([1.0]) is None and paired_seeds_needed([2.0, 2.0, 2.0]) is None


def test_the_paired_interval_covers_95_percent_at_five_seeds():
    from dnper_edu.study.metrics import t_interval

    rng = np.random.default_rng(3)
    trials, covered = 4000, 0
    for _ in range(trials):
        d = rng.normal(2.0, 5.0, size=5)
        _, low, high = t_interval(d)
        covered += low <= 2.0 <= high
    assert 0.93 <= covered / trials <= 0.97


def test_the_paired_rule_errs_as_documented():
    """No true difference: "holds" about 2.5% of the time; the paper's claimed difference: "does not hold"
    at most 2.5%; a claim far above the truth is refuted; the rule can tell a wrong answer."""
    from dnper_edu.study.metrics import CANNOT_TELL, DOES_NOT_HOLD, HOLDS, paired_verdict, verdict_rates

    none = verdict_rates(5, 0.0, claimed=1.0)
    assert 0.015 < none[HOLDS] < 0.035
    claimed = verdict_rates(5, 1.0, claimed=1.0)
    assert claimed[DOES_NOT_HOLD] < 0.03 and claimed[HOLDS] > 0.3
    far = verdict_rates(5, 0.0, claimed=10.0)  # a claim of 10 spreads when there is none: refuted
    assert far[DOES_NOT_HOLD] > 0.95
    symmetric = verdict_rates(10, 0.0, claimed=None)
    assert abs(symmetric[HOLDS] - symmetric[DOES_NOT_HOLD]) < 0.01 and symmetric[CANNOT_TELL] > 0.9
    assert paired_verdict([5.0, 6.0, 4.0, 5.5, 4.5], claimed=20.0) == HOLDS  # better (the report adds: not by 20)
    assert paired_verdict([-5.0, -6.0, -4.0, -5.5, -4.5], claimed=5.0) == DOES_NOT_HOLD
    assert paired_verdict([-1.0, 0.5, 0.2, -0.5, 1.0], claimed=50.0) == DOES_NOT_HOLD  # excludes the claim
    assert paired_verdict([-1.0, 2.0, 0.5, -0.5, 1.0], claimed=1.5) == CANNOT_TELL  # [-1.0, 1.8]: both allowed
    assert paired_verdict([1.0]) == CANNOT_TELL  # one seed tells nothing


def test_the_simulated_rule_is_the_rule():
    """verdict_shares (every simulation of the rule calls it) says, row by row, what paired_verdict says."""
    from dnper_edu.study.metrics import paired_verdict, verdict_shares

    rng = np.random.default_rng(2)
    for claimed in (None, 1.0):
        d = rng.normal(0.5, 1.0, size=(300, 5))
        said = [paired_verdict(list(row), claimed=claimed) for row in d]
        shares = verdict_shares(d, claimed)
        for verdict in (HOLDS, DOES_NOT_HOLD, CANNOT_TELL):
            assert shares[verdict] == said.count(verdict) / len(said), (claimed, verdict)
    with pytest.raises(AssertionError, match="trials, seeds"):
        verdict_shares(np.zeros(5))


def test_probability_of_improvement_by_hand():
    from dnper_edu.study.metrics import probability_of_improvement

    assert probability_of_improvement([1.0, 3.0], [2.0, 2.0]) == 0.5
    assert probability_of_improvement([3.0, 3.0], [1.0, 2.0]) == 1.0
    assert probability_of_improvement([1.0], [1.0]) == 0.5


def test_the_old_rules_simulated_rates_are_the_rules_own():
    """overlap_rates is a vectorised copy of overlap_verdict's decision: the two must agree on the same kind
    of data (and the old rule must show the flaw it was replaced for: "does not hold" about half the time)."""
    from dnper_edu.study.metrics import overlap_rates

    rates = overlap_rates(trials=1000)
    assert 0.44 < rates[DOES_NOT_HOLD] < 0.56 and rates[HOLDS] < 0.05 and 0.79 < rates["coverage"] < 0.88
    rng = np.random.default_rng(1)
    said = [overlap_verdict(list(rng.normal(size=5)), list(rng.normal(size=5)), True) for _ in range(150)]
    for verdict in (HOLDS, DOES_NOT_HOLD, CANNOT_TELL):
        assert abs(said.count(verdict) / 150 - rates[verdict]) < 0.1
