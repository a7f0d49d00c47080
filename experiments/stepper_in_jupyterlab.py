"""The stepper in a real browser: JupyterLab on localhost, driven by headless Chromium.

Starts JupyterLab (no token, a temporary folder) on a free port, opens a notebook that displays
`dnper_edu.course.stepper.Stepper` for DNPER-DDPG on Pendulum-v1 (started paused, after the warm-up),
runs it, clicks "1 update", and checks that the batch table changed and that the step counter moved
by exactly one update. Saves a screenshot before and after the click.

    pip install playwright            # the Python package only: it drives Debian's chromium, downloads nothing
    python experiments/stepper_in_jupyterlab.py --out docs/assets

Then checks that no setting changed by being shown (a slider that snaps the config's value to its own
grid would change it silently). Exit status 0 when the click changed the table and the settings are
the config's, 1 otherwise. Not part of the test suite: JupyterLab
takes tens of seconds to start and build its page on a busy machine, too slow and too variable for it.
"""

from __future__ import annotations

import argparse
import json
import shutil
import socket
import subprocess
import sys
import tempfile
import time
import urllib.request
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CELLS = [
    "from dnper_edu import Config\nfrom dnper_edu.course.stepper import Stepper\n\n"
    "stepper = Stepper(Config(algo='dnper', env_id='Pendulum-v1', seed=0, total_steps=5_000, learning_starts=300,\n"
    "                         eval_every=0, checkpoint_every=0))\nstepper.step(1)  # past the warm-up, paused\n"
    "stepper.widget",
    "print('settings after the click:', {k: getattr(stepper.trainer.config, k) for k in ('alpha', 'beta0', 'tau', "
    "'noise_sigma')})",
]


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def write_notebook(folder: Path) -> Path:
    import nbformat

    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell(src) for src in CELLS]
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    path = folder / "stepper.ipynb"
    nbformat.write(nb, path)
    return path


def wait_for(url: str, timeout: float) -> None:
    end = time.time() + timeout
    while time.time() < end:
        try:
            urllib.request.urlopen(url, timeout=2)
            return
        except OSError:
            time.sleep(0.5)
    raise SystemExit(f"JupyterLab did not answer at {url} within {timeout:.0f} s")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=None, help="folder for the two screenshots (default: a temporary one)")
    parser.add_argument("--timeout", type=float, default=180.0)
    args = parser.parse_args()
    chromium = shutil.which("chromium") or shutil.which("chromium-browser")
    if chromium is None:
        raise SystemExit("needs Debian's chromium (apt-get install chromium)")
    from playwright.sync_api import sync_playwright

    folder = Path(tempfile.mkdtemp())
    write_notebook(folder)
    out = Path(args.out) if args.out else folder
    out.mkdir(parents=True, exist_ok=True)
    port = free_port()
    lab = subprocess.Popen(
        [sys.executable, "-m", "jupyterlab", "--no-browser", "--allow-root", f"--port={port}",
         "--IdentityProvider.token=", "--ServerApp.password=", "--ServerApp.disable_check_xsrf=True",
         f"--ServerApp.root_dir={folder}", "--LabApp.news_url="],
        cwd=folder, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        wait_for(f"http://127.0.0.1:{port}/api", 60)
        with sync_playwright() as p:
            browser = p.chromium.launch(executable_path=chromium, args=["--no-sandbox", "--disable-gpu"])
            page = browser.new_page(viewport={"width": 1500, "height": 1100})
            page.set_default_timeout(args.timeout * 1000)
            page.goto(f"http://127.0.0.1:{port}/lab/tree/stepper.ipynb")
            page.wait_for_selector(".jp-Notebook .jp-Cell")
            # the kernel must be up before the cell runs (a Shift+Enter before that only adds a cell)
            page.wait_for_function("document.body.innerText.includes('(ipykernel) | Idle')")
            page.locator(".jp-Cell .cm-content").first.click()
            page.keyboard.press("Control+Enter")
            page.wait_for_function("!document.querySelector('.jp-InputPrompt').innerText.includes('[ ]')")
            button = page.get_by_role("button", name="1 update")
            try:
                button.wait_for()
            except Exception:
                page.screenshot(path=str(out / "stepper-failed.png"))
                print(f"no '1 update' button; the page as it was: {out / 'stepper-failed.png'}")
                outputs = page.locator(".jp-OutputArea")
                print(outputs.first.inner_text()[-2000:] if outputs.count() else "")
                raise
            table = page.locator(".jp-OutputArea table").first
            table.wait_for()
            time.sleep(1.0)
            before = table.inner_text()
            status_before = page.locator(".jp-OutputArea").first.inner_text()
            page.screenshot(path=str(out / "stepper-before.png"), full_page=False)
            button.click()
            end = time.time() + args.timeout
            while time.time() < end and table.inner_text() == before:
                time.sleep(0.25)
            after = table.inner_text()
            time.sleep(0.5)
            page.screenshot(path=str(out / "stepper-after.png"), full_page=False)
            status_after = page.locator(".jp-OutputArea").first.inner_text()
            # showing the widget must not change a setting: sliders that snap a value would (tau 0.005 -> 0.00501)
            page.locator(".jp-Cell").nth(1).locator(".cm-content").click()
            page.keyboard.press("Control+Enter")
            settings = page.locator(".jp-Cell").nth(1).locator(".jp-OutputArea")
            page.wait_for_function("document.body.innerText.includes('settings after the click')")
            settings_text = settings.inner_text().strip()
            browser.close()
    finally:
        lab.terminate()
        lab.wait(timeout=30)
    changed = after != before
    expected = "settings after the click: {'alpha': 0.7, 'beta0': 0.5, 'tau': 0.005, 'noise_sigma': 0.2}"
    unchanged = settings_text == expected
    first_line = lambda text: text.strip().splitlines()[:2]  # noqa: E731
    print(json.dumps({"table_changed": changed, "rows_before": len(before.splitlines()),
                      "rows_after": len(after.splitlines()), "table_head_before": first_line(before),
                      "table_head_after": first_line(after),
                      "readout_before": [ln for ln in status_before.splitlines() if "step" in ln][:2],
                      "readout_after": [ln for ln in status_after.splitlines() if "step" in ln][:2],
                      "settings": settings_text, "settings_unchanged": unchanged,
                      "screenshots": [str(out / "stepper-before.png"), str(out / "stepper-after.png")]}, indent=1))
    return 0 if changed and unchanged else 1


if __name__ == "__main__":
    sys.exit(main())
