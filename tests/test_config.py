"""Config: the paper's defaults, validation with one-line messages, files."""

import json
from pathlib import Path

import pytest

from dnper_edu.config import Config
from dnper_edu.errors import ConfigError


def test_paper_defaults():
    c = Config()
    assert (c.buffer_size, c.batch_size, c.gamma, c.actor_lr, c.critic_lr, c.tau, c.noise) == (
        10_000, 64, 0.99, 5e-4, 1e-3, 0.005, "ou",
    )
    assert c.alpha == 0.7 and c.beta0 == 0.5


@pytest.mark.parametrize(
    ("changes", "message"),
    [
        ({"buffer_size": -5}, "buffer_size must be an integer > 0, got -5"),
        ({"batch_size": 0}, "batch_size must be an integer > 0"),
        ({"batch_size": 128, "buffer_size": 100, "learning_starts": 200}, "batch_size must be at most buffer_size"),
        ({"gamma": 0.0}, "gamma must be a number > 0.0 and <= 1.0"),
        ({"gamma": 1.5}, "gamma must be"),
        ({"tau": 0.0}, "tau must be"),
        ({"alpha": -0.1}, "alpha must be a number >= 0.0"),
        ({"beta0": 1.2}, "beta0 must be"),
        ({"actor_lr": 0.0}, "actor_lr must be a number > 0.0"),
        ({"critic_lr": -1e-3}, "critic_lr must be"),
        ({"learning_starts": 10}, "learning_starts must be at least batch_size"),
        ({"algo": "sac"}, "algo must be one of ddpg, per-ddpg, td3, dnper"),
        ({"noise": "pink"}, "noise must be one of ou, gaussian"),
        ({"batch_size": 2.5}, "batch_size must be an integer"),
        ({"batch_size": True}, "batch_size must be an integer"),
        ({"gamma": "high"}, "gamma must be a number"),
        ({"gamma": float("nan")}, "gamma must be a finite number"),
        ({"hidden_sizes": [64, -1]}, "hidden_sizes must be a non-empty list of positive integers"),
        ({"hidden_sizes": []}, "hidden_sizes must be"),
        ({"env_id": 3}, "env_id must be a string"),
        ({"policy_delay": 0}, "policy_delay must be"),
        ({"replay": "prioritized"}, "replay must be one of uniform, rank"),
    ],
)
def test_invalid_values_name_the_field(changes, message):
    with pytest.raises(ConfigError) as info:
        Config(**changes)
    assert message in str(info.value)
    assert "\n" not in str(info.value)


def test_coercion():
    c = Config(hidden_sizes="32, 16", batch_size=32.0, gamma=1)
    assert c.hidden_sizes == (32, 16) and c.batch_size == 32 and isinstance(c.gamma, float)


def test_dict_and_file_round_trip(tmp_path):
    c = Config(algo="td3", seed=3, hidden_sizes=(32, 32))
    assert Config.from_dict(c.to_dict()) == c
    c.save(tmp_path / "c.json")
    assert Config.load(tmp_path / "c.json") == c


def test_file_errors(tmp_path):
    with pytest.raises(ConfigError, match="unknown setting 'bufer_size'"):
        Config.from_dict({"bufer_size": 10})
    (tmp_path / "bad.json").write_text("{not json")
    with pytest.raises(ConfigError, match="not valid JSON"):
        Config.load(tmp_path / "bad.json")
    with pytest.raises(ConfigError, match="does not exist"):
        Config.load(tmp_path / "missing.json")
    (tmp_path / "list.json").write_text(json.dumps([1, 2]))
    with pytest.raises(ConfigError, match="must be a mapping"):
        Config.load(tmp_path / "list.json")


# -- every field documented once: its help, shown by the CLI's --help and by the API page ---------------------

