r"""``dnper-edu``: train, evaluate, plot (and, with the reproduction tools, compare and report).

A thin layer over the Python API: it turns options into a `dnper_edu.config.Config`,
runs the `dnper_edu.training.Trainer` with a rich progress bar, and turns every user
error into one line on stderr and a non-zero exit (``--debug`` shows the traceback instead).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import signal
import sys
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from .config import Config, field_help, setting_field, setting_help
from .control import Control
from .errors import ConfigError, DnperError, require_extra

PROG = "dnper-edu"

#: option names that differ from the config field name
ALIASES = {"env_id": "env"}


def option_flag(name: str) -> str:
    """The command-line option of a `Config` setting: ``--buffer-size`` for ``buffer_size``, ``--env``."""
    return "--" + ALIASES.get(name, name).replace("_", "-")


class OneLineParser(argparse.ArgumentParser):
    """argparse, but a usage error is one line (plus a pointer to --help) and exit status 2."""

    def error(self, message: str) -> None:  # type: ignore[override]
        self.exit(2, f"{self.prog}: error: {message} (see {self.prog} --help)\n")


def add_config_options(parser: argparse.ArgumentParser) -> None:
    """One option per config field (``--buffer-size``, ``--env``, ...), all optional."""
    group = parser.add_argument_group("settings (see docs: every default and why)")
    for f in dataclasses.fields(Config):
        flag = option_flag(f.name)
        if str(f.type).startswith("bool"):  # a switch: --portable
            group.add_argument(flag, dest=f.name, default=None, action="store_const", const="true",
                               help=f"{field_help(f.name)} [a switch; default off]")
            continue
        group.add_argument(flag, dest=f.name, default=None, metavar=f.name.upper(), help=setting_help(f.name))
    parser.add_argument("--config", type=Path, default=None, help="a JSON file of settings (options override it)")


def config_from_args(args: argparse.Namespace, base: dict[str, Any] | None = None) -> Config:
    """Settings from --config, then from the options; every value is checked by `Config`."""
    values: dict[str, Any] = dict(base or {})
    if getattr(args, "config", None) is not None:
        values.update(Config.load(args.config).to_dict())
    for f in dataclasses.fields(Config):
        raw = getattr(args, f.name, None)
        if raw is not None:
            values[f.name] = parse_setting(f, raw)
    return Config.from_dict(values)


def parse_setting(f: dataclasses.Field, raw: str) -> Any:
    """Turn an option's text into the field's type; a bad text names the option."""
    t = str(f.type)
    option = option_flag(f.name)
    if "None" in t and raw.lower() == "none":
        return None
    try:
        if t.startswith("int"):
            return int(raw)
        if t.startswith("float"):
            return float(raw)
    except ValueError:
        kind = "an integer" if t.startswith("int") else "a number"
        raise ConfigError(f"{option} must be {kind}, got {raw!r}") from None
    return raw


def build_parser() -> argparse.ArgumentParser:
    parser = OneLineParser(prog=PROG, description="Train and study DNPER-DDPG, DDPG, PER-DDPG and TD3.")
    parser.add_argument("--debug", action="store_true", help="show tracebacks instead of one-line errors")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)

    p = sub.add_parser("train", help="train one agent; writes a run folder")
    add_config_options(p)
    p.add_argument("--out", type=Path, default=None, help="run folder (default: runs/ALGO-ENV-sSEED-TIME)")
    p.add_argument("--resume", type=Path, default=None, metavar="RUN_DIR", help="continue a run from its checkpoint")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)

    p = sub.add_parser("eval", help="evaluate a run's checkpoint without exploration noise")
    p.add_argument("run_dir", type=Path)
    p.add_argument("--episodes", type=int, default=10)
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)

    p = sub.add_parser("plot", help="write a PNG of a run's learning curve")
    p.add_argument("run_dir", type=Path)
    p.add_argument("--out", type=Path, default=None, help="PNG path (default: RUN_DIR/learning_curve.png)")
    p.add_argument("--window", type=int, default=10, help="moving-average window in episodes")
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)

    p = sub.add_parser("compare", help="run a grid of algorithms x environments x seeds (resumable, parallel)")
    p.add_argument("--algos", default="ddpg,per-ddpg,td3,dnper",
                   help="comma-separated: ddpg, per-ddpg, td3, dnper, ppo, dnper-no-reward, dnper-actor-q1, "
                        "dnper-uniform")
    p.add_argument("--envs", default="Pendulum-v1", help="comma-separated environment ids")
    p.add_argument("--seeds", default="0-4", help="e.g. 0-4 or 0,1,2")
    p.add_argument("--total-steps", type=int, default=None, help="steps per cell (default: from the budgets)")
    p.add_argument("--budgets", type=Path, default=None,
                   help="JSON: environment id -> settings (total_steps, eval_every, ...); "
                        "default: the committed reproduction's (experiments/budgets.json)")
    p.add_argument("--out", type=Path, default=Path("runs/compare"), help="grid folder")
    p.add_argument("--workers", type=int, default=None, help="parallel cells (default: one per core)")
    p.add_argument("--backend", choices=("local", "ray"), default="local", help="local process pool or Ray")
    p.add_argument("--ray-address", default=None, help="Ray cluster address (default: start Ray locally)")
    p.add_argument("--portable", action="store_true",
                   help="train every cell on portable kernels (any x86-64 computes the same bits; slower)")
    p.add_argument("--quiet", action="store_true")
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)

    p = sub.add_parser("report", help="tables like the paper's IV-IX and a Figure 6 per environment")
    p.add_argument("grid_dir", type=Path)
    p.add_argument("--previous", type=Path, default=None,
                   help="previous.json of an earlier reproduction: adds a table of what changed")
    p.add_argument("--debug", action="store_true", default=argparse.SUPPRESS, help=argparse.SUPPRESS)
    return parser


def runnable(prog: str) -> str:
    """How to type command ``prog`` (``dnper-edu``, ``dnper-tui``) of this installation in a shell here: its
    name if PATH finds it (an activated virtual environment), else its path (``.venv/bin/dnper-edu``)."""
    import os
    import shutil

    folder = Path(sys.executable).parent  # the scripts folder of this installation (bin/, or Scripts/)
    installed = next((folder / name for name in (prog, f"{prog}.exe") if (folder / name).exists()), None)
    found = shutil.which(prog)
    if installed is None:
        module = "dnper_tui.cli" if prog == "dnper-tui" else "dnper_edu.cli"
        return prog if found else f"{Path(sys.executable).name} -m {module}"
    if found and Path(found).resolve() == installed.resolve():
        return prog
    try:
        relative = os.path.relpath(installed)
    except ValueError:  # (another drive, on Windows)
        return str(installed)
    return str(installed) if relative.startswith("..") else relative


def default_run_dir(config: Config) -> Path:
    stamp = time.strftime("%Y%m%d-%H%M%S")
    return Path("runs") / f"{config.algo}-{config.env_id}-s{config.seed}-{stamp}"


class StopOnSignal:
    """SIGINT / SIGTERM ask the loop to stop at the next safe point (after the current step);
    a second signal interrupts at once. Remembers which signal arrived, for the exit status."""

    def __init__(self, control: Control) -> None:
        self.control = control
        self.received: int | None = None
        self._previous: dict[int, Any] = {}

    def _handle(self, signum: int, frame: Any) -> None:
        self.received = signum
        self.control.stop()
        for sig, handler in self._previous.items():  # a second signal: default behaviour
            signal.signal(sig, handler)

    def __enter__(self) -> StopOnSignal:
        for sig in (signal.SIGINT, signal.SIGTERM):
            self._previous[sig] = signal.signal(sig, self._handle)
        return self

    def __exit__(self, *exc: Any) -> None:
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)

    @property
    def exit_status(self) -> int:
        return 128 + int(self.received) if self.received is not None else 0


def resume_total_steps(args: argparse.Namespace) -> int | None:
    """With ``--resume``: the new ``--total-steps`` if one was given (a run continues with its own settings;
    any other setting given is refused in one line, as ``dnper-edu train`` and ``dnper-tui`` both do)."""
    overrides = {f.name for f in dataclasses.fields(Config) if getattr(args, f.name, None) is not None}
    if overrides - {"total_steps"}:
        raise ConfigError(
            f"--resume continues a run with its own settings; only --total-steps may change "
            f"(got --{sorted(overrides - {'total_steps'})[0].replace('_', '-')})"
        )
    return int(parse_setting(setting_field("total_steps"), args.total_steps)) if args.total_steps else None


def cmd_train(args: argparse.Namespace) -> int:
    from .progress import TrainingProgress
    from .training import Trainer

    if args.resume is not None:
        total = resume_total_steps(args)
        progress = TrainingProgress(disable=args.quiet)
        control = Control()
        trainer = Trainer.resume(args.resume, observers=[progress], control=control, total_steps=total)
        run_dir = args.resume
    else:
        config = config_from_args(args)
        run_dir = args.out or default_run_dir(config)
        if config.algo == "ppo":
            require_extra("stable_baselines3")  # before anything is created
            from .study.sb3 import train_ppo

            train_ppo(config, run_dir)
            print(f"run folder: {run_dir}   (plot it: {runnable(PROG)} plot {run_dir})")
            return 0
        progress = TrainingProgress(disable=args.quiet)
        control = Control()
        trainer = Trainer(config, run_dir, observers=[progress], control=control)
    with StopOnSignal(control) as stopper, progress.attach(trainer):
        result = trainer.run()
    if result.reason == "stopped":
        print(
            f"stopped at step {result.steps} of {trainer.config.total_steps} (episode {result.episodes}); "
            f"checkpoint saved in {run_dir}\nresume with: {runnable(PROG)} train --resume {run_dir}",
            file=sys.stderr,
        )
        return stopper.exit_status or 130
    final = result.final_eval
    if final is None and result.reason == "done":
        print(f"the run in {run_dir} had already finished its {trainer.config.total_steps} steps")
    if final is not None:
        print(f"final evaluation ({trainer.config.eval_episodes} episodes, no noise): "
              f"{final.mean_return:.1f} +- {final.std_return:.1f}")
    print(f"run folder: {run_dir}   (plot it: {runnable(PROG)} plot {run_dir})")
    return 0


def cmd_eval(args: argparse.Namespace) -> int:
    from .evaluation import evaluate, load_agent
    from .runs import RunDir

    if args.episodes <= 0:
        raise ConfigError(f"--episodes must be a positive integer, got {args.episodes}")
    if RunDir(args.run_dir).config().algo == "ppo":
        from .study.sb3 import load_ppo_run as load_agent
    from .provenance import describe, differences, platform_record
    from .runs import read_platforms
    from .training import torch_settings

    agent, config, env = load_agent(args.run_dir)
    with torch_settings(config.threads):  # the threads and float settings the run evaluated with
        returns = evaluate(agent, env, args.episodes, config.seed)
        here = platform_record()
    print(f"{config.algo} on {config.env_id}, {args.episodes} episodes without noise: "
          f"mean {returns.mean():.1f}, std {returns.std():.1f}")
    sessions = read_platforms(args.run_dir)
    trained = sessions[-1] if sessions else None  # the session that wrote the checkpoint
    print(f"trained on: {describe(trained)}")
    changed = differences(trained, here)
    if changed and trained:
        print(f"evaluated on another platform ({'; '.join(changed)}): the returns can differ from the run's "
              "eval.csv, in the last digits or, as episodes diverge, by more")
    return 0


def cmd_plot(args: argparse.Namespace) -> int:
    import matplotlib

    matplotlib.use("Agg")
    from .runs import read_run
    from .study.plots import learning_curve

    run = read_run(args.run_dir)
    out = args.out or Path(args.run_dir) / "learning_curve.png"
    fig = learning_curve(run, window=args.window)
    fig.savefig(out, dpi=120)
    print(f"wrote {out}")
    return 0


def cmd_compare(args: argparse.Namespace) -> int:
    from rich.console import Console
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    from . import __version__
    from .provenance import source_commit
    from .study.grid import VARIANTS, load_budgets, parse_seeds, plan, run_grid, write_grid_file

    if args.workers is not None and args.workers <= 0:
        raise ConfigError(f"--workers must be a positive integer, got {args.workers}")
    if args.total_steps is not None and args.total_steps <= 0:
        raise ConfigError(f"--total-steps must be a positive integer, got {args.total_steps}")
    variants = [v.strip() for v in args.algos.split(",") if v.strip()]
    envs = [e.strip() for e in args.envs.split(",") if e.strip()]
    budgets = load_budgets(args.budgets)
    from .envs import make_env

    for env_id in envs:
        make_env(env_id).close()  # an unknown or uninstalled environment fails here, before any work
    cells = plan(args.out, variants, envs, parse_seeds(args.seeds), budgets, args.total_steps,
                 base={"portable": True} if args.portable else None)
    if any(VARIANTS[v][0] == "ppo" for v in variants):  # optional parts: refused before the grid folder exists
        require_extra("stable_baselines3")
    if args.backend == "ray":
        require_extra("ray")
    write_grid_file(args.out, {"command": " ".join([PROG, *sys.argv[1:]]), "version": __version__,
                               "commit": source_commit(), "algos": variants,
                               "envs": envs, "seeds": args.seeds, "budgets": {e: budgets.get(e, {}) for e in envs},
                               "total_steps": args.total_steps})
    progress = Progress(TextColumn("[bold]cells"), BarColumn(bar_width=24), MofNCompleteColumn(),
                        TextColumn("{task.fields[running]}"), TimeElapsedColumn(), TimeRemainingColumn(),
                        console=Console(stderr=True), disable=args.quiet)
    task = progress.add_task("grid", total=len(cells), running="")

    def on_update(done: int, total: int, running: list[str], result: dict | None) -> None:
        left = total - done - len(running)
        progress.update(task, completed=done,
                        running=f"done {done}, running {len(running)}, left {left}: {', '.join(running)[:50]}")
        if result is not None and not args.quiet:
            progress.console.print(f"finished {result['env_id']} {result['variant']} seed {result['seed']}: "
                                   f"final return {result['final_return']:.1f}")

    with progress:
        run_grid(cells, workers=args.workers, backend=args.backend, ray_address=args.ray_address,
                 on_update=on_update)
    print(f"grid folder: {args.out} ({len(cells)} cells)   (tables and figures: {runnable(PROG)} report {args.out})")
    return 0


def cmd_report(args: argparse.Namespace) -> int:
    from .study.report import write_report

    if args.previous is not None and not args.previous.exists():
        raise ConfigError(f"--previous {args.previous} does not exist")
    path = write_report(args.grid_dir, args.previous)
    print(f"wrote {path} (and figures and results.json beside it)")
    warning = json.loads((path.parent / "results.json").read_text()).get("platform_warning")
    if warning:
        print(f"{PROG} report: warning: {warning} (see the report's Platform section)", file=sys.stderr)
    return 0


COMMANDS = {"train": cmd_train, "eval": cmd_eval, "plot": cmd_plot, "compare": cmd_compare, "report": cmd_report}


def wants_portable(args: argparse.Namespace) -> bool:
    """Whether this command trains on portable kernels: ``--portable``, or a resumed run that was made so
    (its config.json says; read before torch and NumPy load, which is when the kernels are chosen)."""
    if getattr(args, "portable", None) in (True, "true"):
        return True
    resume = getattr(args, "resume", None)
    if resume is not None and (Path(resume) / "config.json").exists():
        try:
            return json.loads((Path(resume) / "config.json").read_text()).get("portable") is True
        except (json.JSONDecodeError, UnicodeDecodeError):
            return False  # (the resume itself says what is wrong with the file)
    return False


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        if wants_portable(args):
            from .portable import enable

            enable()
        return COMMANDS[args.command](args)
    except DnperError as err:
        if args.debug:
            raise
        print(f"{PROG} {args.command}: error: {err}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
