"""A griffe extension for the API pages: each field of `dnper_edu.config.Config` gets as its docstring the
help text written once in the field (``metadata["help"]``), with what it accepts and its default. The CLI's
``--help`` shows the same text (`dnper_edu.config.field_help`); tests/test_config.py checks both."""

from __future__ import annotations

import dataclasses
from typing import Any

import griffe

CONFIG_PATH = "dnper_edu.config.Config"


def field_docstring(name: str) -> str:
    """What the API page says about one setting: its help, then what it accepts and its default."""
    from dnper_edu.cli import option_flag
    from dnper_edu.config import field_help, format_setting, setting_allowed, setting_field

    f, option = setting_field(name), option_flag(name)
    allowed = setting_allowed(name) + (" or `none`" if "None" in str(f.type) else "")
    return (f"{field_help(name)}\n\nAccepts {allowed}; default `{format_setting(f.default)}`; "
            f"on the command line `{option}`.")


class ConfigFieldHelp(griffe.Extension):
    """Gives each attribute of ``Config`` its field's help as docstring."""

    def on_class_members(self, *, node: Any, cls: griffe.Class, agent: Any, **kwargs: Any) -> None:
        if cls.path != CONFIG_PATH:
            return
        from dnper_edu.config import Config

        for f in dataclasses.fields(Config):
            attr = cls.members.get(f.name)
            if attr is not None:
                attr.docstring = griffe.Docstring(field_docstring(f.name), parent=attr)
