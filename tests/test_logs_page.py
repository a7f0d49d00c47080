"""The logs page (docs/logs.md) documents every column the run folder's CSV files get, and the fields of
the terminal app's header: a column written and not explained there fails here."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

from dnper_edu.runs import COLUMNS

ROOT = Path(__file__).resolve().parents[1]
PAGE = ROOT / "docs" / "logs.md"
#: the labels of dnper-tui's two header lines (tui/model.py, status_text)
TUI_HEADER = ("seed", "queued", "step", "episode", "last ep", "best ep", "eval", "steps/s", "ETA", "saved",
              "final eval")


def documented(page: str) -> dict[str, set[str]]:
    """File name -> the columns its section's table lists (rows that start with a column in backticks)."""
    out: dict[str, set[str]] = {}
    for name in COLUMNS:
        section = re.search(rf"^## {name}\.csv.*?(?=^## |\Z)", page, flags=re.M | re.S)
        out[name] = set(re.findall(r"^\| `(\w+)` \|", section.group(0), flags=re.M)) if section else set()
    return out


def undocumented(page: str, columns: dict[str, tuple[str, ...]] = COLUMNS) -> list[str]:
    shown = documented(page)
    return [f"{name}.csv: {c}" for name, cols in columns.items() for c in cols if c not in shown.get(name, set())]


def test_every_column_written_is_on_the_logs_page():
    assert undocumented(PAGE.read_text()) == []


def test_a_new_column_without_its_row_is_caught():
    columns = {**COLUMNS, "updates": (*COLUMNS["updates"], "grad_norm")}
    assert undocumented(PAGE.read_text(), columns) == ["updates.csv: grad_norm"]


def test_the_page_documents_no_column_that_is_not_written():
    for name, shown in documented(PAGE.read_text()).items():
        assert shown <= set(COLUMNS[name]), f"{name}.csv: {sorted(shown - set(COLUMNS[name]))} are not written"


@pytest.mark.parametrize("label", TUI_HEADER)
def test_every_header_field_of_the_tui_is_on_the_logs_page(label):
    header = re.search(r"^## The terminal app's header.*?(?=^## |\Z)", PAGE.read_text(), flags=re.M | re.S)
    assert header is not None
    assert re.search(rf"`[^`\n]*{re.escape(label)}[^`\n]*`", header.group(0)), f"{label!r} is not on the page"
    assert label in (ROOT / "tui" / "model.py").read_text(), f"{label!r} is no longer in the TUI's header"


def test_the_logs_page_is_in_the_navigation():
    assert "logs.md" in (ROOT / "mkdocs.yml").read_text()
