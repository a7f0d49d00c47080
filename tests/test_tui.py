"""dnper-tui: pilot tests on a short real training run, resizing, no colour, snapshots."""

import asyncio
import os

import numpy as np
import pytest

from dnper_edu import Config, Trainer
from dnper_edu.runs import load_checkpoint
from dnper_tui.app import DnperTui, main
from dnper_tui.model import Model, status_text
from dnper_tui.session import ThreadSession, make_session
from dnper_tui.widgets import StepTable

from .conftest import tiny
from .tui_script import ScriptedSession

os.environ["TEXTUAL_ANIMATIONS"] = "none"  # a tab switch draws its end state at once (snapshots under load)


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
            headers = [c.header for c in table.shown]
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
    assert "not a run folder" in capsys.readouterr().err
    assert main(["--algo", "ppo", "--out", str(tmp_path / "p")]) == 2
    err = capsys.readouterr().err
    assert "ppo comes from Stable-Baselines3" in err and len(err.strip().splitlines()) == 1
    assert main(["--replay", "uniform", "--priority", "td"]) == 2
    assert "needs rank-based replay" in capsys.readouterr().err


def paused_app(algo="dnper"):
    """An app for snapshots: a scripted run (fixed numbers, the same on every CPU) paused at step 1400."""
    return DnperTui(ScriptedSession(algo, steps=1400))


@pytest.mark.parametrize("size", [(120, 40), (80, 24)])
@pytest.mark.parametrize("tab", ["1", "2"])
def test_snapshot(snap_compare, size, tab):
    os.environ.pop("NO_COLOR", None)
    app = paused_app()

    async def settle(pilot):
        # wait for the state itself (not for a time): the final snapshot of the paused run is shown
        await wait_for(pilot, lambda: app.model.meta is not None and shown_step(app) == 1400)
        await pilot.press(tab)
        await pilot.pause(0.6)
        app.refresh_view()  # (drawn now, whatever the machine's load)
        await pilot.pause(0.6)

    try:
        assert snap_compare(app, terminal_size=size, run_before=settle)
    finally:
        app.session.stop()
        app.session.join(timeout=5)


@pytest.mark.parametrize("algo", ["ddpg", "td3", "dnper"])
@pytest.mark.parametrize("tab", ["2", "3"])
def test_snapshot_each_algorithm_shows_only_what_it_has(snap_compare, algo, tab):
    """At 80 x 24: DDPG's Step tab has one critic's columns under eq. 3 and 7; TD3's and DDPG's Buffer tab show
    uniform replay (the ring, P = 1/S); DNPER-DDPG's show every number of eq. 8 to 14 and the rank plots."""
    os.environ.pop("NO_COLOR", None)
    app = DnperTui(ScriptedSession(algo, steps=800))

    async def settle(pilot):
        await wait_for(pilot, lambda: app.model.paused_at is not None)
        await pilot.press(tab)
        if tab == "3":
            await pilot.press("n")
            await wait_for(pilot, lambda: app.model.trace is not None and app.model.paused_at[0] == 801)
        await pilot.pause(0.6)
        app.refresh_view()
        await pilot.pause(0.6)

    try:
        assert snap_compare(app, terminal_size=(80, 24), run_before=settle)
    finally:
        app.session.stop()


def test_snapshot_a_terminal_too_small_says_so(snap_compare):
    app = paused_app()

    async def settle(pilot):
        await wait_for(pilot, lambda: app.model.meta is not None)
        await pilot.pause(0.5)

    assert snap_compare(app, terminal_size=(40, 12), run_before=settle)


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


def screen_lines(svg: str) -> list[str]:
    """The text rows of an exported screenshot, top to bottom."""
    import html
    import re

    rows: dict[float, list[tuple[int, str]]] = {}
    spans = re.findall(r'<text[^>]*x="([\d.]+)" y="([\d.]+)" textLength="([\d.]+)"[^>]*>(.*?)</text>', svg)
    for x, y, length, body in spans:
        body = html.unescape(body).replace("\xa0", " ")
        width = float(length) / max(1, len(body))  # one terminal cell
        rows.setdefault(float(y), []).append((round(float(x) / width), body))
    lines = []
    for _, cells in sorted(rows.items()):
        line = [" "] * (max(c + len(t) for c, t in cells) + 1)
        for c, t in cells:
            line[c:c + len(t)] = t
        lines.append("".join(line).rstrip())
    return lines


COLLISION = r"├[0-9.ek+-]+┤"  # a right-axis label running into the next plot's left-axis label


