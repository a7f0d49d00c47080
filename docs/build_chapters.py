"""Execute every chapter in full mode and store the executed copy for the site (``make chapters``).

    python docs/build_chapters.py              # the stale chapters (all of them the first time)
    python docs/build_chapters.py --all        # every chapter
    python docs/build_chapters.py 05 07        # these chapters
    python docs/build_chapters.py --quick      # quick mode, for trying the site out: the pages then say so

The executed copies go to ``docs/chapters/`` (the chapters in ``notebooks/`` stay without outputs).
Each records, in its metadata under ``dnper_edu``, the SHA-256 of the notebook it was run from, the
fingerprint of the library code it ran (`dnper_edu.course.chapters.library_fingerprint`), the mode,
the date and how long it took; ``tests/test_docs.py`` fails when one is stale.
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


def source_hash(path: Path) -> str:
    return hashlib.sha256(path.read_bytes()).hexdigest()


def stale(path: Path, fingerprint: str) -> bool:
    out = DEST / path.name
    if not out.exists():
        return True
    meta = nbformat.read(out, as_version=4).metadata.get("dnper_edu", {})
    return (meta.get("source_sha256") != source_hash(path) or meta.get("library_fingerprint") != fingerprint
            or meta.get("mode") != "full")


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
    if quick:
        nb.cells.insert(0, nbformat.v4.new_markdown_cell(QUICK_BOX))
    nb.metadata["dnper_edu"] = {"source_sha256": source_hash(path), "library_fingerprint": fingerprint,
                                "mode": "quick" if quick else "full", "executed": time.strftime("%Y-%m-%d %H:%M"),
                                "seconds": round(seconds, 1)}
    DEST.mkdir(parents=True, exist_ok=True)
    nbformat.write(nb, DEST / path.name)
    return seconds


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("chapters", nargs="*", help="chapter numbers (default: the stale ones)")
    parser.add_argument("--all", action="store_true")
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    sys.path.insert(0, str(ROOT))
    from dnper_edu.course.chapters import library_fingerprint

    fingerprint = library_fingerprint()
    paths = sorted(SOURCE.glob("*.ipynb"))
    if args.chapters:
        paths = [p for p in paths if p.name[:2] in {c.zfill(2) for c in args.chapters}]
    elif not args.all:
        paths = [p for p in paths if args.quick or stale(p, fingerprint)]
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
