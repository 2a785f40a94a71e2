site_name: sh-gym
site_description: Drone collision-avoidance environments, the spherical-harmonics MPC planner and a fair benchmark harness
repo_url: https://github.com/sh-gym/sh-gym
docs_dir: docs
site_dir: site
strict: true
# docs/bench and docs/results hold raw sweep outputs (CSV, generated summaries that link to plots kept only
# locally): data in the repository, not pages of the site. Pages name those folders as paths.
exclude_docs: |
  bench/
  results/
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: null  # free-form docstrings (units in prose), rendered as Markdown
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
            merge_init_into_class: true
            show_if_no_docstring: false
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
nav:
  - Home: index.md
  - Results: results.md
  - Guides:
      - The environment: guides/environment.md
      - Writing a planner: guides/writing-a-planner.md
      - Writing a scenario: guides/writing-a-scenario.md
      - Planner architecture: guides/architecture.md
      - The SH free-space estimator: guides/sh-estimator.md
      - SH-MPC: guides/sh-mpc.md
      - Baselines: guides/baselines.md
      - Comparing planners: guides/benchmark.md
      - Reinforcement learning: guides/rl.md
      - Reproducing the paper: guides/reproducing-the-paper.md
  - The field's metrics: metrics.md
  - Scaling: scaling.md
  - Reliability: reliability.md
  - Status and known gaps: status.md
  - API reference:
      - sh_gym: api/sh_gym.md
      - planners: api/planners.md
      - evaluation: api/evaluation.md