def test_the_collision_check_catches_labels_that_run_together():
    import re

    assert re.search(COLLISION, "10.0┤⣀⣀⡠⠤├50.0-75.0┤⣀⣀⣀")
    assert not re.search(COLLISION, "10.0┤⣀⣀⡠⠤├75.0 -25.0┤⣀⣀⣀")


@pytest.mark.parametrize("tab", ["1", "2"])
def test_80x24_every_panel_is_readable(tab):
    """The small layout: every title is there, and no two axis labels run into each other."""
    import re

    app = paused_app()
    screen = {}

    async def scenario():
        async with app.run_test(size=(80, 24)) as pilot:
            await wait_for(pilot, lambda: app.model.meta is not None and shown_step(app) == 1400)
            await pilot.press(tab)
            await pilot.pause(0.6)
            app.refresh_view()
            await pilot.pause(0.6)
            screen["lines"] = screen_lines(app.export_screenshot())
            app.session.stop()

    asyncio.run(scenario())
    app.session.join(timeout=5)
    text = "\n".join(screen["lines"])
    titles = {"1": ["returns", "loss", "Q1, Q2 (L)", "episode 7, step 1,400"],
              "2": ["priorities p", "P(rank) eq.12", "IS weights eq.13", "Rank-based replay", "slots 0-",
                    "^=batch", "W=next write"]}[tab]
    for title in titles:
        assert title in text, f"{title!r} missing from\n{text}"
    assert not re.search(COLLISION, text), text


def test_resume_takes_a_new_length_and_refuses_other_settings(tmp_path, capsys):
    from dnper_tui.app import build_parser, check_before_start

    run = tmp_path / "run"
    Trainer(tiny(total_steps=300, learning_starts=100, eval_every=0), run).run()
    assert main(["--resume", str(run), "--algo", "td3"]) == 2  # like dnper-edu train: one line, exit 2
    err = capsys.readouterr().err
    assert "only --total-steps may change (got --algo)" in err and len(err.strip().splitlines()) == 1
    args = build_parser().parse_args(["--resume", str(run), "--total-steps", "500"])
    check_before_start(args)
    assert args.resume_total_steps == 500
    session = make_session("thread", resume=str(run), total_steps=args.resume_total_steps)
    assert session.trainer.config.total_steps == 500  # the finished 300-step run goes on to 500


def snap(t: float, step: int):
    """A buffer snapshot that says only when (wall time) and at which step it was taken."""
    from dnper_tui.session import BufferSnapshot

    return BufferSnapshot(**({f: None for f in BufferSnapshot.__dataclass_fields__} | {"wall_time": t, "step": step}))


def test_the_rate_restarts_when_training_resumes():
    from dnper_tui.app import Model

    model = Model()
    model.apply(snap(0.0, 0))
    model.apply(snap(1.0, 300))
    assert model.steps_per_second() == pytest.approx(300)
    # paused from t = 1 to t = 61, then resumed: the 60 s of pause must not count
    model.restart_rate()
    model.apply(snap(61.25, 375))
    model.apply(snap(61.5, 450))
    assert model.steps_per_second() == pytest.approx(300)


def test_single_steps_do_not_become_the_rate_shown_after_them():
    """n, n, n, then space: the header showed "~4 steps/s" (one step per key press) until a new rate came."""
    from dnper_tui.app import Model

    model = Model()
    model.apply(snap(0.0, 1000))
    model.apply(snap(1.0, 1300))
    model.restart_rate()  # paused: 300 steps/s is the rate to show meanwhile
    for k in range(1, 9):  # eight presses of n, half a second apart
        model.apply(snap(60.0 + k / 2, 1300 + k))
    model.restart_rate()
    assert model.last_rate == pytest.approx(300)


def test_the_help_text_is_paragraphs_the_screen_wraps():
    from dnper_tui.help import _prose

    assert _prose("one line\nof a paragraph\n\nthe next\n") == "one line of a paragraph\n\nthe next\n"


