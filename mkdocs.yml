site_name: dnper-edu
site_description: Learn DNPER-DDPG (DDPG with double-network prioritized experience replay) by rebuilding it
site_url: https://dnper-edu.github.io/dnper-edu/
repo_url: https://github.com/dnper-edu/dnper-edu
repo_name: dnper-edu
edit_uri: ""
docs_dir: docs
strict: true

theme:
  name: material
  custom_dir: docs/overrides
  font: false  # system fonts: nothing is loaded from Google Fonts
  features:
    - navigation.sections
    - navigation.top
    - navigation.footer
    - content.code.copy
  palette:
    - media: "(prefers-color-scheme: light)"
      scheme: default
      primary: indigo
      toggle:
        icon: material/weather-night
        name: dark mode
    - media: "(prefers-color-scheme: dark)"
      scheme: slate
      primary: indigo
      toggle:
        icon: material/weather-sunny
        name: light mode

# the run logs, the report's raw tables and JSON are files of the repository, not pages of the site
exclude_docs: |
  overrides/
  build_chapters.py
  hooks.py
  griffe_config.py
  results/**/*.csv
  results/**/*.json
  results/**/tables_*.md
  results/**/changes.md
  results/**/summary.md
  results/**/rule.md
  results/**/rule_change.md
  results/reproduction/verified.md
  results/loop_mutations.md
  results/**/algorithm_*.md
  results/preregistered/analysis*.md
  results/reproduction/cells/
  results/reproduction/previous/cells/
not_in_nav: |
  results/reproduction/report/report.md
  results/reproduction/previous/report/report.md

hooks:
  - docs/hooks.py

extra_css:
  - assets/katex/katex.min.css
  - stylesheets/extra.css
extra_javascript:
  - assets/katex/katex.min.js
  - assets/katex/contrib/auto-render.min.js
  - javascripts/katex-init.js

markdown_extensions:
  - admonition
  - attr_list
  - md_in_html
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

plugins:
  - search
  - mkdocs-jupyter:
      include: ["chapters/*.ipynb"]
      execute: false  # the executed copies in docs/chapters/ (make chapters) are rendered as they are
      allow_errors: false
      include_source: true
      custom_mathjax_url: "../../javascripts/no-cdn-mathjax.js"
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options:
            extensions:
              - docs/griffe_config.py:ConfigFieldHelp  # each Config field's help, as the CLI's --help shows it
            docstring_style: google
            show_source: true
            show_root_heading: true
            show_root_full_path: false
            members_order: source
            separate_signature: true
            show_signature_annotations: true
            show_attribute_values: false  # ALGORITHMS is its docstring's table, not a dict of AlgoSpec(...)
            heading_level: 2

nav:
  - Home: index.md
  - Theory:
      - DDPG: theory/ddpg.md
      - Twin critics and the clipped target: theory/twin-critics.md
      - Rank-based prioritized replay: theory/prioritized-replay.md
      - The DNPER priority: theory/dnper-priority.md
      - The whole algorithm: theory/algorithm.md
  - Algorithms:
      - DDPG: algorithms/ddpg.md
      - PER-DDPG: algorithms/per-ddpg.md
      - TD3: algorithms/td3.md
      - PPO (Stable-Baselines3): algorithms/ppo.md
      - DNPER-DDPG: algorithms/dnper-ddpg.md
  - Chapters:
      - 1. The task and DDPG: chapters/01_ddpg.ipynb
      - 2. Overestimation and twin critics: chapters/02_twin_critics.ipynb
      - 3. Prioritized replay: chapters/03_prioritized_replay.ipynb
      - 4. The DNPER priority: chapters/04_dnper_priority.ipynb
      - 5. DNPER-DDPG: chapters/05_dnper_ddpg.ipynb
      - 6. Beyond Pendulum: chapters/06_beyond_pendulum.ipynb
      - 7. DNPER-DDPG from scratch: chapters/07_capstone.ipynb
      - 8. Reproducing the paper: chapters/08_reproduction.ipynb
  - Solutions: solutions.md
  - Using it:
      - Command line and run folders: usage.md
      - The terminal app: tui.md
      - What the logs mean: logs.md
  - The paper, measured:
      - Notes on the paper: paper-notes.md
      - Reproduction: reproduction.md
      - Performance: performance.md
  - References: references.md
  - API:
      - Overview: api/index.md
      - Equations: api/equations.md
      - Replay: api/replay.md
      - Networks and noise: api/networks.md
      - Algorithms and training: api/training.md
      - Runs, metrics, reports: api/runs.md
      - Course: api/course.md
