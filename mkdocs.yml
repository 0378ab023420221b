# The docs site: `mkdocs build --strict` from the repository root (`pip install .[docs]`).
# tests/test_docs_site.py builds it on CI and checks that every page of docs/ is in the nav or
# in not_in_nav. Plain YAML (no !!python tags), so that the test reads it with yaml.safe_load.
site_name: aerobat_gym
site_description: Simulator of Northeastern's Aerobat, a bat-inspired flapping-wing robot
repo_url: https://github.com/aerobat-gym/aerobat_gym
repo_name: aerobat-gym/aerobat_gym
edit_uri: edit/main/docs/
docs_dir: docs

theme:
  name: material
  features:
    - navigation.sections
    - navigation.top
    - navigation.footer
    - content.code.copy
    - search.highlight

# Links to code files (`../aerobat_gym/params.py`) become links to the repository on repo_url
# (see the hook); every other link that resolves to no page stays a warning, which --strict
# turns into a failure.
hooks:
  - tools/docs_hooks.py

# The API pages (docs/api/) render the docstrings with mkdocstrings. Griffe reads the sources
# statically (nothing is imported, so no numba kernel compiles during a build); the docstrings
# are Google style (Args:/Returns:/Raises:/Attributes:). Naming plugins replaces the default
# list, so search is named too.
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: ["."]
          options:
            docstring_style: google
            docstring_section_style: table
            merge_init_into_class: true
            members_order: source
            filters: ["!^_"]
            heading_level: 2
            show_root_heading: true
            show_source: false
            show_signature_annotations: true
            show_symbol_type_heading: true
            show_symbol_type_toc: true
            show_if_no_docstring: false
            docstring_options:
              # array arguments carry their shape and unit in the docstring, not a type hint
              warn_missing_types: false

validation:
  # a page of docs/ that is neither in the nav nor in not_in_nav fails the strict build
  omitted_files: warn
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
  - pymdownx.highlight
  - pymdownx.superfences
  # index.md includes README.md; a missing file fails the build instead of showing nothing
  - pymdownx.snippets:
      base_path: ["."]
      check_paths: true

# Generated reports (tables a study or benchmark writes beside its data): the pages cite them,
# the site serves them at their paths, and the nav leaves them out.
not_in_nav: |
  /data/**/*.md

nav:
  - Start: index.md
  - The model:
      - The model the code implements: model.md
      - Model choices: model_choices.md
      - Aerodynamics: aerodynamics.md
      - Feathering: feathering.md
      - Wing geometry: wing_geometry.md
      - Inflow: inflow.md
      - Body drag: body_drag.md
      - FDC actuator: fdc_actuator.md
      - FDC box: fdc_box.md
      - Coupling: coupling.md
      - Flight physics: flight_physics.md
      - The as-built robot in flight: as_built_flight.md
  - Studies:
      - Reproducing the paper: reproduction.md
      - Calibration: calibration.md
      - Calibration as built: calibration_as_built.md
      - FDC sensitivity: sensitivity.md
      - Time step: timestep.md
  - Envs and agents:
      - Gymnasium tasks: envs.md
      - Agents (v1): agents.md
      - Agents on the robot as built (v2): agents_v2.md
      - Evaluation: evaluation.md
  - Engineering:
      - Benchmarks: benchmarks.md
      - Contributing: contributing.md
  - API:
      - aerobat_gym.params: api/params.md
      - aerobat_gym.physics: api/physics.md
      - aerobat_gym.envs: api/envs.md
      - aerobat_gym.metrics: api/metrics.md
      - aerobat_gym.control: api/control.md
      - agents: api/agents.md
  - Sources:
      - The wing as built, sources: as_built_wing_sources.md