@pytest.mark.parametrize(("algo", "headers", "absent", "detail"), [
    ("ddpg", ["y 3", "|δ| 7", "Q"], ["rank", "y2 9", "p 14"], "y = r + γ(1-d)·Q' = "),
    ("per-ddpg", ["y 3", "rank", "p=|δ|+ε"], ["y2 9", "p 14"], "y = r + γ(1-d)·Q' = "),
    ("td3", ["y1 8", "y2 9", "y 11"], ["rank", "P 12", "p 14", "δ 10"], "at one target action for both, a' = "),
    ("dnper", ["y1 8", "y2 9", "δ 10", "p 14", "W 13"], ["y 3"], "y1 = r + γ(1-d)·Q1' = "),
])
def test_the_step_tab_says_what_each_algorithm_computes(algo, headers, absent, detail):
    session = ThreadSession(config=small(algo=algo), paused=True)
    app = DnperTui(session)

    async def scenario():
        async with app.run_test(size=(100, 30)) as pilot:
            await wait_for(pilot, lambda: app.model.paused_at is not None, timeout=60)
            await pilot.press("n")
            await wait_for(pilot, lambda: app.model.trace is not None, timeout=60)
            await pilot.press("3")
            await pilot.pause(0.5)
            labels = [str(c.label) for c in app.query_one(StepTable).columns.values()]
            assert set(headers) <= set(labels) and not set(absent) & set(labels), labels
            assert detail in str(app.query_one("#row-detail").render())
            await pilot.press("q")

    asyncio.run(scenario())
    assert session.join(timeout=10)


def run_scripted(app, scenario, size=(100, 30)):
    async def main():
        async with app.run_test(size=size) as pilot:
            await wait_for(pilot, lambda: app.model.paused_at is not None)
            await scenario(pilot)
            await pilot.press("q")

    asyncio.run(main())


def test_the_header_and_the_agent_line_agree_mid_run():
    """One state per refresh: the header's step and episode are those of the line under the plots."""
    import re

    session = ScriptedSession("dnper", steps=1337, paused=False)  # mid-episode, and running on
    app = DnperTui(session)
    seen = {}

    async def scenario(pilot):
        for _ in range(5):
            await pilot.pause(0.3)
            lines = screen_lines(app.export_screenshot())
            header = re.search(r"step ([\d,]+)/[\d,]+ episode (\d+)", lines[0])
            agent = next(re.search(r"episode (\d+), step ([\d,]+):", ln) for ln in lines
                         if re.search(r"episode (\d+), step ([\d,]+):", ln))
            assert header.group(1) == agent.group(2) and header.group(2) == agent.group(1), lines
            seen["step"] = header.group(1)

    async def main():
        async with app.run_test(size=(100, 30)) as pilot:
            await wait_for(pilot, lambda: app.model.meta is not None)
            await scenario(pilot)
            await pilot.press("q")

    asyncio.run(main())
    assert seen["step"] != "1,337"  # it was running: the step moved while both agreed


def test_smoothing_and_time_window_keys_change_the_plots():
    from dnper_tui.widgets import LossPlot, ReturnsPlot

    app = DnperTui(ScriptedSession("dnper", steps=14_000, total_steps=50_000))
    drawn = {}

    async def scenario(pilot):
        drawn["view0"] = (app.view.smoothing, app.view.window)
        drawn["returns_plain"] = app.query_one(ReturnsPlot).last_draw
        await pilot.press("s")
        await pilot.pause(0.3)
        drawn["view1"] = (app.view.smoothing, app.view.window)
        drawn["returns_smooth"] = app.query_one(ReturnsPlot).last_draw
        await pilot.press("w")
        await pilot.pause(0.3)
        drawn["view2"] = (app.view.smoothing, app.view.window)
        drawn["returns_window"] = app.query_one(ReturnsPlot).last_draw
        drawn["loss_window"] = app.query_one(LossPlot).last_draw

    run_scripted(app, scenario, size=(120, 40))
    assert drawn["view0"] == (10, None) and drawn["view1"] == (50, None) and drawn["view2"] == (50, 10_000)
    plain, smooth, window = drawn["returns_plain"], drawn["returns_smooth"], drawn["returns_window"]
    assert "avg 10" in plain["title"] and "avg 50" in smooth["title"]
    assert smooth["curve"] != plain["curve"]  # another moving average drawn
    assert min(window["xs"]) > 14_000 - 10_000 >= min(smooth["xs"])
    assert min(drawn["loss_window"]["xs"]) > 4_000
    # the window is in every title (no toast to cover a plot); without it, in none
    assert window["title"].startswith("last 10k: ") and drawn["loss_window"]["title"].startswith("last 10k: ")
    assert "avg 50" in drawn["loss_window"]["title"]  # s smooths the losses too, and their title says so
    assert "last 10k" not in smooth["title"]


