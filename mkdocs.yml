# The documentation site: `make docs` (mkdocs build --strict into site/), `.venv/bin/mkdocs serve` to preview.
site_name: commaware
site_description: Channel learning and communication-aware motion planning (Rust core, Gymnasium environments)
docs_dir: docs
site_dir: site
strict: true

theme:
  name: material
  font: false
  features:
    - navigation.sections
    - navigation.top
    - navigation.footer
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      toggle: {icon: material/brightness-7, name: Dark mode}
    - scheme: slate
      toggle: {icon: material/brightness-4, name: Light mode}

# BENCHMARKS.md, paper/RESULTS.md, train/README.md, ... stay where they are written and are served at their
# repository paths (docs/hooks.py), so each has one source and its relative links work on GitHub and here.
hooks:
  - docs/hooks.py
exclude_docs: |
  /hooks.py
  /sphinx_roles.py
watch:
  - README.md
  - BENCHMARKS.md
  - benchmarks
  - baselines
  - paper
  - train
  - envs/commaware

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: [!relative $config_dir]
      check_paths: true

plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [envs, .]
          options:
            extensions:
              - docs/sphinx_roles.py
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            separate_signature: true
            show_signature_annotations: true
            filters: ["!^_"]
            heading_level: 2
            # commaware._core is compiled: Griffe imports it for the docstrings the extension carries (the Rust
            # doc comments) and takes the signatures from its stub envs/commaware/_core.pyi. Without inspection
            # only the stub is read, and most of the reference has no text.
            allow_inspection: true

nav:
  - Home: index.md
  - User guide: guide.md
  - The benchmark: benchmark.md
  - Environments: environments.md
  - Teams: team.md
  - Design notes: design.md
  - Reliability: reliability.md
  - Performance:
      - performance.md
      - Benchmark tables: BENCHMARKS.md
  - Results and studies:
      - The paper's figures: paper/RESULTS.md
      - Training: train/README.md
      - Committed agents: train/agents/README.md
      - Planner fragility: benchmarks/planner_fragility.md
      - Planners' frontier: benchmarks/frontier.md
      - Beam search before and after: benchmarks/beam_search.md
      - Learned leaf value: benchmarks/learned_value.md
      - Planners' frontier, CommAware and ChannelLearning: benchmarks/frontier_secondary.md
      - Clairvoyant reference: benchmarks/clairvoyant.md
      - Long run: benchmarks/long_run.md
      - Beta study: benchmarks/beta_study.md
      - Beta study, exact sampler: benchmarks/beta_study_exact.md
      - Beta study, no multipath: benchmarks/beta_study_no_multipath.md
      - Beta study, exact sampler, no multipath: benchmarks/beta_study_exact_no_multipath.md
  - API reference:
      - api/index.md
      - commaware: api/commaware.md
      - Environments: api/envs.md
      - baselines: api/baselines.md
      - train: api/train.md
