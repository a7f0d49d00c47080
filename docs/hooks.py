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
    they are written (`dnper_edu.course.solutions.THINK`). The algorithm pages get their settings and
    pieces from the library (`algorithm_placeholders`)."""
    markdown = algorithm_placeholders(markdown)
    if page.file.src_uri.startswith(("algorithms/", "logs")):
        markdown = direct_api_links(markdown, page.file.src_uri)
    if "<!-- THINK -->" not in markdown:
        return markdown
    from dnper_edu.course.solutions import THINK

    def key(k: str) -> tuple[int, ...]:
        return tuple(int(x) for x in k.split("."))

    items = "\n".join(f"- **Exercise {k}.** {THINK[k]}" for k in sorted(THINK, key=key))
    return markdown.replace("<!-- THINK -->", items)


# -- the algorithm pages: their settings and pieces, generated from the library so they cannot drift ---------

#: the settings each algorithm page lists, beyond those every DDPG-family algorithm shares
DDPG_SETTINGS = ("buffer_size", "batch_size", "gamma", "actor_lr", "critic_lr", "tau", "hidden_sizes",
                 "learning_starts", "noise", "noise_sigma", "ou_theta", "ou_dt")
REPLAY_SETTINGS = ("alpha", "beta0", "beta_steps", "priority_eps", "rank_sampler")
TWIN_SETTINGS = ("target_noise", "target_noise_clip")
PAGE_SETTINGS = {
    "ddpg": DDPG_SETTINGS,
    "per-ddpg": DDPG_SETTINGS + REPLAY_SETTINGS,
    "td3": DDPG_SETTINGS + TWIN_SETTINGS,
    "dnper": DDPG_SETTINGS + TWIN_SETTINGS + REPLAY_SETTINGS,
}
#: the algorithm overrides of Config (None: the algorithm's own), with the AlgoSpec field each one sets
SPEC_SETTINGS = {"replay": "replay", "priority": "priority", "actor_objective": "actor_objective",
                 "policy_delay": "policy_delay"}
BOOKKEEPING = ("algo", "env_id", "seed", "total_steps", "eval_every", "eval_episodes", "log_every",
               "checkpoint_every", "threads", "portable")
_PLACEHOLDER = re.compile(r"<!-- (SETTINGS|PIECES) ([\w-]+) -->")


def _cell(text: str) -> str:
    return text.replace("|", r"\|")


def settings_table(algo: str) -> str:
    """The settings an algorithm uses, with its defaults and each field's help (`Config`), as Markdown."""

    from dnper_edu.algorithms import ALGORITHMS
    from dnper_edu.cli import option_flag
    from dnper_edu.config import field_help, format_setting, setting_field

    if algo == "ppo":
        return ppo_settings_table()
    rows = ["| setting | option | default | what it is |", "|---|---|---|---|"]
    for name in PAGE_SETTINGS[algo]:
        rows.append(f"| `{name}` | `{option_flag(name)}` | `{format_setting(setting_field(name).default)}` | "
                    f"{_cell(field_help(name))} |")
    spec = ALGORITHMS[algo]
    for name, attr in SPEC_SETTINGS.items():
        rows.append(f"| `{name}` | `{option_flag(name)}` | `{format_setting(getattr(spec, attr))}` ({algo}'s own) | "
                    f"{_cell(field_help(name))} |")
    return "\n".join(rows)


def ppo_settings_table() -> str:
    """PPO's settings: the `Config` fields a PPO run uses, then Stable-Baselines3's hyperparameters as
    `make_ppo` sets them (SB3's own defaults, read from its signature, except what make_ppo passes)."""
    import inspect

    from dnper_edu.config import Config, field_help, format_setting
    from dnper_edu.study.sb3 import PPO_SETTINGS, SB3_HYPERPARAMETERS

    cfg = Config()
    rows = ["| setting | default | what it is |", "|---|---|---|"]
    for name in PPO_SETTINGS:
        if name not in BOOKKEEPING:
            rows.append(f"| `{name}` | `{format_setting(getattr(cfg, name))}` | {_cell(field_help(name))} |")
    try:
        from stable_baselines3 import PPO
    except ImportError:  # the compare extra is not installed: say so rather than guess SB3's defaults
        return "\n".join(rows) + "\n\n(Stable-Baselines3 is not installed where this page was built.)"
    signature = inspect.signature(PPO.__init__).parameters
    passed = {"n_steps": "`min(2048, total_steps)`", "batch_size": "`min(64, n_steps)`",
              "gamma": "the run's `gamma`"}
    sb3 = ["| SB3 hyperparameter | value here | SB3's default |", "|---|---|---|"]
    for name in SB3_HYPERPARAMETERS:
        default = signature[name].default
        sb3.append(f"| `{name}` | {passed.get(name, 'its default')} | `{default!r}` |")
    sb3.append("| `policy_kwargs` | `net_arch`: the run's `hidden_sizes`, for the policy and the value network "
               "alike | `None` (64 x 64) |")
    return "\n".join(rows) + "\n\n" + "\n".join(sb3)


