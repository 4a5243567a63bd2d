# The documentation site: `pip install -e ".[docs]"`, then `mkdocs serve` (or `mkdocs build --strict`, as CI does).
# Pages are the repository's own Markdown: the README is the home page, docs/*.md the studies,
# docs/guide/ the site's pages; mkdocs_hooks.py maps the links written for GitHub onto the site.
site_name: saint-torchrl
site_description: SAINT-ACC (Das & Won, ICML 2021) as a TorchRL plugin on real SUMO traffic
docs_dir: docs
hooks:
  - mkdocs_hooks.py

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.suggest

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: google
            # the types are in the signatures, not repeated in the docstrings
            docstring_options:
              warn_missing_types: false
            filters: public
            members_order: source
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: true
            signature_crossrefs: false

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: info

nav:
  - Home: index.md
  - Getting started: guide/getting_started.md
  - Composing with TorchRL: guide/torchrl.md
  - Gymnasium and SB3: guide/gymnasium.md
  - Evaluate your own agent: evaluate_your_agent.md
  - The environment: guide/environment.md
  - "Safety at speed: surrogate measures": guide/safety.md
  - "Many agents: a gap per vehicle": guide/multi_agent.md
  - "Safety as a constraint: PPO-Lagrangian": guide/constrained.md
  - Reproducing the paper:
      - Reproducing the paper: guide/reproduce.md
      - Results: guide/results.md
      - The reproduction report: REPRODUCTION.md
      - What settling claims 1-3 would take: power.md
      - How much the agents adapt: agent_adaptation.md
      - "Past one machine: Ray": ray.md
  - Readings and calibrations:
      - Overview: guide/readings.md
      - R_TTC's readings: ttc_readings.md
      - The human driver: calibration.md
      - ACC collisions: acc_collisions.md
      - The ACC time gap: time_gap.md
      - R_e's readings: efficiency_readings.md
      - The step length: step_length.md
      - The roundabout: roundabout.md
  - Speed: guide/speed.md
  - Design: design.md
  - Contributing: CONTRIBUTING.md
  - API reference:
      - saint_torchrl.environment: guide/api/environment.md
      - saint_torchrl.method: guide/api/method.md
      - saint_torchrl.reproduction: guide/api/reproduction.md
