"""The site: builds strictly from the chapters' executed copies (make chapters; a test says when one
is stale), and renders its math offline in a real browser (headless Chromium against a localhost
server; nothing is fetched from a CDN)."""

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
    env = dict(os.environ)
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


def remote_loads(text: str) -> list[str]:
    """The addresses on other hosts that a page's scripts, styles, images or imports would fetch."""
    tags = re.findall(r"<(?:script|link|img)[^>]*>", text)
    # a canonical link names the page's own public address; it loads nothing
    remote = [m.group(1) for tag in tags if 'rel="canonical"' not in tag
              for m in [re.search(r'(?:src|href)="(https?://[^"]+)"', tag)] if m]
    remote += re.findall(r'import\("(https?://[^"]+)"\)', text)
    # an inline script that builds a script element from an address (nbconvert's widget loader)
    for body in re.findall(r"<script[^>]*>(.*?)</script>", text, flags=re.DOTALL):
        remote += re.findall(r"""=\s*['"](https?://[^'"]+\.js)['"]""", body)
    return remote


def test_no_page_loads_anything_from_another_host(site):
    probe = '<link rel="stylesheet" href="https://cdn.example/x.css"><link rel="canonical" href="https://a.b/">'
    assert remote_loads(probe) == ["https://cdn.example/x.css"]  # the check sees a CDN, ignores canonical
    loader = "<script>var src = 'https://unpkg.com/@jupyter-widgets/html-manager@*/dist/embed-amd.js';</script>"
    assert remote_loads(loader) == ["https://unpkg.com/@jupyter-widgets/html-manager@*/dist/embed-amd.js"]
    for html in site.rglob("*.html"):
        remote = remote_loads(html.read_text())
        assert not remote, f"{html.relative_to(site)} loads {remote[:2]}"


def build_chapters():
    """docs/build_chapters.py as a module: the one place that says when an executed copy is stale."""
    import importlib.util

    spec = importlib.util.spec_from_file_location("build_chapters", ROOT / "docs" / "build_chapters.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_the_site_shows_full_runs_of_the_current_chapters():
    module = build_chapters()
    fingerprint, stale_reason = module.library_fingerprint(), module.stale_reason
    reasons = [stale_reason(nb, ROOT / "docs" / "chapters" / nb.name, fingerprint)
               for nb in sorted((ROOT / "notebooks").glob("*.ipynb"))]
    reasons = [r for r in reasons if r]
    assert not reasons, "run `make chapters`: " + "; ".join(reasons)


def test_the_staleness_check_catches_changed_code_library_or_prose(tmp_path, monkeypatch):
    import nbformat

    module = build_chapters()
    monkeypatch.setattr(module, "DEST", tmp_path / "chapters")
    notebook = tmp_path / "01_x.ipynb"
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_markdown_cell("# One"), nbformat.v4.new_code_cell("x = 1")]
    nbformat.write(nb, notebook)
    executed = module.DEST / "01_x.ipynb"
    assert "no executed copy" in module.stale_reason(notebook, executed, "abc")
    module.DEST.mkdir()
    nb.metadata["dnper_edu"] = {"mode": "full", "library_fingerprint": "abc", "code_sha256": module.code_sha256(nb)}
    nbformat.write(nb, executed)
    assert module.stale_reason(notebook, executed, "abc") is None
    assert "library" in module.stale_reason(notebook, executed, "other")

    nb.cells[0].source = "# One, reworded"  # prose only: copied in without running anything
    nbformat.write(nb, notebook)
    assert "prose" in module.stale_reason(notebook, executed, "abc")
    assert module.copy_text(notebook)
    assert module.stale_reason(notebook, executed, "abc") is None
    assert nbformat.read(executed, as_version=4).cells[0].source == "# One, reworded"

    nb.cells[1].source = "x = 2"  # code: must be executed again, prose copying refuses
    nbformat.write(nb, notebook)
    assert "code" in module.stale_reason(notebook, executed, "abc")
    assert not module.copy_text(notebook)


def test_the_fingerprint_ignores_docstrings_but_not_code(tmp_path):
    import shutil

    fingerprint = build_chapters().library_fingerprint
    copy = tmp_path / "dnper_edu"
    shutil.copytree(ROOT / "dnper_edu", copy, ignore=shutil.ignore_patterns("__pycache__"))
    before = fingerprint(copy)
    noise = copy / "noise.py"
    noise.write_text(noise.read_text().replace("Exploration noise", "Exploration noise (reworded)", 1))
    assert fingerprint(copy) == before
    noise.write_text(noise.read_text().replace("return self.x.copy()", "return self.x.copy() * 1.0", 1))
    assert fingerprint(copy) != before