def pieces_table(algo: str) -> str:
    """What an algorithm is made of (its `AlgoSpec` in `ALGORITHMS`), as a Markdown table."""
    from dnper_edu.algorithms import ALGORITHMS

    s = ALGORITHMS[algo]
    replay = {"uniform": "uniform", "rank": "rank-based (eq. 12-13)"}[s.replay]
    priority = {None: "none", "td": r"$\lvert\delta\rvert + \varepsilon$", "dnper": "eq. 14"}[s.priority]
    actor = {"q1": "$Q_1$" if s.n_critics > 1 else "$Q$", "min": r"$\min(Q_1, Q_2)$"}[s.actor_objective]
    noise = "none" if not s.target_noise else (
        "clipped Gaussian, one draw per critic" if s.independent_target_noise else "clipped Gaussian, shared")
    rows = ["| critics | replay | priority | actor maximises | policy delay | target-policy noise |",
            "|---|---|---|---|---|---|",
            f"| {s.n_critics} | {replay} | {priority} | {actor} | {s.policy_delay} | {noise} |"]
    return "\n".join(rows)


def algorithm_placeholders(markdown: str) -> str:
    """``<!-- SETTINGS algo -->`` and ``<!-- PIECES algo -->`` replaced by their tables."""
    def table(m: re.Match) -> str:
        return settings_table(m.group(2)) if m.group(1) == "SETTINGS" else pieces_table(m.group(2))

    return _PLACEHOLDER.sub(table, markdown)


_API_REF = re.compile(r"\]\[(dnper_edu(?:\.\w+)+)\]")


def api_pages() -> dict[str, str]:
    """Module -> the API page that renders it (``::: module`` in docs/api/*.md)."""
    out = {}
    for page in sorted((ROOT / "docs" / "api").glob("*.md")):
        for module in re.findall(r"^::: ([\w.]+)\s*$", page.read_text(), flags=re.M):
            out[module] = page.name
    return out


def api_link(identifier: str, page_path: str) -> str:
    """The link from page ``page_path`` (relative to docs/) to ``identifier``'s entry on its API page.

    The theory pages render some functions too, so an autorefs link ``[x][dnper_edu...]`` would have two
    targets; this one always goes to the API page. An identifier that does not exist, lives on no API page
    or has no docstring (mkdocstrings would not render it, so the anchor would be missing) stops the build.
    """
    import importlib

    pages = api_pages()
    parts = identifier.split(".")
    for i in range(len(parts), 0, -1):
        module = ".".join(parts[:i])
        if module in pages:
            break
    else:
        raise ValueError(f"{page_path}: {identifier} is in no module of an API page (docs/api/*.md)")
    obj = importlib.import_module(module)
    for name in parts[i:]:
        if not hasattr(obj, name):
            raise ValueError(f"{page_path}: {identifier} does not exist")
        obj = getattr(obj, name)
    if not (getattr(obj, "__doc__", None) or "").strip():
        raise ValueError(f"{page_path}: {identifier} has no docstring, so no entry on the API page")
    depth = page_path.count("/")
    return "../" * depth + f"api/{pages[module]}#{identifier}"


def direct_api_links(markdown: str, page_path: str) -> str:
    """``[text][dnper_edu.x.y]`` as a direct link to the entry on the API page (see `api_link`)."""
    return _API_REF.sub(lambda m: f"]({api_link(m.group(1), page_path)})", markdown)
