"""The site: builds strictly (chapters executed in quick mode), and renders its math offline in a
real browser (headless Chromium against a localhost server; nothing is fetched from a CDN)."""

import functools
import http.server
import os
import re
import shutil
import subprocess
import sys
import threading
from html.parser import HTMLParser
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
if CHROMIUM is None and os.environ.get("CI"):
    raise RuntimeError("CI must run the browser test: install Debian's chromium (.ci/run does)")
needs_browser = pytest.mark.skipif(CHROMIUM is None, reason="needs chromium (.ci/run installs it)")


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site")
    env = {k: v for k, v in os.environ.items() if k != "MPLBACKEND"}  # the kernels' inline backend draws
    env["DNPER_EDU_QUICK"] = "1"
    result = subprocess.run([sys.executable, "-m", "mkdocs", "build", "--strict", "-d", str(out)], cwd=ROOT,
                            env=env, capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stderr[-3000:]
    return out


@pytest.fixture(scope="module")
def server(site):
    handler = functools.partial(http.server.SimpleHTTPRequestHandler, directory=str(site))
    httpd = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=httpd.serve_forever, daemon=True).start()
    yield f"http://127.0.0.1:{httpd.server_address[1]}"
    httpd.shutdown()


def rendered(url: str, tmp_path) -> str:
    """The DOM after the page's scripts ran, from headless Chromium."""
    result = subprocess.run(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         f"--user-data-dir={tmp_path / 'chromium'}", "--virtual-time-budget=20000", "--dump-dom", url],
        capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr[-2000:]
    return result.stdout


class VisibleText(HTMLParser):
    """Text outside scripts, styles, code and typeset formulas (KaTeX keeps the TeX source inside)."""

    SKIP = {"script", "style", "pre", "code", "textarea"}

    def __init__(self):
        super().__init__()
        self.stack: list[bool] = []
        self.parts: list[str] = []
        self.katex = 0
        self.images = 0

    def handle_starttag(self, tag, attrs):
        attrs = dict(attrs)
        classes = (attrs.get("class") or "").split()
        skip = tag in self.SKIP or "katex" in classes or "katex-display" in classes
        self.katex += "katex" in classes
        if tag == "img" and (attrs.get("src") or "").startswith("data:image/png;base64,"):
            self.images += 1
        if tag not in {"br", "img", "meta", "link", "input", "hr", "source", "wbr", "path", "rect", "line"}:
            self.stack.append(skip or (bool(self.stack) and self.stack[-1]))

    def handle_endtag(self, tag):
        if self.stack and tag not in {"br", "img", "meta", "link", "input", "hr", "source", "wbr"}:
            self.stack.pop()

    def handle_data(self, data):
        if not (self.stack and self.stack[-1]):
            self.parts.append(data)


def parse(dom: str) -> VisibleText:
    parser = VisibleText()
    parser.feed(dom)
    return parser


RAW_TEX = re.compile(r"\\(frac|mathrm|alpha|beta|theta|gamma|delta|sum|min|leftarrow)\b|\$\$|\\\(|\\\[")


def assert_typeset(page: VisibleText, at_least: int):
    text = " ".join(page.parts)
    assert page.katex >= at_least, f"only {page.katex} formulas typeset"
    leftover = RAW_TEX.findall(text)
    assert not leftover, f"raw TeX left in the rendered text: {leftover[:5]}"
    stray = [m.group(0) for m in re.finditer(r"\$[^$\s][^$]{0,40}\$", text)]
    assert not stray, f"untypeset $...$ left: {stray[:3]}"


@needs_browser
@pytest.mark.parametrize(("path", "formulas"), [
    ("theory/ddpg/", 10), ("theory/twin-critics/", 8), ("theory/prioritized-replay/", 8),
    ("theory/dnper-priority/", 4), ("theory/algorithm/", 2), ("paper-notes/", 10), ("api/equations/", 10),
])
def test_theory_and_api_pages_typeset_their_math(server, tmp_path, path, formulas):
    assert_typeset(parse(rendered(f"{server}/{path}", tmp_path)), formulas)


@needs_browser
@pytest.mark.parametrize("chapter", ["01_ddpg", "02_twin_critics", "03_prioritized_replay", "04_dnper_priority",
                                     "05_dnper_ddpg", "06_beyond_pendulum", "07_capstone", "08_reproduction"])
def test_chapters_show_math_and_plots(server, tmp_path, chapter):
    page = parse(rendered(f"{server}/chapters/{chapter}/", tmp_path))
    assert_typeset(page, 1)
    assert page.images >= 1, "the executed chapter shows no plot"


def test_no_page_loads_anything_from_another_host(site):
    for html in site.rglob("*.html"):
        text = html.read_text()
        remote = re.findall(r'<(?:script|link|img)[^>]+(?:src|href)="(https?://[^"]+)"', text)
        remote += re.findall(r'import\("(https?://[^"]+)"\)', text)
        assert not remote, f"{html.relative_to(site)} loads {remote[:2]}"
