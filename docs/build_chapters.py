"""Execute every chapter in full mode and store the executed copy for the site (``make chapters``).

    python docs/build_chapters.py              # the stale chapters (all of them the first time)
    python docs/build_chapters.py --all        # every chapter
    python docs/build_chapters.py 05 07        # these chapters
    python docs/build_chapters.py --quick      # quick mode, for trying the site out: the pages then say so
    python docs/build_chapters.py --text       # only the prose changed: copy it in, no re-execution
    python docs/build_chapters.py --jobs 2     # two chapters at a time (make chapters does this)

The executed copies go to ``docs/chapters/`` (the chapters in ``notebooks/`` stay without outputs).
Each records, in its metadata under ``dnper_edu``, the SHA-256 of the code cells it ran (`code_sha256`),
the fingerprint of the library code (`library_fingerprint`), the mode, the
date and how long it took; ``tests/test_docs.py`` fails when one is stale (`stale_reason`). Prose is
not executed: when only markdown cells changed, ``--text`` copies them into the executed copy, and the
test fails until it has (the copy's markdown must equal the chapter's).
"""

from __future__ import annotations

import argparse
import hashlib
import os
import sys
import time
from pathlib import Path

import nbformat
from nbclient import NotebookClient

ROOT = Path(__file__).resolve().parents[1]
SOURCE, DEST = ROOT / "notebooks", ROOT / "docs" / "chapters"
QUICK_BOX = ('<div class="admonition warning"><p class="admonition-title">Built from a quick run</p><p>This page '
             "was executed in quick mode (tiny budgets): its numbers and plots do not show what the text "
             "describes. Run <code>make chapters</code> for the full runs.</p></div>")


def is_box(cell: nbformat.NotebookNode) -> bool:
    """The "built from a quick run" box that a quick build puts first: not part of the chapter."""
    return cell.get("metadata", {}).get("dnper_edu") == "quick-box"


WIDGET_NOTE = ("<p><em>In JupyterLab the stepper widget appears here (it needs a running kernel); on this page the "
               "cells below show what it displays, as static text and figures.</em></p>")


def static_widgets(nb: nbformat.NotebookNode) -> None:
    """Widget outputs become a short note, and the widget state goes: the page would otherwise load the
    widget manager from a CDN (unpkg) to draw a widget that has no kernel behind it."""
    nb.metadata.pop("widgets", None)
    for cell in nb.cells:
        for output in cell.get("outputs", []):
            data = output.get("data", {})
            if "application/vnd.jupyter.widget-view+json" in data:
                output["data"] = {"text/html": WIDGET_NOTE, "text/plain": "(a widget: it needs a running kernel)"}


def library_fingerprint(root: Path = ROOT / "dnper_edu") -> str:
    """A hash of the library's code (docstrings and comments left out): the chapters' executed copies
    record it, and a test says when a change of the code has made them stale."""
    import ast

    digest = hashlib.sha256()
    for path in sorted(root.rglob("*.py")):
        tree = ast.parse(path.read_text())
        for node in ast.walk(tree):
            body = getattr(node, "body", None)
            if isinstance(body, list) and body and isinstance(body[0], ast.Expr) \
                    and isinstance(getattr(body[0], "value", None), ast.Constant) \
                    and isinstance(body[0].value.value, str):
                node.body = body[1:] or [ast.Pass()]
        digest.update(str(path.relative_to(root)).encode())
        digest.update(ast.dump(tree).encode())
    return digest.hexdigest()


def code_sha256(nb: nbformat.NotebookNode) -> str:
    """The hash of what executing ``nb`` runs: every code cell's source, in order, and where the
    markdown cells sit between them (their text is left out)."""
    parts = [c.source if c.cell_type == "code" else f"<{c.cell_type}>" for c in nb.cells if not is_box(c)]
    return hashlib.sha256("\x00".join(parts).encode()).hexdigest()


def markdown_of(nb: nbformat.NotebookNode) -> list[str]:
    return [c.source for c in nb.cells if c.cell_type == "markdown" and not is_box(c)]


def stale_reason(notebook: Path, executed: Path, fingerprint: str) -> str | None:
    """Why the site's executed copy of a chapter does not show what the chapter computes and says now
    (or None): missing, quick mode, code changed, library changed, or prose not copied in."""
    if not executed.exists():
        return f"{executed.name} has no executed copy"
    source, copy = nbformat.read(notebook, as_version=4), nbformat.read(executed, as_version=4)
    meta = copy.metadata.get("dnper_edu", {})
    if meta.get("mode") != "full":
        return f"{executed.name} was executed in {meta.get('mode')} mode"
    if meta.get("code_sha256") != code_sha256(source):
        return f"the code of {notebook.name} changed since its copy was executed"
    if meta.get("library_fingerprint") != fingerprint:
        return f"the library's code changed since {executed.name} was executed"
    if markdown_of(copy) != markdown_of(source):
        return f"the prose of {notebook.name} changed: run `python docs/build_chapters.py --text`"
    return None


