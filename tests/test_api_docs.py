"""Every public name of dnper_edu (its __all__) has a docstring and is on an API page of the site."""

from __future__ import annotations

import ast
import inspect
import re
from pathlib import Path

import pytest

import dnper_edu

ROOT = Path(__file__).resolve().parents[1]


def documented_modules() -> set[str]:
    """The modules the API pages render with mkdocstrings (``::: module``)."""
    text = " ".join(p.read_text() for p in (ROOT / "docs" / "api").glob("*.md"))
    return set(re.findall(r"^::: ([\w.]+)\s*$", text, flags=re.M))


def attribute_docstrings(module: str) -> dict[str, str]:
    """Module-level ``NAME = ...`` followed by a string literal: the docstring mkdocstrings shows for it."""
    tree = ast.parse(Path(inspect.getfile(__import__(module, fromlist=["_"]))).read_text())
    out = {}
    for before, after in zip(tree.body, tree.body[1:], strict=False):
        target = before.target if isinstance(before, ast.AnnAssign) else (
            before.targets[0] if isinstance(before, ast.Assign) else None)
        if isinstance(target, ast.Name) and isinstance(after, ast.Expr) and isinstance(after.value, ast.Constant) \
                and isinstance(after.value.value, str):
            out[target.id] = after.value.value
    return out


def where(name: str) -> tuple[str, str | None]:
    """The module that defines ``name`` and its docstring."""
    obj = getattr(dnper_edu, name)
    if inspect.isclass(obj) or inspect.isfunction(obj):
        return obj.__module__, obj.__doc__
    for module in sorted(documented_modules()):
        docs = attribute_docstrings(module)
        if name in docs:
            return module, docs[name]
    return "(not found)", None


@pytest.mark.parametrize("name", dnper_edu.__all__)
def test_every_public_name_has_a_docstring_on_an_api_page(name):
    module, doc = where(name)
    assert doc and doc.strip(), f"dnper_edu.{name} has no docstring"
    assert module in documented_modules(), f"dnper_edu.{name} ({module}) is on no API page (docs/api/*.md)"


def test_the_check_fails_for_a_name_without_a_docstring(monkeypatch):
    def undocumented():
        pass

    monkeypatch.setattr(dnper_edu, "undocumented", undocumented, raising=False)
    with pytest.raises(AssertionError, match="has no docstring"):
        test_every_public_name_has_a_docstring_on_an_api_page("undocumented")
