"""dnper-tui: pilot tests on a short real training run, resizing, no colour, snapshots."""

import asyncio
import os

import numpy as np
import pytest

from dnper_edu import Trainer
from dnper_edu.runs import load_checkpoint
from dnper_tui.app import DnperTui, main
from dnper_tui.session import ThreadSession, make_session
from dnper_tui.widgets import STEP_COLUMNS, StepTable

from .conftest import tiny


def small(**changes):
    return tiny(total_steps=200_000, learning_starts=200, log_every=20, **changes)


async def wait_for(pilot, condition, timeout=30.0):
    for _ in range(int(timeout / 0.05)):
        await pilot.pause(0.05)
        if condition():
            return
    raise AssertionError("timed out waiting for the app")


def number(text):
    """A compact number of the step table back to a float ("-1.2k" is -1200)."""
    return float(text[:-1]) * 1e3 if text.endswith("k") else float(text)


def shown_step(app):
    snap = app.model.snapshot
    return -1 if snap is None else snap.step


@pytest.mark.parametrize("backend", ["process", "thread"])
def test_header_counts_pause_stops_step_key_is_one_update_quit_checkpoints(tmp_path, backend):
    session = make_session(backend, config=small(), run_dir=str(tmp_path / "run"))
    app = DnperTui(session)
    seen = {}

    async def scenario():
        async with app.run_test(size=(120, 40)) as pilot:
            await wait_for(pilot, lambda: shown_step(app) > 300, timeout=60)
            first = shown_step(app)
            await wait_for(pilot, lambda: shown_step(app) > first)  # the header keeps counting
            assert "RUNNING" in str(app.query_one("#status").render())

            await pilot.press("space")
            await wait_for(pilot, lambda: app.model.paused_at is not None)
            frozen, updates = app.model.paused_at
            seen["frozen"] = frozen
            await pilot.pause(1.0)
            assert shown_step(app) == frozen  # pause stops the step counter
            assert "PAUSED" in str(app.query_one("#status").render())

            await pilot.press("n")
            await wait_for(pilot, lambda: app.model.trace is not None and app.model.trace["update"] == updates + 1)
            await wait_for(pilot, lambda: app.model.paused_at == (frozen + 1, updates + 1))
            await pilot.pause(0.6)
            assert app.model.paused_at == (frozen + 1, updates + 1)  # exactly one update, one env step
            await pilot.press("3")
            await pilot.pause(0.3)
            table = app.query_one(StepTable)
            trace = app.model.trace
            assert table.row_count == len(trace["indices"])
            first_row = table.get_row_at(0)
            rank_order = np.argsort(trace["ranks"], kind="stable")
            headers = [h for _, h in STEP_COLUMNS]
            assert first_row[headers.index("slot")] == str(trace["indices"][rank_order[0]])
            y_shown = number(first_row[headers.index("y 11")])
            assert y_shown == pytest.approx(trace["y"][rank_order[0]], rel=6e-3, abs=1e-3)  # 3 significant digits
            p_shown = number(first_row[headers.index("p 14")])
            assert p_shown == pytest.approx(trace["priority"][rank_order[0]], rel=6e-3, abs=1e-3)

            await pilot.press("q")
            await pilot.pause(0.5)

    asyncio.run(scenario())
    assert session.join(timeout=5) and not session.alive  # the worker ended
    state = load_checkpoint(tmp_path / "run" / "checkpoint.pt")
    assert state["counters"]["step"] == seen["frozen"] + 1


def test_resizing_and_small_terminals_do_not_crash():
    session = ThreadSession(config=small())
    app = DnperTui(session)

    async def scenario():
        async with app.run_test(size=(80, 24)) as pilot:
            await wait_for(pilot, lambda: shown_step(app) > 250)
            assert app.has_class("narrow")
            for size in [(120, 40), (60, 18), (200, 60), (80, 24)]:
                await pilot.resize_terminal(*size)
                for tab in "123":
                    await pilot.press(tab)
                    await pilot.pause(0.3)
            assert not app.has_class("narrow") or app.size.width < 100
            await pilot.press("q")

    asyncio.run(scenario())
    assert session.join(timeout=5)


