site_name: pneumanip
site_description: Servo-pneumatic manipulators simulated on MuJoCo
docs_dir: docs
site_dir: site
theme:
  name: material
  features:
    - content.code.copy
    - navigation.sections
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              warn_unknown_params: false
              warn_missing_types: false
            show_source: false
            show_root_heading: true
            heading_level: 2
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
exclude_docs: |
  *.py
validation:
  nav:
    omitted_files: warn
    not_found: warn
  links:
    not_found: warn
    anchors: warn
nav:
  - Getting started: index.md
  - Scenes: scenes.md
  - Physics: physics.md
  - Controllers: controllers.md
  - Commissioning: commissioning.md
  - Fitting your axis: fitting.md
  - "Validation: a measured cylinder": validation.md
  - Sweeps: sweeps.md
  - Sweeps on a Ray cluster: cluster.md
  - Testing your controller: testing.md
  - Performance: performance.md
  - The command-line contract: cli.md
  - Architecture: architecture.md
  - API reference:
      - api/index.md
      - Running a scene: api/episode.md
      - Scenes: api/scenes.md
      - Controllers: api/controllers.md
      - Sweeps: api/sweep.md
      - Linearisation: api/linearise.md
