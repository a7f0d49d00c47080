site_name: dnper-edu
site_description: Learn DNPER-DDPG (DDPG with double-network prioritized experience replay) by rebuilding it
repo_name: dnper-edu
docs_dir: docs
strict: true

theme:
  name: material
  font: false  # system fonts: nothing is loaded from Google Fonts
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
  palette:
    - scheme: default
      primary: indigo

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
      execute: true
      allow_errors: false
      include_source: true
      custom_mathjax_url: "../../javascripts/no-cdn-mathjax.js"
  - mkdocstrings:
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: google
            show_source: true
            show_root_heading: true
            show_root_full_path: false
            members_order: source
            separate_signature: true
            show_signature_annotations: true
            heading_level: 2

nav:
  - Home: index.md
  - Theory:
      - DDPG: theory/ddpg.md
      - Twin critics and the clipped target: theory/twin-critics.md
      - Rank-based prioritized replay: theory/prioritized-replay.md
      - The DNPER priority: theory/dnper-priority.md
      - The whole algorithm: theory/algorithm.md
  - Chapters:
      - 1. The task and DDPG: chapters/01_ddpg.ipynb
      - 2. Overestimation and twin critics: chapters/02_twin_critics.ipynb
      - 3. Prioritized replay: chapters/03_prioritized_replay.ipynb
      - 4. The DNPER priority: chapters/04_dnper_priority.ipynb
      - 5. DNPER-DDPG: chapters/05_dnper_ddpg.ipynb
      - 6. Beyond Pendulum: chapters/06_beyond_pendulum.ipynb
      - 7. DNPER-DDPG from scratch: chapters/07_capstone.ipynb
      - 8. Reproducing the paper: chapters/08_reproduction.ipynb
  - Using it:
      - Command line and run folders: usage.md
      - The terminal app: tui.md
  - Notes on the paper: paper-notes.md
  - Performance: performance.md
  - Reproduction: reproduction.md
  - API:
      - Overview: api/index.md
      - Equations: api/equations.md
      - Replay: api/replay.md
      - Networks and noise: api/networks.md
      - Algorithms and training: api/training.md
      - Runs, metrics, reports: api/runs.md