def test_no_colour(monkeypatch):
    monkeypatch.setenv("NO_COLOR", "1")
    session = ThreadSession(config=small())
    app = DnperTui(session)
    assert app.no_color

    async def scenario():
        async with app.run_test(size=(100, 30)) as pilot:
            await wait_for(pilot, lambda: shown_step(app) > 250)
            await pilot.press("2")
            await pilot.pause(0.5)
            await pilot.press("q")

    asyncio.run(scenario())
    assert session.join(timeout=5)


def test_cli_errors_are_one_line(capsys, tmp_path):
    assert main(["--env", "CartPole-v1"]) == 2
    err = capsys.readouterr().err
    assert "Discrete action space" in err and len(err.strip().splitlines()) == 1
    assert main(["--buffer-size", "-5"]) == 2
    assert "buffer_size must be an integer > 0" in capsys.readouterr().err
    assert main(["--resume", str(tmp_path / "missing")]) == 2
    assert "no checkpoint" in capsys.readouterr().err


def paused_app():
    """A deterministic app for snapshots: 1400 steps trained, then paused, no run folder."""
    trainer = Trainer(tiny(total_steps=5000, learning_starts=400, log_every=25, eval_every=700))
    session = ThreadSession(trainer=trainer, paused=False)
    trainer.run(steps=1400)
    session.control.pause()
    return DnperTui(session)


@pytest.mark.parametrize("size", [(80, 24), (120, 40)])
@pytest.mark.parametrize("tab", ["1", "2"])
def test_snapshot(snap_compare, size, tab):
    os.environ.pop("NO_COLOR", None)
    app = paused_app()

    async def settle(pilot):
        # wait for the state itself (not for a time): the final snapshot of the paused run is shown
        await wait_for(pilot, lambda: app.model.meta is not None and shown_step(app) == 1400)
        await pilot.press(tab)
        await pilot.pause(0.6)

    try:
        assert snap_compare(app, terminal_size=size, run_before=settle)
    finally:
        app.session.stop()
        app.session.join(timeout=5)


def test_ten_fast_n_presses_run_ten_updates():
    session = ThreadSession(config=small(), paused=True)
    app = DnperTui(session)

    async def scenario():
        async with app.run_test(size=(120, 40)) as pilot:
            await wait_for(pilot, lambda: app.model.paused_at is not None, timeout=60)
            _, updates = app.model.paused_at
            for _ in range(10):
                await pilot.press("n")  # as fast as the keyboard sends them
            await wait_for(pilot, lambda: app.model.trace is not None and app.model.trace["update"] == updates + 10,
                           timeout=60)
            await pilot.pause(1.0)
            assert app.model.trace["update"] == updates + 10 and app.queued_steps == 0
            assert session.control.state == "paused"
            await pilot.press("q")

    asyncio.run(scenario())
    assert session.join(timeout=10)


def step_tab_app():
    """A deterministic app paused after one traced update, on the Step tab."""
    trainer = Trainer(tiny(total_steps=5000, learning_starts=400, log_every=25, eval_every=700))
    trainer.run(steps=800)
    session = ThreadSession(trainer=trainer, paused=True)
    return DnperTui(session)


def test_snapshot_step_tab_80x24_every_column(snap_compare):
    os.environ.pop("NO_COLOR", None)
    app = step_tab_app()

    async def settle(pilot):
        await wait_for(pilot, lambda: app.model.paused_at is not None)
        await pilot.press("3")
        await pilot.press("n")
        await wait_for(pilot, lambda: app.model.trace is not None and app.model.paused_at is not None
                       and app.model.paused_at[0] == 801)
        await pilot.pause(0.6)
        # every column of eq. 8 to 14 is on screen at 80 columns, no scrolling
        table = app.query_one(StepTable)
        assert sum(c.get_render_width(table) for c in table.ordered_columns) <= 80

    try:
        assert snap_compare(app, terminal_size=(80, 24), run_before=settle)
    finally:
        app.session.stop()
        app.session.join(timeout=5)
