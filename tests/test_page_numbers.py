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


# -- the chapters: every number their prose quotes is one their executed copy prints ------------------------------
#
# The prose of a chapter (notebooks/0N_*.ipynb) quotes numbers of a run; its executed copy (docs/chapters/, the page
# the site renders) prints them. A number is checked when it has a decimal point, 3 or more digits, or a "%": small
# counts ("29 of 64"), section, equation and exercise numbers are not. It is backed when some number of the copy's
# code cells or outputs rounds to it (the prose may round: "about -154" for -153.5). Numbers that are not of a run
# (theory, definitions, the paper's values, the committed reproduction's) are listed below with their reason, and
# the paper's and the reproduction's are checked against their data.

CHAPTER_SOURCES = sorted((ROOT / "notebooks").glob("0*.ipynb"))
EXECUTED = ROOT / "docs" / "chapters"

#: numbers a chapter's prose may state without its outputs printing them, each with its reason
NOT_OF_THE_RUN: dict[str, dict[str, str]] = {
    "01_ddpg": {
        "3250": "the range of a return: 200 steps of the worst reward per step, 16.27",
        "150": "what a good Pendulum policy scores in general (the start state is random)",
        "0.2775": "theory: 2 theta - theta^2 for theta = 0.15",
        "0.76": "theory: the stationary spread 0.38 in units of torque (half-range 2)",
    },
    "02_twin_critics": {
        "2.5": "theory: the clip c h = 1 in units of sigma h = 0.4",
        "1.2%": "theory: the share of a normal distribution beyond 2.5 standard deviations",
        "7000": "the schedule: the second half of 12 000 steps evaluated every 1000",
    },
    "03_prioritized_replay": {
        "16.3": "theory: the worst reward per step of Pendulum, 16.27 (Chapter 1)",
    },
    "04_dnper_priority": {
        "16.3": "theory: the worst reward per step of Pendulum, 16.27 (Chapter 1)",
    },
    "05_dnper_ddpg": {},
    "06_beyond_pendulum": {
        "140": "LunarLander's reward for reaching the pad (the environment's documentation)",
    },
    "07_capstone": {
        "10000": "an exercise's buffer size",
        "100000": "an exercise's buffer size",
        "0.4": "the capstone check's tau (dnper_edu.course.capstone), a setting",
        "450": "the capstone check's length (dnper_edu.course.capstone), a setting",
    },
    "08_reproduction": {
        "0.975": "a definition: the quantile of a 95% two-sided t-interval",
        "3.5": "the earlier sampler's over-replay, measured on the Reproduction page (docs/reproduction.md)",
    },
}
#: numbers of the paper (dnper_edu.study.paper) a chapter quotes: checked against it
PAPER_NUMBERS = {"05_dnper_ddpg": ["1463", "4036"]}  # Chapter 8 prints the paper's numbers it quotes
#: numbers of the committed reproduction (results/reproduction/report/results.json) a chapter quotes: checked there
REPRODUCTION_NUMBERS = {"01_ddpg": ["213", "114", "212.8"], "06_beyond_pendulum": ["100000"],
                        "08_reproduction": ["20000"]}


def means(data) -> list[float]:
    """The mean of every list of numbers in `data` (the paper prints its runs and quotes their average)."""
    if isinstance(data, dict):
        return [x for v in data.values() for x in means(v)]
    if isinstance(data, list | tuple):
        numbers = [v for v in data if isinstance(v, int | float) and not isinstance(v, bool)]
        own = [sum(numbers) / len(numbers)] if numbers and len(numbers) == len(data) else []
        return own + [x for v in data for x in means(v)]
    return []


def checked_numbers(text: str) -> list[str]:
    """The numbers of `text` that are checked: with a decimal point, 3 or more digits, or a percent sign ("57%")."""
    found = []
    for m in NUMBER.finditer(text):
        number = m.group(0).replace(" ", "")
        percent = text[m.end():m.end() + 1] == "%"
        if "." in number or len(number) >= 3 or percent:
            found.append(number + ("%" if percent else ""))
    return found


