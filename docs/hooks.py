"""mkdocs hooks: bundle KaTeX from the npm registry at build time (no CDN at view time). The chapters
are not executed here: the site renders the executed copies in docs/chapters/ (``make chapters``)."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

KATEX_VERSION = "0.16.22"
ROOT = Path(__file__).resolve().parents[1]
ASSETS = ROOT / "docs" / "assets" / "katex"


def on_pre_build(config) -> None:
    if (ASSETS / "katex.min.js").exists() and (ASSETS / "contrib" / "auto-render.min.js").exists():
        return
    npm = shutil.which("npm")
    if npm is None:
        raise SystemExit("building the docs needs npm (to bundle KaTeX for offline math): install Node.js")
    prefix = ROOT / "build" / "npm"
    prefix.mkdir(parents=True, exist_ok=True)
    subprocess.run([npm, "install", "--no-save", "--no-audit", "--no-fund", "--prefix", str(prefix),
                    f"katex@{KATEX_VERSION}"], check=True, stdout=subprocess.DEVNULL)
    dist = prefix / "node_modules" / "katex" / "dist"
    ASSETS.mkdir(parents=True, exist_ok=True)
    for name in ("katex.min.js", "katex.min.css"):
        shutil.copy2(dist / name, ASSETS / name)
    shutil.copytree(dist / "contrib", ASSETS / "contrib", dirs_exist_ok=True)
    shutil.copytree(dist / "fonts", ASSETS / "fonts", dirs_exist_ok=True)


_MERMAID_LOADER = re.compile(
    r'<script type="module">\s*document\.addEventListener\("DOMContentLoaded".*?mermaid.*?</script>', re.DOTALL
)


def on_post_page(output: str, page, config) -> str:
    """The chapters' pages carry nbconvert's Mermaid loader, which would import from a CDN if a
    notebook had a diagram; none has, and the site must not reference a CDN: drop it."""
    return _MERMAID_LOADER.sub("", output)


def on_page_markdown(markdown: str, page, config, files) -> str:
    """The Solutions page lists the expected outcome of every "think" exercise, from the one place
    they are written (`dnper_edu.course.solutions.THINK`)."""
    if "<!-- THINK -->" not in markdown:
        return markdown
    from dnper_edu.course.solutions import THINK

    def key(k: str) -> tuple[int, ...]:
        return tuple(int(x) for x in k.split("."))

    items = "\n".join(f"- **Exercise {k}.** {THINK[k]}" for k in sorted(THINK, key=key))
    return markdown.replace("<!-- THINK -->", items)