def test_before_the_trainer_is_built_only_help_and_quit_are_offered():
    class Slow(ScriptedSession):
        def start(self):
            self.started = self._alive = True
            from dnper_tui.session import Progress

            self.events.put(Progress("importing torch, gymnasium and the training code"))

    app = DnperTui(Slow("dnper"))

    async def main():
        async with app.run_test(size=(100, 30)) as pilot:
            await pilot.pause(0.5)
            header = screen_lines(app.export_screenshot())[0]
            assert "importing torch, gymnasium and the training code ..." in header
            for action in ("pause", "resume", "step", "checkpoint"):
                assert app.check_action(action, ()) is False
            assert app.check_action("quit_training", ()) and app.check_action("help", ())
            app.fresh_folder = True  # (a new run: nothing to save before its first step)
            await pilot.press("q")
            await pilot.pause(0.1)
            assert getattr(app.session, "abandoned", False)  # not stopped after the trainer is built

    asyncio.run(main())
    assert "leaving: training had not started" in status_text(app.model, "stopping", 100).plain


def test_the_header_fits_any_width_with_its_state_and_step_first():
    """At 60 to 80 columns line 1 must not wrap over line 2: a shorter form, state and step kept."""
    from dnper_edu.algorithms import resolve_spec
    from dnper_tui.session import Started

    config = Config(algo="dnper", env_id="LunarLanderContinuous-v3", replay="uniform")
    model = Model()
    model.apply(Started(config, resolve_spec(config), 12_345, 40, "/tmp/runs/dnper-LunarLanderContinuous-v3-s0", ()))
    for width in range(58, 161, 3):
        first, second = status_text(model, "stepping", width, queued=11).plain.split("\n")
        assert len(second) <= width, (width, second)
        assert "STEPPING +11" in first and "step 12,345/20,000" in first, (width, first)
        if width >= 70:  # with no room for the run folder, the step of the last checkpoint stays
            assert second.endswith("(saved 12,345)"), (width, second)
        if len(first) > width:  # only the last form may run over (the header's ellipsis cuts its end) ...
            assert first.startswith("STEPPING"), (width, first)  # ... and it ends with the names, not the state
    assert status_text(model, "running", 160).plain.startswith("dnper, uniform replay LunarLanderContinuous-v3 seed 0")


def test_a_resumed_run_keeps_its_episode_and_its_saved_step():
    from dnper_edu.algorithms import resolve_spec
    from dnper_tui.session import Started

    config = Config(algo="dnper", total_steps=5_000)
    finished, going_on = Model(), Model()
    finished.apply(Started(config, resolve_spec(config), 5_000, 25, "/tmp/runs/x", ()))  # ended after episode 25
    going_on.apply(Started(config, resolve_spec(config), 3_000, 15, "/tmp/runs/x", ()))
    assert finished.position() == (5_000, 25) and going_on.position() == (3_000, 16)
    assert "(saved 5,000)" in status_text(finished, "done", 160).plain
    assert "(saved 3,000)" in status_text(going_on, "paused", 160).plain


def test_while_help_is_open_the_footer_offers_its_own_keys():
    app = paused_app()

    async def scenario(pilot):
        await pilot.press("question_mark")
        await pilot.pause(0.5)
        footer = screen_lines(app.export_screenshot())[-1]
        assert "esc close help" in footer and "q quit" in footer and "1 update" not in footer, footer
        help_text = str(app.screen.query_one("Static").render())
        for field in ("last ep", "best ep", "eval", "ETA", "saved", "WARM-UP", "+N queued", "~N steps/s",
                      "- steps/s", "±", "scrolls"):
            assert field in help_text, field
        await pilot.press("escape")

    run_scripted(app, scenario)


def test_the_help_scrolls_with_the_keys_it_names():
    app = paused_app()

    async def scenario(pilot):
        await pilot.press("question_mark")
        await pilot.pause(0.3)
        box = app.screen.query_one("#help")
        assert box.max_scroll_y > 0  # (at 80 x 20 it does not fit)
        await pilot.press("pagedown")
        await pilot.pause(0.2)
        paged = box.scroll_y
        await pilot.press("down")
        await pilot.pause(0.2)
        assert paged > 0 and box.scroll_y > paged, (paged, box.scroll_y)
        await pilot.press("escape")

    run_scripted(app, scenario, size=(80, 20))


def test_tui_help_lists_only_the_algorithms_it_runs(capsys):
    from dnper_tui.cli import build_parser

    text = build_parser().format_help()
    assert "ddpg, per-ddpg, td3, dnper" in text and "ppo" not in text.split("--env")[0].split("--algo")[1]


