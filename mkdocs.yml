# The documentation site: `make docs` builds it into site/ with --strict (a broken link, a
# missing page or an unresolved reference fails the build); tests/test_docs_site.py runs that
# build in `make test`. Generated pages (cube schema, API reference, tutorial, changelog) come
# from docs/hooks.py. Everything renders offline: no plugin here fetches from the network.
site_name: Admissibility Atlas
site_description: >-
  Steady crack propagation in Slepyan's chain: Wiener-Hopf profiles, fracture criteria as
  plug-ins, admissibility atlases as CF NetCDF cubes, a compiled time-domain simulator.
repo_name: admissibility-atlas
docs_dir: docs
site_dir: site
strict: true
exclude_docs: |
  hooks.py
  __pycache__/
  data/
hooks:
  - docs/hooks.py

theme:
  name: material
  # system fonts: the default Google font would be fetched by the reader's browser
  font: false
  features:
    - navigation.sections
    - navigation.top
    - content.code.copy
    - search.highlight
  palette:
    - scheme: default
      primary: blue grey

markdown_extensions:
  - admonition
  - attr_list
  - footnotes
  - tables
  - toc:
      permalink: true
  - pymdownx.superfences
  - pymdownx.highlight
  - pymdownx.inlinehilite

plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          options:
            docstring_style: numpy
            extensions:
              - docs/hooks.py:EscapeMathLinks
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            members_order: source
            filters: ["!^_"]
            show_if_no_docstring: false
            separate_signature: true
            show_signature_annotations: false

validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
  nav:
    omitted_files: warn
    not_found: warn

nav:
  - Home: index.md
  - Getting started: getting_started.md
  - Tutorial: tutorial.md
  - Guides:
      - Asking the atlas: asking.md
      - Criteria as plug-ins: criteria.md
      - Lattices: lattices.md
      - Time-domain simulation: simulation.md
      - Figures: figures.md
      - Cube schema: cube_schema.md
      - Bad input: bad_input.md
  - Physics and science:
      - Physics: physics.md
      - Science notes: science.md
      - Criteria findings: criteria_findings.md
  - Engineering:
      - Accuracy: accuracy.md
      - Performance: performance.md
      - Architecture: architecture.md
      - Decisions:
          - decisions/index.md
          - decisions/load-cases.md
          - decisions/profile-samples.md
          - decisions/processes.md
          - decisions/hdf5-lock.md
          - decisions/plugins.md
          - decisions/swept-lattices.md
          - decisions/fit-intervals.md
          - decisions/steady-starts.md
          - decisions/third-derivative.md
      - Contributing: contributing.md
      - Changelog: changelog.md
  - API:
      - Public API: API.md
      - atlas.cli: reference/atlas.cli.md
      - atlas.pipeline: reference/atlas.pipeline.md
      - atlas.plotting: reference/atlas.plotting.md
      - atlas.analysis: reference/atlas.analysis.md
      - atlas.cubes: reference/atlas.cubes.md
      - atlas.simulation: reference/atlas.simulation.md
      - atlas.links: reference/atlas.links.md
      - atlas.criteria: reference/atlas.criteria.md
      - atlas.steady: reference/atlas.steady.md
      - atlas.solver: reference/atlas.solver.md
      - atlas.lattices: reference/atlas.lattices.md
      - atlas.core: reference/atlas.core.md
