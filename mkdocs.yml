site_name: lce_jump_env
site_description: >-
  A simulator, its analysis and Gymnasium environments for the light-driven, self-jumping
  liquid crystal elastomer balloon of Sun, Dai, Li & Xu (Polymers 2023)
docs_dir: docs
strict: true
# the docstrings' Sphinx roles shown as code (not a page)
hooks:
  - docs/hooks.py
exclude_docs: |
  hooks.py

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight

validation:
  # every broken link, anchor or nav entry is a warning, and --strict makes a warning fail
  nav:
    omitted_files: warn
    not_found: warn
    absolute_links: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
      # GitHub's anchors, so that a link that works on GitHub works here (docs/reproduction.md)
      slugify: !!python/object/apply:pymdownx.slugs.slugify {kwds: {case: lower}}
  - pymdownx.highlight
  - pymdownx.superfences
  # docs/changelog.md includes the repository's CHANGELOG.md (paths relative to the repository
  # root: build from there); a missing file fails the build
  - pymdownx.snippets:
      check_paths: true

plugins:
  - search
  # the API reference (docs/api/) is read from the source by griffe's static analysis: nothing
  # of the package is imported (no numba compile, no display for matplotlib or pygame)
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - The simulator: simulator.md
  - The environments: env.md
  - Controllers: controllers.md
  - Training: training.md
  - Reproduction of the paper: reproduction.md
  - Benchmark: benchmark.md
  - Robustness:
      - "The honest sensor and plants off the model": robustness.md
      - "Plants off the model: identification": identification.md
  - Scaling out on Ray: scaling.md
  - Hardening (bad input): hardening.md
  - Changelog: changelog.md
  - API reference:
      - lce_jump_env: api/index.md
      - lce_jump_env.params: api/params.md
      - lce_jump_env.simulate: api/simulate.md
      - lce_jump_env.plant: api/plant.md
      - lce_jump_env.envs.env: api/envs.env.md
      - lce_jump_env.envs.vector: api/envs.vector.md
      - lce_jump_env.envs.tasks: api/envs.tasks.md
      - lce_jump_env.analysis: api/analysis.md
      - lce_jump_env.control: api/control.md
      - lce_jump_env.control.policies: api/control.policies.md
      - lce_jump_env.control.controllers: api/control.controllers.md