def chapter_prose(markdown: str) -> str:
    """A markdown cell's own numbers: without its References, code spans, link targets, citations' years and
    references to sections, exercises and entries ("Section 3.5", "ch. 6.5", "entry 3.4")."""
    text = re.split(r"^## References\s*$", markdown, flags=re.M)[0]
    text = re.sub(r"`[^`]*`", "", text)
    text = re.sub(r"\]\([^)]*\)", "]", text)
    text = re.sub(r"(?:[A-Z][a-z]+|et al\.),? \(?(?:19|20)\d\d\b", "", text)
    text = re.sub(r"\b(?:[Ss]ections?|ch\.|[Aa]ppendix|[Ee]xercises?|[Ee]ntry|[Ff]igure)\s+[\d.]+(?:-[\d.]+)?", "",
                  text)
    return text


def printed_values(nb) -> list[float]:
    """Every number of a notebook's code cells and outputs (text, tables; no images, no embedded image data)."""
    parts = []
    for cell in nb.cells:
        if cell.cell_type != "code":
            continue
        parts.append(cell.source)
        for output in cell.get("outputs", []):
            if output.get("output_type") == "stream":
                parts.append(output.get("text", ""))
            for kind in ("text/plain", "text/markdown", "text/html"):
                parts.append(re.sub(r"base64,[A-Za-z0-9+/=\s]+", "", output.get("data", {}).get(kind, "")))
    values = []
    for m in re.finditer(r"\d[\d_]*(?:\.\d+)?(?:e[-+]?\d+)?", "\n".join(parts)):
        mantissa, _, exponent = m.group(0).replace("_", "").partition("e")
        values.append(float(mantissa))  # "7.5e-09" is quoted as $7.5\cdot10^{-9}$
        if exponent:
            values.append(float(f"{mantissa}e{exponent}"))
    return values


def rounds_to(number: str, values: list[float]) -> bool:
    """Some value, rounded to the number's decimals, is the number (sizes only: "-153.5" and "153.5" alike)."""
    digits = number.rstrip("%")
    decimals = len(digits.split(".")[1]) if "." in digits else 0
    target, tolerance = float(digits), 0.5 * 10 ** -decimals + 1e-9
    return any(abs(abs(v) - target) <= tolerance for v in values)


def unbacked_in_chapter(name: str, markdown_cells: list[str]) -> list[str]:
    import nbformat

    values = printed_values(nbformat.read(EXECUTED / f"{name}.ipynb", as_version=4))
    allowed = set(NOT_OF_THE_RUN.get(name, {})) | set(PAPER_NUMBERS.get(name, [])) \
        | set(REPRODUCTION_NUMBERS.get(name, []))
    quoted = [n for cell in markdown_cells for n in checked_numbers(chapter_prose(cell))]
    return sorted({n for n in quoted if n not in allowed and not rounds_to(n, values)})


def markdown_cells(path: Path) -> list[str]:
    import nbformat

    return [c.source for c in nbformat.read(path, as_version=4).cells if c.cell_type == "markdown"]


@pytest.mark.parametrize("source", CHAPTER_SOURCES, ids=lambda p: p.stem)
def test_every_number_in_a_chapters_prose_is_printed_by_its_executed_copy(source):
    assert (EXECUTED / source.name).exists(), f"{source.name} has no executed copy"
    assert unbacked_in_chapter(source.stem, markdown_cells(source)) == []


def test_the_allowed_numbers_of_the_paper_and_the_reproduction_are_in_their_data():
    from dnper_edu.study.paper import PAPER

    paper = leaves(PAPER) + means(PAPER)
    reproduction = leaves(json.loads((ROOT / "results/reproduction/report/results.json").read_text()))
    for name, numbers in PAPER_NUMBERS.items():
        assert [n for n in numbers if not rounds_to(n, paper)] == [], name
    for name, numbers in REPRODUCTION_NUMBERS.items():
        assert [n for n in numbers if not rounds_to(n, reproduction)] == [], name
    assert set(NOT_OF_THE_RUN) == {p.stem for p in CHAPTER_SOURCES}  # every chapter states its list, if empty
    assert all(reason for reasons in NOT_OF_THE_RUN.values() for reason in reasons.values())