def measured(server: str, site: Path, page: str, script: str, tmp_path, width: int = 1280) -> str:
    """Load ``page`` in a same-origin frame at ``width`` pixels, run ``script`` on it (a JS expression
    over ``doc``, the page's document), and return what it evaluated to (as text)."""
    probe = site / f"_probe_{abs(hash((page, script))) % 10**8}.html"
    probe.write_text(
        f"<html><body><iframe id='f' style='width:{width}px;height:900px;border:0' src='{page}'></iframe>"
        "<pre id='out'>pending</pre><script>document.getElementById('f').onload = () => { const doc = "
        "document.getElementById('f').contentDocument; setTimeout(() => { document.getElementById('out')"
        f".textContent = String({script}); }}, 500); }};</script></body></html>")
    result = subprocess.run(
        [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
         "--disable-background-networking", "--disable-component-update", "--disable-sync",
         f"--user-data-dir={tmp_path / 'chromium-probe'}", f"--window-size={width + 40},1000",
         "--virtual-time-budget=20000", "--dump-dom", f"{server}/{probe.name}"],
        capture_output=True, text=True, timeout=120)
    match = re.search(r'<pre id="out">(.*?)</pre>', result.stdout, re.S)
    return match.group(1) if match else "no result"


ALGORITHM_PAGES = ["ddpg", "per-ddpg", "td3", "ppo", "dnper-ddpg"]
OVERFLOWING_TABLES = ("[...doc.querySelectorAll('.md-typeset table')].filter(t => t.scrollWidth > "
                      "t.closest('.md-typeset__scrollwrap, .md-content__inner').clientWidth + 1).length")


@needs_browser
@pytest.mark.parametrize("page", ["/reproduction/", *(f"/algorithms/{a}/" for a in ALGORITHM_PAGES)])
def test_no_results_table_overflows_at_1280_pixels(server, site, tmp_path, page):
    assert measured(server, site, page, "doc.querySelectorAll('.md-typeset table').length",
                    tmp_path) not in ("0", "no result")  # the page has tables, and the probe works
    assert measured(server, site, page, OVERFLOWING_TABLES, tmp_path) == "0"


@needs_browser
def test_the_overflow_probe_sees_an_overflowing_table(server, site, tmp_path):
    wide = site / "_wide" / "index.html"
    wide.parent.mkdir(exist_ok=True)
    html = (site / "reproduction" / "index.html").read_text()
    wide.write_text(html.replace("<table>", "<table style='width:4000px'>", 1))
    assert int(measured(server, site, "/_wide/", OVERFLOWING_TABLES, tmp_path)) >= 1


@needs_browser
def test_the_theme_toggle_and_the_page_footer_exist(server, site, tmp_path):
    found = measured(server, site, "/theory/ddpg/", "[!!doc.querySelector('[data-md-component=palette]'), "
                     "!!doc.querySelector('.md-footer__link--next'), !!doc.querySelector('.md-footer__link--prev')]",
                     tmp_path)
    assert found == "true,true,true"


def test_the_chapters_animations_play_offline():
    import numpy as np

    from dnper_edu.course.chapters import animation_html

    html = animation_html([np.zeros((8, 8, 3), dtype=np.uint8)] * 3, title="t").data
    assert remote_loads(html) == [] and "font-awesome" not in html and 'class="fa' not in html
    assert "\u25b6" in html  # the play button still has a face


def test_every_chapter_page_links_its_notebook(site):
    """docs/overrides/main.html: a download link beside each chapter (mkdocs-jupyter's ``page.nb_url``)."""
    chapters = sorted((ROOT / "docs" / "chapters").glob("*.ipynb"))
    assert chapters
    for notebook in chapters:
        page = site / "chapters" / notebook.stem / "index.html"
        html = page.read_text()
        assert f'href="{notebook.name}"' in html and "Download this chapter as a notebook" in html, notebook.name
        assert (page.parent / notebook.name).exists(), f"{notebook.name} is not beside its page"


def test_the_algorithm_and_logs_pages_are_built_with_their_tables(site):
    """The hooks filled every placeholder; the settings tables show the library's defaults."""
    for name in ("ddpg", "per-ddpg", "td3", "ppo", "dnper-ddpg"):
        html = (site / "algorithms" / name / "index.html").read_text()
        assert "<!-- SETTINGS" not in html and "<!-- PIECES" not in html, name
        assert "gamma" in html and "final return" in html, name
    assert "priority_mean" in (site / "logs" / "index.html").read_text()


# -- how pages read: numbered lists in order, output tokens whole, equation tags clear of their formulas ------

def written_list_lengths(markdown: str) -> list[int]:
    """The lengths of the top-level numbered lists the Markdown writes (outside code fences): a list starts
    at an item numbered 1, and its length is its last item's number."""
    lengths, fenced = [], False
    for line in markdown.splitlines():
        if line.lstrip().startswith(("```", "~~~")):
            fenced = not fenced
        match = None if fenced else re.match(r"(\d+)\. ", line)
        if match:
            number = int(match.group(1))
            if number == 1:
                lengths.append(1)
            elif lengths:
                lengths[-1] = number
    return lengths