def fields_without_help(cls=Config) -> list[str]:
    """The fields of ``cls`` whose ``metadata["help"]`` is missing or blank."""
    import dataclasses

    return [f.name for f in dataclasses.fields(cls) if not str(f.metadata.get("help", "")).strip()]


def squeezed(text: str) -> str:
    """Text without whitespace: argparse wraps lines (and breaks at hyphens), the words stay."""
    return "".join(text.split())


def cli_help_mismatches(parser=None) -> list[str]:
    """Fields whose option in ``dnper-edu train --help`` does not show the field's help text."""
    import dataclasses

    from dnper_edu.cli import build_parser
    from dnper_edu.config import field_help

    parser = parser or build_parser()
    train = next(a for a in parser._subparsers._group_actions if a.dest == "command").choices["train"]
    actions = {a.dest: a for a in train._actions}
    shown = squeezed(train.format_help())
    bad = []
    for f in dataclasses.fields(Config):
        action = actions.get(f.name)
        if action is None or not (action.help or "").startswith(field_help(f.name)) \
                or squeezed(field_help(f.name)) not in shown:
            bad.append(f.name)
    return bad


def api_docstrings() -> dict[str, str]:
    """The docstring the API page renders for each attribute of Config (griffe with the site's extension)."""
    import griffe
    import yaml

    text = (Path(__file__).resolve().parents[1] / "mkdocs.yml").read_text()
    spec = yaml.load(text, Loader=yaml.BaseLoader)  # (BaseLoader: mkdocs.yml's !!python tags are not needed)
    python = next(p["mkdocstrings"] for p in spec["plugins"] if isinstance(p, dict) and "mkdocstrings" in p)
    extensions = python["handlers"]["python"]["options"]["extensions"]
    root = Path(__file__).resolve().parents[1]
    loaded = griffe.load_extensions(*(str(root / e) for e in extensions))
    module = griffe.load("dnper_edu.config", extensions=loaded, search_paths=[str(root)])
    return {name: (m.docstring.value if m.docstring else "") for name, m in module["Config"].members.items()}


def api_mismatches(docstrings: dict[str, str]) -> list[str]:
    """Fields whose API docstring does not begin with the field's help text (its first paragraph)."""
    import dataclasses

    from dnper_edu.config import field_help

    return [f.name for f in dataclasses.fields(Config)
            if docstrings.get(f.name, "").split("\n\n")[0] != field_help(f.name)]


def test_every_field_has_help():
    assert fields_without_help() == []


def test_the_check_finds_a_field_without_help():
    import dataclasses

    @dataclasses.dataclass
    class Wrong:
        documented: int = dataclasses.field(default=1, metadata={"help": "a documented setting"})
        undocumented: int = 2
        blank: int = dataclasses.field(default=3, metadata={"help": " "})

    assert fields_without_help(Wrong) == ["undocumented", "blank"]


def test_the_cli_help_of_every_field_is_the_field_help():
    assert cli_help_mismatches() == []


def test_the_cli_check_finds_an_option_with_other_help():
    from dnper_edu.cli import build_parser

    parser = build_parser()
    train = next(a for a in parser._subparsers._group_actions if a.dest == "command").choices["train"]
    next(a for a in train._actions if a.dest == "tau").help = "typed again, differently"
    assert cli_help_mismatches(parser) == ["tau"]


def test_the_api_page_shows_every_field_help():
    text = "\n".join(p.read_text() for p in (Path(__file__).resolve().parents[1] / "docs" / "api").glob("*.md"))
    assert "::: dnper_edu.config" in text
    docstrings = api_docstrings()
    assert api_mismatches(docstrings) == []
    assert "default `10000`" in docstrings["buffer_size"] and "`--buffer-size`" in docstrings["buffer_size"]


def test_the_api_check_finds_a_field_without_its_help():
    docstrings = api_docstrings()
    docstrings["gamma"] = "discount"
    del docstrings["alpha"]
    assert api_mismatches(docstrings) == ["gamma", "alpha"]
