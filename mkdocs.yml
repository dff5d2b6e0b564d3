# The documentation site: `mkdocs build --strict` (tests/test_docs.py runs it; the `docs` or
# `test` extra installs what it needs). Pages in docs/, the API from the docstrings.
site_name: georotor
site_description: Rotor-dynamics FMUs with geometric (structure-preserving) internal integrators
docs_dir: docs
strict: true
exclude_docs: |
  /_hooks/
theme:
  name: material
  features:
    - navigation.sections
    - content.code.copy
# strict turns every warning into an error: unknown link targets, missing anchors, absolute
# links and pages left out of the nav are warnings here
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
hooks:
  - docs/_hooks/roles.py
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - admonition
  - pymdownx.superfences
plugins:
  - search
  - mkdocstrings:
      handlers:
        python:
          paths: [fmu_src]
          options:
            # the docstrings are prose with Sphinx roles, no Args/Returns sections: rendered
            # as Markdown (the roles as code, docs/_hooks/roles.py)
            docstring_style: null
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            heading_level: 2
            members_order: source
            show_signature_annotations: true
            separate_signature: true
nav:
  - Home: index.md
  - Tutorials:
      - The FMUs in your master: tutorials/system-simulation.md
      - A ROSS rotor in georotor: tutorials/rotordynamics.md
      - Scripted runs and sweeps: tutorials/scripting.md
      - Maintaining georotor: tutorials/maintainer.md
  - FMUs:
      - JeffcottRotor.fmu: fmus/jeffcott.md
      - FERotor.fmu: fmus/ferotor.md
      - Systems of FMUs: systems.md
      - Ports and a torque-driven shaft: ports.md
  - Running:
      - Hosts: hosts.md
      - FMI 3.0: fmi3.md
      - Sweeps: sweeps.md
      - Command lines: cli.md
      - Campbell and unbalance: analysis.md
  - How and how well:
      - Methods: methods.md
      - Reliability: reliability.md
      - Benchmarks: benchmarks.md
      - Tests: tests.md
      - Layout: layout.md
  - API:
      - Overview: api/index.md
      - georotor.core: api/core.md
      - georotor.rotor: api/rotor.md
      - georotor.components: api/components.md
      - georotor.analysis: api/analysis.md
      - georotor.host: api/host.md
      - georotor.build: api/build.md
      - georotor.fmi: api/fmi.md
      - georotor.sweeps: api/sweeps.md
      - georotor.paper: api/paper.md