RENDERED_LISTS = "[...doc.querySelectorAll('article.md-typeset > ol')].map(o => o.children.length).join(',')"
LIST_PAGES = ["performance", "paper-notes", "reproduction", "theory/ddpg", "theory/twin-critics",
              "theory/prioritized-replay", "index"]


@needs_browser
@pytest.mark.parametrize("page", LIST_PAGES)
def test_every_numbered_list_renders_as_written(server, site, tmp_path, page):
    """A sub-list indented by three spaces once rendered as items 9-12 of its parent, and the real items 9
    and 10 as a new list "1., 2.", while the text cited "item 9": each list must show the numbers it writes."""
    source = (ROOT / "docs" / f"{page}.md").read_text()
    url = "/" if page == "index" else f"/{page}/"
    shown = measured(server, site, url, RENDERED_LISTS, tmp_path)
    assert [int(n) for n in shown.split(",") if n] == written_list_lengths(source)


@needs_browser
def test_the_list_check_sees_a_list_split_by_a_badly_indented_sub_list(server, site, tmp_path):
    import markdown

    source = "1. one\n2. two\n   - a\n   - b\n3. three\n"
    broken = "1. one\n2. two\n\n   - a\n   - b\n\n3. three\n"  # three spaces: python-markdown ends the list
    assert written_list_lengths(source) == written_list_lengths(broken) == [3]
    for name, text, expected in (("_lists_ok", "1. one\n2. two\n\n    - a\n    - b\n\n3. three\n", "3"),
                                 ("_lists_broken", broken, None)):
        page = site / name / "index.html"
        page.parent.mkdir(exist_ok=True)
        page.write_text(f"<html><body><article class='md-typeset'>{markdown.markdown(text)}</article></body></html>")
        shown = measured(server, site, f"/{name}/", RENDERED_LISTS, tmp_path)
        assert (shown == expected) if expected else (shown != "3"), (name, shown)


BROKEN_OUTPUT = ("[...doc.querySelectorAll('.jp-OutputArea-output pre')].filter(p => { const s = getComputedStyle(p);"
                 " return s.wordBreak === 'break-all' || s.overflowWrap === 'anywhere' || s.whiteSpace !== 'pre'; })"
                 ".length + '/' + doc.querySelectorAll('.jp-OutputArea-output pre').length")


@needs_browser
@pytest.mark.parametrize("chapter", ["01_ddpg", "05_dnper_ddpg"])
def test_chapter_output_never_breaks_inside_a_word_at_1280_pixels(server, site, tmp_path, chapter):
    broken, total = measured(server, site, f"/chapters/{chapter}/", BROKEN_OUTPUT, tmp_path).split("/")
    assert int(total) > 5 and broken == "0"


def restyled(site: Path, name: str, page: str, css: str) -> str:
    """A copy of the built ``page`` with ``css`` added, served as ``/name/`` (a probe that must fail)."""
    copy = site / name / "index.html"
    copy.parent.mkdir(exist_ok=True)
    copy.write_text((site / page / "index.html").read_text().replace("</head>", f"<style>{css}</style></head>", 1))
    return f"/{name}/"


@needs_browser
def test_the_output_check_sees_a_break_all(server, site, tmp_path):
    restyled(site, "_breaks", "chapters/01_ddpg", ".jupyter-wrapper .jp-OutputArea-output pre "
             "{ word-break: break-all !important; }")
    broken, total = measured(server, site, "/_breaks/", BROKEN_OUTPUT, tmp_path).split("/")
    assert int(broken) == int(total) > 5


# a displayed formula's tag (its "(8)") overlaps the formula when their boxes intersect
OVERLAPPING_TAGS = (
    "[...doc.querySelectorAll('.katex-display')].filter(d => { const tag = d.querySelector('.tag');"
    " if (!tag) return false; const t = tag.getBoundingClientRect();"
    " return [...d.querySelectorAll('.katex-html > .base')].some(b => { const r = b.getBoundingClientRect();"
    " return r.width > 0 && r.right > t.left + 1 && r.left < t.right - 1 && r.bottom > t.top && r.top < t.bottom; });"
    " }).length + '/' + [...doc.querySelectorAll('.katex-display .tag')].length")


@needs_browser
@pytest.mark.parametrize("page", ["/theory/ddpg/", "/theory/twin-critics/", "/algorithms/dnper-ddpg/"])
def test_on_a_phone_no_equation_tag_overlaps_its_formula(server, site, tmp_path, page):
    overlapping, tags = measured(server, site, page, OVERLAPPING_TAGS, tmp_path, width=390).split("/")
    assert int(tags) >= 3 and overlapping == "0"


@needs_browser
def test_the_tag_check_sees_a_tag_drawn_over_its_formula(server, site, tmp_path):
    restyled(site, "_tags", "theory/ddpg", ".katex-display .tag { position: absolute !important; display: inline "
             "!important; left: 0 !important; top: 0 !important; right: auto !important; }")
    overlapping, _ = measured(server, site, "/_tags/", OVERLAPPING_TAGS, tmp_path, width=390).split("/")
    assert int(overlapping) >= 1