def test_a_lunar_lander_agent_line_wraps_in_a_narrow_panel_and_keeps_every_number():
    from dnper_tui.agent_view import describe, wrap_parts

    obs = np.array([0.12, 1.23, -0.05, 0.4, 0.06, 0.0, 0.0, 1.0])
    lines = wrap_parts("episode 12, step 12,345: ", describe("LunarLanderContinuous-v3", obs, np.array([0.5, -0.2])),
                       38)  # the agent panel at 100 columns
    assert all(len(line) <= 38 for line in lines) and len(lines) > 1
    text = " ".join(lines)
    for shown in ("x +0.12", "y +1.23", "tilt +3 deg", "legs 01", "engines +0.50 -0.20"):
        assert shown in text


@pytest.mark.parametrize("size", [(60, 20), (80, 20), (120, 20), (80, 24), (200, 50)])
def test_at_every_usable_size_every_training_plot_has_rows_for_its_data(size):
    from dnper_tui.widgets import LossPlot, QPlot, ReturnsPlot

    app = DnperTui(ScriptedSession("dnper", steps=1400))
    rows = {}

    async def scenario(pilot):
        await pilot.pause(0.3)
        for plot in (ReturnsPlot, LossPlot, QPlot):
            rows[plot.__name__] = app.query_one(plot).rows()
        rows["too small"] = app.has_class("tiny")

    run_scripted(app, scenario, size=size)
    assert not rows.pop("too small")
    assert min(rows.values()) >= 2, (size, rows)


def test_at_the_smallest_size_the_footer_still_offers_quit_and_help():
    app = paused_app()
    footer = []

    async def scenario(pilot):
        await pilot.pause(0.3)
        footer.append(screen_lines(app.export_screenshot())[-1])

    run_scripted(app, scenario, size=(60, 20))
    assert "q quit" in footer[0] and "? help" in footer[0], footer[0]


@pytest.mark.parametrize("algo", ["ddpg", "per-ddpg", "td3", "dnper"])
@pytest.mark.parametrize("size", [(80, 24), (120, 40), (61, 21)])
def test_every_tab_of_every_algorithm_draws_without_an_error(algo, size):
    """(A snapshot shows whatever was drawn, a half-drawn screen too: here any error ends the test.)"""
    app = DnperTui(ScriptedSession(algo, steps=700))

    async def scenario(pilot):
        for key in ("2", "3", "n", "s", "w", "1", "2"):
            await pilot.press(key)
            await pilot.pause(0.2)
            app.refresh_view()

    run_scripted(app, scenario, size=size)


@pytest.mark.parametrize(("key", "status"), [("q", 0), ("ctrl+q", 0), ("ctrl+c", 130)])
def test_ctrl_c_leaves_with_the_shells_status_for_an_interrupt(key, status):
    app = paused_app()

    async def main():
        async with app.run_test(size=(100, 30)) as pilot:
            await wait_for(pilot, lambda: app.model.paused_at is not None)
            await pilot.press(key)
            await pilot.pause(0.3)

    asyncio.run(main())
    assert (app.return_code or app.exit_status) == status  # (what dnper_tui.cli returns)


def test_events_the_lifeline_drains_still_reach_the_app():
    """The lifeline reads the child's last events while it waits for it (so that its pipe cannot fill); the
    app must still see them, a Finished above all, or it takes the ended child for a dead one (exit 2)."""
    import queue

    from dnper_edu.events import Finished
    from dnper_tui.session import _Session

    session = _Session()
    session.events = queue.Queue()
    done = Finished(600, "stopped", 2.0)
    session.events.put(done)
    session.drain()  # (the lifeline's thread)
    session.events.put("later")
    assert session.poll() == [done, "later"] and session.poll() == []


def test_the_uniform_buffer_note_and_the_step_summary_read_right():
    from dnper_edu.algorithms import resolve_spec
    from dnper_tui.panels import step_summary, uniform_notes
    from dnper_tui.session import Started

    from .tui_script import trace

    session = ScriptedSession("dnper", steps=1400)
    model = Model()
    config = Config(algo="dnper", replay="uniform")
    model.apply(Started(config, resolve_spec(config), 1400, 7, None, ()))
    model.apply(session.snapshot())
    note = uniform_notes(model).plain
    assert "P(j) = 1/N = 1/1,400 (N stored)" in note and "1/S" not in note  # S is the capacity
    assert "dnper's own rank-based replay, eq. 12-14, is off in this run" in note
    model.meta = Started(Config(algo="dnper"), resolve_spec(Config(algo="dnper")), 1400, 7, None, ())
    summary = step_summary(model, trace("dnper", 401, 1400), 1400).plain
    assert "eq. " not in summary and "(eq.10)" in summary  # "eq. 10" would break over two lines