def copy_text(path: Path) -> bool:
    """Copy the chapter's markdown cells into its executed copy when the code is unchanged; True if done."""
    out = DEST / path.name
    if not out.exists():
        return False
    source, copy = nbformat.read(path, as_version=4), nbformat.read(out, as_version=4)
    if copy.metadata.get("dnper_edu", {}).get("code_sha256") != code_sha256(source):
        return False
    cells = [c for c in copy.cells if not is_box(c)]
    boxes = [c for c in copy.cells if is_box(c)]
    for mine, theirs in zip(cells, source.cells, strict=True):
        if mine.cell_type == "markdown":
            mine.source = theirs.source
    copy.cells = boxes + cells
    static_widgets(copy)
    nbformat.write(copy, out)
    return True


def execute(path: Path, quick: bool, fingerprint: str) -> float:
    env_before = os.environ.get("DNPER_EDU_QUICK")
    if quick:
        os.environ["DNPER_EDU_QUICK"] = "1"
    else:
        os.environ.pop("DNPER_EDU_QUICK", None)
    os.environ.pop("MPLBACKEND", None)  # the kernel's inline backend draws the figures
    nb = nbformat.read(path, as_version=4)
    start = time.perf_counter()
    try:
        NotebookClient(nb, timeout=3600, kernel_name="python3", resources={"metadata": {"path": str(SOURCE)}}).execute()
    finally:
        if env_before is None:
            os.environ.pop("DNPER_EDU_QUICK", None)
        else:
            os.environ["DNPER_EDU_QUICK"] = env_before
    seconds = time.perf_counter() - start
    static_widgets(nb)
    if quick:
        nb.cells.insert(0, nbformat.v4.new_markdown_cell(QUICK_BOX, metadata={"dnper_edu": "quick-box"}))
    nb.metadata["dnper_edu"] = {"code_sha256": code_sha256(nb), "library_fingerprint": fingerprint,
                                "mode": "quick" if quick else "full", "executed": time.strftime("%Y-%m-%d %H:%M"),
                                "seconds": round(seconds, 1)}
    DEST.mkdir(parents=True, exist_ok=True)
    nbformat.write(nb, DEST / path.name)
    return seconds


def run_in_parallel(paths: list[Path], jobs: int, quick: bool) -> int:
    """Split the chapters into ``jobs`` groups of about equal running time (the last recorded one, or
    5 minutes for a chapter never run) and execute each group in its own process."""
    import subprocess

    def seconds(path: Path) -> float:
        out = DEST / path.name
        if out.exists():
            return float(nbformat.read(out, as_version=4).metadata.get("dnper_edu", {}).get("seconds", 300.0))
        return 300.0

    groups: list[list[Path]] = [[] for _ in range(jobs)]
    loads = [0.0] * jobs
    for path in sorted(paths, key=seconds, reverse=True):  # longest first, each to the least loaded group
        k = loads.index(min(loads))
        groups[k].append(path)
        loads[k] += seconds(path)
    start = time.perf_counter()
    procs = [subprocess.Popen([sys.executable, __file__, *(p.name[:2] for p in group), *(["--quick"] if quick else [])])
             for group in groups if group]
    codes = [proc.wait() for proc in procs]
    print(f"{len(paths)} chapters in {len(procs)} processes: {(time.perf_counter() - start) / 60:.1f} minutes")
    return max(codes)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("chapters", nargs="*", help="chapter numbers (default: the stale ones)")
    parser.add_argument("--all", action="store_true")
    parser.add_argument("--quick", action="store_true")
    parser.add_argument("--text", action="store_true", help="copy changed prose into the executed copies")
    parser.add_argument("--jobs", type=int, default=1, help="chapters executed at once, each in its own process")
    args = parser.parse_args()
    if args.jobs < 1:
        parser.error(f"--jobs must be at least 1, got {args.jobs}")
    sys.path.insert(0, str(ROOT))
    fingerprint = library_fingerprint()
    paths = sorted(SOURCE.glob("*.ipynb"))
    if args.text:
        for path in paths:
            done = copy_text(path)
            print(f"{path.name}: {'prose copied' if done else 'code changed or no copy: run it (no --text)'}")
        return 0
    if args.chapters:
        paths = [p for p in paths if p.name[:2] in {c.zfill(2) for c in args.chapters}]
    elif not args.all:
        reasons = {p: stale_reason(p, DEST / p.name, fingerprint) for p in paths}
        for p, reason in reasons.items():
            if reason and "prose" in reason and copy_text(p):
                print(f"{p.name}: prose copied (code unchanged, not re-executed)")
        paths = [p for p in paths if args.quick or (reasons[p] and "prose" not in reasons[p])]
    if args.jobs > 1 and len(paths) > 1:
        return run_in_parallel(paths, args.jobs, args.quick)
    total = 0.0
    for path in paths:
        print(f"{path.name}: executing in {'quick' if args.quick else 'full'} mode ...", flush=True)
        seconds = execute(path, args.quick, fingerprint)
        total += seconds
        print(f"{path.name}: {seconds:.0f} s", flush=True)
    print(f"{len(paths)} chapters executed in {total / 60:.1f} minutes" if paths else "every chapter is current")
    return 0


if __name__ == "__main__":
    sys.exit(main())
