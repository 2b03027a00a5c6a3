site_name: drake_vs
site_description: Field-of-view-safe visual servoing on Drake
docs_dir: docs
site_dir: site
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
nav:
  - Home: index.md
  - Concepts: concepts.md
  - User guide:
      - Simulating a scenario: simulating.md
      - Robots: robots.md
      - A real camera: camera.md
      - Sweeps: sweeps.md
      - The laws: laws.md
      - The benchmark: benchmark.md
  - Reference: reference.md
  - Results:
      - The paper's claims and the sweeps: results.md
      - The benchmark's results: benchmark-results.md
      - The benchmark's tuning: benchmark-tuning.md
  - Design: design.md
  - Reliability: reliability.md
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
  - pymdownx.superfences
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
  not_found: warn
exclude_docs: |
  *.py