@pytest.mark.parametrize("wrong", ["the final one is $-155.9 \\pm 113.8$ over 10 episodes",
                                   "its Bellman residual is 1.30 on average", "29 of 64 actions, 71.3% of them",
                                   "the random policy scored -1264"])
def test_a_number_from_nowhere_in_a_chapter_is_caught(wrong):
    """Numbers of an earlier execution, typed into Chapter 1's prose (which its executed copy does not print)."""
    cells = markdown_cells(ROOT / "notebooks" / "01_ddpg.ipynb")
    assert unbacked_in_chapter("01_ddpg", cells) == []
    assert unbacked_in_chapter("01_ddpg", [*cells, wrong]) != []


def test_the_chapter_check_rounds_but_does_not_guess():
    values = [153.47525, 0.9551, 7.5e-09]
    assert rounds_to("153.5", values) and rounds_to("153", values) and rounds_to("0.96", values)
    assert rounds_to("7.5", printed_values_of("7.5e-09"))
    assert not rounds_to("155.9", values) and not rounds_to("0.94", values) and not rounds_to("152", values)
    assert checked_numbers("29 of 64, 35 in the copy, eq. 14, 57% and 0.3 and 6 000 steps") == ["57%", "0.3", "6000"]
    assert checked_numbers(chapter_prose("(Sutton and Barto, Section 3.5; ch. 6.5; Schaul et al. (2016, section "
                                         "3.1); `THINK[\"4.3\"]`)")) == []


def printed_values_of(text: str) -> list[float]:
    import nbformat

    nb = nbformat.v4.new_notebook(cells=[nbformat.v4.new_code_cell("", outputs=[
        nbformat.v4.new_output("stream", name="stdout", text=text)])])
    return printed_values(nb)


# -- the pages that quote a chapter: the notes on the paper and the TUI page ------------------------------------------
#
# A number is attributed to Chapter N when it follows "Chapter N" in the same clause: up to the next ")", ";", the
# end of the sentence or of the paragraph. It must be printed by that chapter's executed copy (its outputs).

QUOTING_PAGES = [ROOT / "docs" / "paper-notes.md", ROOT / "docs" / "tui.md"]


def attributed(page: str) -> list[tuple[str, str]]:
    """(chapter, number) for every checked number a page attributes to a chapter."""
    page = re.sub(r"`[^`]*`", "", page)
    found = []
    for m in re.finditer(r"\bChapter (\d)\b", page):
        clause = re.split(r"[);]|\.\s+(?=[A-Z])|\n\s*\n", page[m.end():], maxsplit=1)[0]
        found += [(m.group(1), n) for n in checked_numbers(clause)]
    return found


def output_values(chapter: str) -> list[float]:
    import nbformat

    (path,) = EXECUTED.glob(f"0{chapter}_*.ipynb")
    nb = nbformat.read(path, as_version=4)
    for cell in nb.cells:  # outputs only: a setting in the code is not a measurement
        if cell.cell_type == "code":
            cell.source = ""
    return printed_values(nb)


def misquoted(page: str) -> list[tuple[str, str]]:
    return [(chapter, n) for chapter, n in attributed(page) if not rounds_to(n, output_values(chapter))]


@pytest.mark.parametrize("path", QUOTING_PAGES, ids=lambda p: p.name)
def test_every_number_a_page_attributes_to_a_chapter_is_printed_by_it(path):
    assert misquoted(path.read_text()) == []


def test_the_notes_quote_chapter_4_and_chapter_5_and_a_stale_quote_is_caught():
    notes = (ROOT / "docs" / "paper-notes.md").read_text()
    assert {"4", "5"} <= {chapter for chapter, _ in attributed(notes)}  # the check sees the quotes it guards
    stale = notes.replace("rank correlation of only 0.31", "rank correlation of only 0.27", 1)
    assert stale != notes and misquoted(stale) == [("4", "0.27")]
    assert misquoted("Chapter 4 measures 59% of the priorities negative.") == [("4", "59%")]
