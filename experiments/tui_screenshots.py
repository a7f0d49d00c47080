"""The screenshots of docs/tui.md, from the app as it is: DNPER-DDPG trained for real, then shown.

    python experiments/tui_screenshots.py            # docs/assets/tui-training-80x24.png, tui-buffer-120x40.png

A Trainer with the defaults runs ``--steps`` environment steps (default 6 000, about half a minute),
then the app opens on it, paused, and Textual's SVG screenshot of each tab is turned into a PNG by
Debian's headless Chromium.
"""

from __future__ import annotations

import argparse
import asyncio
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
SHOTS = [("1", (80, 24), "tui-training-80x24.png"), ("2", (120, 40), "tui-buffer-120x40.png")]


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=6_000)
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "assets")
    args = parser.parse_args()
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        raise SystemExit("needs Debian's chromium (apt-get install chromium)")
    os.environ["TEXTUAL_ANIMATIONS"] = "none"
    from dnper_edu import Config, Trainer
    from dnper_tui.app import DnperTui
    from dnper_tui.session import ThreadSession

    trainer = Trainer(Config(total_steps=20_000, checkpoint_every=0))
    session = ThreadSession(trainer=trainer, paused=False)
    trainer.run(steps=args.steps)
    session.control.pause()
    folder = Path(tempfile.mkdtemp())
    args.out.mkdir(parents=True, exist_ok=True)
    app = DnperTui(session)

    async def shoot() -> None:
        async with app.run_test(size=SHOTS[0][1]) as pilot:
            await pilot.pause(2.0)  # the first snapshot and the plots
            for tab, size, name in SHOTS:
                await pilot.resize_terminal(*size)
                await pilot.press(tab)
                await pilot.pause(1.5)
                app.save_screenshot(filename=f"{name}.svg", path=str(folder))
            await pilot.press("q")

    asyncio.run(shoot())
    for _, size, name in SHOTS:
        width, height = size[0] * 12 + 40, size[1] * 25 + 80
        subprocess.run([chromium, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                        f"--window-size={width},{height}", f"--screenshot={args.out / name}",
                        (folder / f"{name}.svg").as_uri()], check=True, capture_output=True)
        print(args.out / name)
    return 0


if __name__ == "__main__":
    sys.exit(main())
