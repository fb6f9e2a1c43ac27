site_name: pneubend
site_description: Adaptive hysteresis-compensating control of a pneumatic bending actuator, on its digital twin and on the rig.
strict: true
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
exclude_docs: |
  hooks/
hooks:
  - docs/hooks/generated.py
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          options:
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_submodules: false
            members_order: source
            filters: ["!^_"]
            heading_level: 2
markdown_extensions:
  - admonition
  - tables
  - toc:
      permalink: true
  - pymdownx.arithmatex:
      generic: true
  - pymdownx.superfences
  - pymdownx.highlight
extra_javascript:
  - https://unpkg.com/mathjax@3/es5/tex-mml-chtml.js
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
nav:
  - Home: index.md
  - Getting started: getting-started.md
  - Tutorials:
      - The researcher's workflow: tutorials/index.md
      - 1. Identify the actuator: tutorials/identify.md
      - 2. Compare on the fitted twin: tutorials/compare.md
      - 3. Tune every method: tutorials/tune.md
      - 4. Robustness over plants: tutorials/robust.md
      - 5. Rehearse the rig: tutorials/rig.md
      - 6. Reports and figures: tutorials/report.md
  - The method:
      - The controller: method.md
      - Inverse-model feedforward: inverse-feedforward.md
      - The simulated actuator: twin.md
      - Identification: identification.md
      - Identification in your units: identify-csv-units.md
      - Settling window: settling-window.md
  - Your rig:
      - The rig backend: rig.md
      - Rig safety: rig-safety.md
      - Backends and plug-ins: backends.md
      - A microcontroller over serial: serial-protocol.md
      - Logs from other loops: imported-logs.md
  - Studies:
      - Sweeps, tuning and robustness: studies.md
      - Tuning with repeats: tuning-repeats.md
      - Robust statistics: robust-statistics.md
  - Use from Python:
      - Overview: python.md
      - The library surface: python-api.md
  - Outputs:
      - Run directories: outputs.md
      - Run logs: run-logs.md
  - Input rules:
      - Refusals: input-rules.md
      - Limits and timeouts: limits-and-timeouts.md
  - Benchmarks: benchmarks.md
  - Internals:
      - Layout and layers: internals.md
      - Compiled code: compiled-code.md
  - Reference:
      - Command line: reference/cli.md
      - Configuration: reference/config.md
      - Python API: reference/api.md
