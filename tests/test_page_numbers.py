"""Every number the Reproduction page states in its own prose is one its data shows: a value of the
report it includes (tables, summaries, results.json), of the pre-registered analysis, of the portable
benchmark, of the paper (dnper_edu.study.paper) or of the budgets. A number typed from memory, or left
over from an earlier grid, fails here."""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "reproduction.md"
# a number, with a space between groups of three digits ("100 000") and an optional decimal part
START = r"(?<![\w.])(?<![A-Za-z]-)"  # not inside a word or a name such as AVX-512
NUMBER = re.compile(START + r"\d{1,3}(?: \d{3})+(?:\.\d+)?(?!\w)|" + START + r"\d+(?:\.\d+)?(?!\w)")
SMALL = 20  # counts of seeds, equation and table numbers, section numbers: not checked


def numbers_in(text: str) -> set[str]:
    text = re.sub(r"(?<=\d),(?=\d{3}\b)", "", text)  # 20,000 as 20000; a list's "1, 2" stays two numbers
    return {m.group(0).replace(" ", "") for m in NUMBER.finditer(text)}


def leaves(data) -> list[float]:
    if isinstance(data, dict):
        return [x for v in data.values() for x in leaves(v)]
    if isinstance(data, list | tuple):
        return [x for v in data for x in leaves(v)]
    if isinstance(data, bool) or not isinstance(data, int | float):
        return []
    return [float(data)]


def formatted(values: list[float]) -> set[str]:
    out = set()
    for v in values:
        shown = [abs(v)] + ([abs(v) * 100] if abs(v) <= 1 else [])  # a share may be shown as a percentage
        for x in shown:
            out |= {f"{x:.0f}", f"{x:.1f}"} if x == round(x, 1) else {f"{x:.1f}", f"{x:.2f}"}
    return out


def prose(page: str) -> str:
    """The page's own text: without included files, images, code, math, link targets, citations (a year
    after a name, "et al., 2016") and a closing References section."""
    keep = []
    page = re.split(r"^## References\s*$", page, flags=re.M)[0]
    page = re.sub(r"(?:[A-Z][a-z]+|et al\.),? (?:19|20)\d\d\b", "", page)
    for line in page.splitlines():
        if line.startswith(("--8<--", "![", "|")):
            continue
        line = re.sub(r"`[^`]*`", "", line)
        line = re.sub(r"\$[^$]*\$", "", line)
        line = re.sub(r"\]\([^)]*\)", "]", line)
        keep.append(line)
    return "\n".join(keep)


def allowed(page: Path = PAGE) -> set[str]:
    from dnper_edu.config import Config
    from dnper_edu.study.paper import PAPER, PAPER_BUDGETS

    shown = set()
    included = re.findall(r'--8<-- "([^"]+)"', page.read_text())
    for name in included:
        shown |= numbers_in((ROOT / name).read_text())
    for path in [ROOT / "results/reproduction/report/results.json", ROOT / "experiments/budgets.json",
                 *sorted((ROOT / "results/preregistered").glob("*.json"))]:
        if path.exists():
            shown |= formatted(leaves(json.loads(path.read_text())))
    shown |= formatted(leaves(PAPER)) | numbers_in(" ".join(PAPER_BUDGETS.values()))
    if page != PAGE:  # the algorithm and logs pages also quote the library's defaults
        shown |= formatted(leaves(Config().to_dict()))
    return shown


def unbacked(page: str, path: Path = PAGE) -> list[str]:
    known = allowed(path)
    return sorted(n for n in numbers_in(prose(page)) if float(n) > SMALL and n not in known)


#: the other pages whose prose must show only numbers of their data: one per algorithm, and the logs page
PAGES = [*sorted((ROOT / "docs" / "algorithms").glob("*.md")), ROOT / "docs" / "logs.md"]


def test_every_number_in_the_reproduction_prose_is_in_its_data():
    assert unbacked(PAGE.read_text()) == []


@pytest.mark.parametrize("wrong", ["ends at -161.7 on average", "after 4 700 steps", "86% of the episodes",
                                   "a score of 231.4"])
def test_a_number_from_nowhere_is_caught(wrong):
    assert unbacked(PAGE.read_text() + "\n" + wrong + "\n")


@pytest.mark.parametrize("path", PAGES, ids=lambda p: p.name)
def test_every_number_on_the_algorithm_and_logs_pages_is_in_its_data(path):
    assert path.exists(), f"{path.relative_to(ROOT)} is missing"
    assert unbacked(path.read_text(), path) == []


def test_a_number_from_nowhere_on_an_algorithm_page_is_caught():
    path = ROOT / "docs" / "algorithms" / "dnper-ddpg.md"
    text = path.read_text().replace("## Settings", "It ends at -161.7 on LunarLander.\n\n## Settings", 1)
    assert unbacked(text, path) == ["161.7"]
    cited = path.read_text().replace("## Settings", "(Kang et al., 2021; Thrun and Schwartz, 1993)\n\n## Settings", 1)
    assert unbacked(cited, path) == []  # a citation's year is not a number of the data
