site_name: apf-robot
site_description: Reinforcement-learning navigation with an artificial potential field and virtual water flow, on a grid and on a simulated differential-drive robot.
docs_dir: docs
strict: true
exclude_docs: |
  generated/
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.snippets:
      base_path: [docs]
      check_paths: true
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            members_order: source
            filters: ["!^_"]
nav:
  - Getting started: index.md
  - The method and the paper: method.md
  - Reproduced numbers: reproduction.md
  - Against the baselines: baselines.md
  - Speed and scale: speed.md
  - The robot and noise: robot.md
  - Gymnasium: gymnasium.md
  - Worlds from maps: worlds-from-maps.md
  - MiniGrid: minigrid.md
  - Stable-Baselines3 and reward shaping: sb3.md
  - Unknown worlds: unknown-worlds.md
  - Changing worlds and teams: changing-worlds.md
  - Teams: teams.md
  - World files and result documents: file-formats.md
  - Field files and the overflow-free field: field-representation.md
  - Recordings: recordings.md
  - Sweeps and clusters: sweeps.md
  - Inputs, outputs and promises: promises.md
  - Python API: python-api.md
  - API reference: api.md
  - Developing: development.md
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
