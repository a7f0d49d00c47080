r"""The ``dnper-tui`` command: its options, the checks made before the screen opens, and the run.

Kept apart from the app itself so that ``dnper-tui --help`` and a mistyped option answer at once,
before Textual, torch or gymnasium are imported.
"""

from __future__ import annotations

import argparse
import shutil
import sys
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from dnper_edu.cli import (
    OneLineParser,
    add_config_options,
    config_from_args,
    default_run_dir,
    resume_total_steps,
    runnable,
    wants_portable,
)
from dnper_edu.errors import ConfigError, DnperError, RunFolderError

KEYS = """\
space      pause / resume training
n          one update (pauses first); presses queue: ten presses, ten updates
c          save a checkpoint now
1 2 3      the Training, Buffer and Step tabs
s          smoothing of the curves: 1 (none), 10, 50 episodes or logged updates
w          the time window: every step, or the last 10 000
?  h  F1   this help (Esc closes it)
q          stop, save a checkpoint, leave (also Ctrl+Q, Ctrl+C, SIGTERM, SIGHUP)"""


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(
        prog="dnper-tui",
        description="Watch DNPER-DDPG (or ddpg, per-ddpg, td3) learn, and step through one update.",
        formatter_class=argparse.RawDescriptionHelpFormatter,
        epilog="keys:\n" + "\n".join("  " + line for line in KEYS.splitlines()) + "\n\nexamples:\n"
               "  dnper-tui                                   dnper on Pendulum-v1, the defaults\n"
               "  dnper-tui --algo td3 --seed 3               any setting of dnper-edu train\n"
               "  dnper-tui --paused                          start paused, step with n\n"
               "  dnper-tui --env MountainCarContinuous-v0 --noise-sigma 0.5\n"
               "  dnper-tui --resume runs/NAME                continue a run (of the CLI or of this app)\n",
    )
    add_config_options(parser)
    for action in parser._actions:  # the app runs the algorithms built here, not SB3's PPO
        if action.dest == "algo":
            action.help = "algorithm [one of ddpg, per-ddpg, td3, dnper; default dnper]"
    parser.add_argument("--out", type=Path, default=None, help="run folder [default: runs/ALGO-ENV-sSEED-TIME]")
    parser.add_argument("--resume", type=Path, default=None, metavar="RUN_DIR", help="continue a run")
    parser.add_argument("--paused", action="store_true", help="start paused (press n to step)")
    parser.add_argument("--backend", choices=("thread", "process"), default="process",
                        help="where training runs: a child process (default; as fast as headless) or a thread "
                             "of the app (slower: it shares the app's core); see docs/tui.md")
    parser.add_argument("--debug", action="store_true", help="show tracebacks instead of one-line errors")
    return parser


def check_before_start(args: argparse.Namespace) -> tuple[Any, str | None, str | None]:
    """Everything the app cannot run is refused here, before the screen opens (one line, exit 2).
    With ``--resume`` only ``--total-steps`` may be given (``args.resume_total_steps``), as for the CLI."""
    from dnper_edu.envs import make_env
    from dnper_edu.runs import RunDir

    args.resume_total_steps = None
    if args.resume is not None:
        args.resume_total_steps = resume_total_steps(args)
        folder = RunDir(args.resume)
        config = folder.config()
        if config.algo == "ppo":
            raise ConfigError(f"{folder.path} is a PPO run: dnper-tui shows dnper-edu's own algorithms only")
        folder.lock()  # one that another process is training is refused first, naming that process ...
        folder.unlock()
        folder.load_checkpoint()  # ... and a missing or broken run fails here, in one line
        make_env(config.env_id).close()
        return None, None, str(args.resume)
    config = config_from_args(args)
    if config.algo == "ppo":
        raise ConfigError("algo ppo comes from Stable-Baselines3 and has no update to step through; "
                          "dnper-tui runs ddpg, per-ddpg, td3 and dnper (train PPO with: dnper-edu train --algo ppo)")
    from dnper_edu.algorithms import resolve_spec

    resolve_spec(config)  # conflicting settings
    make_env(config.env_id).close()
    run_dir = args.out or default_run_dir(config)
    args.fresh_folder = not Path(run_dir).exists()  # made by this start: removed if nothing is trained
    if (Path(run_dir) / "config.json").exists():
        RunDir(run_dir).create(config)  # raises: the folder already holds a run
    try:
        Path(run_dir).mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise RunFolderError(f"cannot create the run folder {run_dir} ({err.strerror or err})") from None
    return config, str(run_dir), None


def main(argv: Sequence[str] | None = None) -> int:
    from .lifeline import hide_typing, hold_signals, release_signals, restore_typing

    # before any thread exists (NumPy's, Textual's): every thread inherits the block (see dnper_tui.lifeline)
    held = hold_signals()
    hide_typing()  # keys typed during the start are not echoed on the shell (Textual reads them)
    try:
        return _run(argv, held)
    finally:
        restore_typing()
        if held:
            release_signals()


def _run(argv: Sequence[str] | None, held: bool) -> int:
    args = build_parser().parse_args(argv)
    if sys.stderr.isatty():  # (the screen opens once torch, gymnasium and the app are loaded: a few seconds)
        print("dnper-tui: loading torch, gymnasium and the app ...", file=sys.stderr, flush=True)
    if wants_portable(args):  # before torch and NumPy load: that is when the kernels are chosen
        from dnper_edu.portable import enable

        enable()
    from .app import DnperTui
    from .session import make_session

    try:
        config, run_dir, resume = check_before_start(args)
        session = make_session(args.backend, config=config, run_dir=run_dir, resume=resume, paused=args.paused,
                               total_steps=args.resume_total_steps)
    except DnperError as err:
        if args.debug:
            raise
        print(f"dnper-tui: error: {err}", file=sys.stderr)
        return 2
    from .lifeline import Lifeline, hold_signals_again

    if held:
        hold_signals_again()  # (the session started multiprocessing's resource tracker, which unblocks them)
    app = DnperTui(session)
    app.fresh_folder = resume is None and getattr(args, "fresh_folder", False)
    app.lifeline = Lifeline(app, session, held=held)  # a terminal that goes away still ends the app, the run kept
    try:
        status = app.run()
    finally:
        app.lifeline.leaving = True
        over = app.model.finished is not None or app.model.failed is not None
        if session.alive and not over:  # the app ended some other way (an exception): stop, keep the checkpoint
            session.stop()
            session.join(timeout=60)
        if not session.join(timeout=5):
            session.terminate()  # its checkpoint is written (the app waited for Finished)
    meta = app.model.meta
    folder = meta.run_dir if meta else (resume or run_dir)
    if folder and app.fresh_folder and not app.model.failed and app.model.position()[0] == 0:
        shutil.rmtree(folder, ignore_errors=True)  # a start left before its first step: nothing to keep
        print(f"nothing was trained: the new run folder {folder} was removed")
    elif folder and (Path(folder) / "checkpoint.pt").exists():
        folder = Path(folder).resolve()  # the commands work from any folder, as a new shell starts elsewhere
        tui, edu = runnable("dnper-tui"), runnable("dnper-edu")
        print(f"run folder: {folder}   (resume: {tui} --resume {folder}, or {edu} train --resume {folder}; "
              f"plot: {edu} plot {folder})")
    elif folder:
        print(f"run folder: {folder} (no checkpoint was written)")
    if app.model.failed:
        print(f"dnper-tui: error: {app.model.failed}", file=sys.stderr)
    return int(status or app.exit_status or 0)


if __name__ == "__main__":
    sys.exit(main())
