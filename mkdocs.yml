site_name: quadsim
site_description: The Ferry (2017) quadcopter as FMI co-simulation components, with an SSP system and an fmpy master
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  hooks/

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      primary: indigo

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.details

extra_javascript:
  - javascripts/mathjax.js
  - https://unpkg.com/mathjax@3/es5/tex-mml-chtml.js

hooks:
  - docs/hooks/package_tree.py  # the API reader sees the package as installed

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            heading_level: 3
            members_order: source
            show_signature_annotations: true
            separate_signature: true

validation:
  links:
    not_found: warn
    anchors: warn

nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Scenarios: scenarios.md
  - Running:
      - Four ways to run: flavours.md
      - Results and formats: results.md
      - When things go wrong: failures.md
      - Speed: performance.md
      - FMI 3.0: fmi3.md
  - Co-simulation:
      - Coupling and accuracy: coupling.md
      - Your own component or system: own-system.md
  - Studies:
      - Sweeps, Monte Carlo, truth, analysis: studies.md
      - Batches and fleets: fleet.md
      - Browser app: app.md
      - Learning environments: gym.md
  - Components:
      - Plant: components/plant.md
      - Motor: components/motor.md
      - Battery: components/battery.md
      - Sensor: components/sensor.md
      - Controller: components/controller.md
      - Pilot: components/pilot.md
      - Wind: components/wind.md
  - Reference:
      - Command line: cli.md
      - Python API: api.md
  - Contributing:
      - Contributing: contributing.md
      - Architecture: ARCHITECTURE.md
      - Design notes: design-notes.md
