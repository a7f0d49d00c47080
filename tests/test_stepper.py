"""The notebook stepper, without a browser: its buttons, its table and its sliders."""

import numpy as np
import pytest

from dnper_edu.config import Config
from dnper_edu.course.stepper import Stepper, table_html, trace_rows
from dnper_edu.replay import rank_probabilities


def tiny(**changes):
    return Config(total_steps=100_000, learning_starts=100, batch_size=16, hidden_sizes=(16, 16), eval_every=0,
                  checkpoint_every=0, **changes)


@pytest.fixture
def stepper():
    s = Stepper(tiny())
    yield s
    s.close()


def test_one_update_button_runs_exactly_one_update(stepper):
    stepper.step_button.click()
    assert stepper.trainer.agent.n_updates == 1 and stepper.trace["update"] == 1
    stepper.step10_button.click()
    assert stepper.trainer.agent.n_updates == 11 and stepper.trace["update"] == 11
    assert stepper.control.state == "paused"
    step = stepper.trainer.step
    stepper.step_button.click()
    assert stepper.trainer.step == step + 1  # one update is one environment step once learning runs


def test_the_table_is_the_trace(stepper):
    stepper.step(3)
    trace = stepper.trace
    rows = trace_rows(trace, stepper.columns, stepper.written)
    headers = [c.header for c in stepper.columns]
    assert len(rows) == len(trace["indices"]) == 16
    for i, row in enumerate(rows):
        assert row[headers.index("slot")] == str(trace["indices"][i])
        assert float(row[headers.index("y 11")]) == pytest.approx(trace["y"][i], rel=1e-4, abs=1e-4)
        assert float(row[headers.index("p 14")]) == pytest.approx(trace["priority"][i], rel=1e-3, abs=1e-4)
        assert float(row[headers.index("P 12")]) == pytest.approx(trace["probabilities"][i], rel=1e-3)
        # eq. 8 and 9 can be redone from the row: y_i = r + gamma (1 - d) Q'_i
        r, discount = float(row[headers.index("r")]), float(row[headers.index("γ(1-d)")])
        for k in (1, 2):
            q_next = float(row[headers.index(f"Q{k}'")])
            assert float(row[headers.index(f"y{k} {7 + k}")]) == pytest.approx(r + discount * q_next, rel=1e-3,
                                                                               abs=1e-3)
    html = stepper.table.value
    assert html == table_html(trace, stepper.columns, stepper.written, stepper.row.value)
    assert str(trace["indices"][0]) in html
    # the priority written back for a slot drawn once is its p; for a slot drawn twice, the mean of its copies
    for slot in np.unique(trace["indices"]):
        copies = trace["priority"][trace["indices"] == slot]
        assert stepper.written[trace["indices"] == slot][0] == pytest.approx(copies.mean(), rel=1e-6)


def test_the_sliders_hold_the_configs_own_values_exactly():
    """Shown in a browser, a float slider snaps its value to its step and sends it back: tau 0.005 became
    0.0050119 without anyone touching it (experiments/stepper_in_jupyterlab.py saw it)."""
    s = Stepper(tiny(tau=0.0037, alpha=0.63, beta0=0.41, noise_sigma=0.27))
    try:
        for slider, value in [(s.tau, 0.0037), (s.alpha, 0.63), (s.beta0, 0.41), (s.sigma, 0.27)]:
            assert slider.value == value and value in [v for _, v in slider.options]
        assert [v for _, v in s.tau.options] == sorted(v for _, v in s.tau.options)
    finally:
        s.close()


def test_sliders_change_the_next_update(stepper):
    stepper.step(1)
    stepper.alpha.value = 1.5
    stepper.tau.value = 0.05
    stepper.sigma.value = 0.5
    stepper.beta0.value = 0.9
    cfg = stepper.trainer.config
    assert (cfg.alpha, cfg.tau, cfg.noise_sigma, cfg.beta0) == (1.5, pytest.approx(0.05), 0.5, 0.9)
    assert stepper.trainer.agent.config.tau == pytest.approx(0.05) and stepper.trainer.noise.sigma == 0.5
    stepper.step(1)
    trace = stepper.trace
    n = stepper.trainer.buffer.size
    np.testing.assert_allclose(trace["probabilities"], rank_probabilities(n, 1.5)[trace["ranks"] - 1])
    assert trace["beta"] > 0.9


def test_the_sample_path_and_figure(stepper):
    stepper.step(2)
    stepper.row.value = 5
    text = stepper.path.value
    assert "u = " in text and f"rank {stepper.trace['ranks'][5]}" in text and "segment 5" in text
    assert "y1 = r + γ(1-d)·Q1' = " in text and "y2 = r + γ(1-d)·Q2' = " in text
    assert "a1' = " in text and "a2' = " in text
    assert stepper.figure.value[:4] == b"\x89PNG"


@pytest.mark.parametrize("algo", ["ddpg", "per-ddpg", "td3"])
def test_every_algorithm_steps_and_shows_only_its_own_columns(algo):
    s = Stepper(tiny(algo=algo))
    try:
        s.step(2)
        headers = [c.header for c in s.columns]
        rows = trace_rows(s.trace, s.columns, s.written)
        assert "-" not in rows[0]  # every column shown is one the algorithm computes
        assert ("rank" in headers) == (algo == "per-ddpg") and ("p 14" not in headers)
        if algo in ("ddpg", "td3"):
            assert "uniform replay" in s.path.value
        if algo in ("ddpg", "per-ddpg"):
            assert "y 3" in headers and "|δ| 7" in headers and "y2 9" not in headers and "Q2" not in headers
            assert "y = r + γ(1-d)·Q' = " in s.path.value
        else:  # td3: no eq. 10 (it prioritises nothing), and one target action for both critics
            assert "y1 8" in headers and "y 11" in headers and "δ 10" not in headers
            assert "at one target action for both, a' = " in s.path.value and "a2'" not in s.path.value
    finally:
        s.close()
