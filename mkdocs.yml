site_name: qpshare
site_description: Optimization-based shared control of a robotic wheelchair
repo_name: qpshare
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  readme_hook.py
theme:
  name: readthedocs
hooks:
  - docs/readme_hook.py
nav:
  - Guide: index.md
  - Safety and faults: safety.md
  - Getting the user through: planning.md
  - Replaying recordings: replay.md
  - Driving it yourself, and learning with it: drive.md
  - Studies on Dask: study.md
  - API reference:
      - Top level: api/index.md
      - Control (on the chair): api/control.md
      - Planning: api/planning.md
      - Simulation: api/sim.md
      - Applications: api/apps.md
      - Environment: api/envs.md
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: google
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            show_signature_annotations: true
            separate_signature: true
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
