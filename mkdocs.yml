# The documentation site: `make docs` builds it into site/ (open site/index.html).  Built from
# docs/*.md and an API reference generated from the docstrings (docs/hooks/api.py); every link
# and every public docstring is checked (`mkdocs build --strict`, run by tests/test_docs.py).
# No plugin here needs the network (no social cards, no privacy plugin, no remote inventories).
site_name: lasalle
site_description: Model, simulate, verify and tune Lyapunov-, passivity- and backstepping-based nonlinear controllers
docs_dir: docs
site_dir: site
use_directory_urls: false  # site/index.html and its links work from the file system
strict: true
exclude_docs: |
  hooks/

theme:
  name: material
  features:
    - navigation.sections
    - navigation.indexes
    - content.code.copy
  font: false  # no Google Fonts: the site loads nothing from the internet

hooks:
  - docs/hooks/api.py

markdown_extensions:
  - admonition
  - attr_list
  - tables
  - toc:
      permalink: true
  - pymdownx.highlight
  - pymdownx.superfences
  - pymdownx.arithmatex:
      generic: true

plugins:
  - search
  - autorefs
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [src]
          options:
            extensions:
              - docs/hooks/griffe_declared.py:DeclaredSignatures
            docstring_style: numpy
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_submodules: false
            members_order: source
            merge_init_into_class: true
            separate_signature: true
            show_signature_annotations: false
            filters: ["!^_"]

validation:
  nav:
    omitted_files: info
    not_found: warn
  links:
    not_found: warn
    anchors: warn
    absolute_links: warn
    unrecognized_links: warn

nav:
  - Home: index.md
  - Your own system: systems.md
  - Plants:
      - plants/two_link.md
      - plants/scalar_arm.md
      - plants/rigid_body.md
  - Controllers:
      - controllers/passivity_arm.md
      - controllers/backstepping_scalar_arm.md
      - controllers/passivity_attitude.md
  - Using lasalle:
      - simulator.md
      - metrics.md
      - verify.md
      - sweep.md
      - cli.md
      - serve.md
      - hardening.md
  - The course report:
      - report.md
      - findings.md
      - report_errata.md
  - API reference:
      - api/index.md
      - api/lasalle.md
      - api/lasalle.declare.md
      - api/lasalle.verify.md
      - api/lasalle.sweep.md
      - api/lasalle.plots.md
      - api/lasalle.plots.sweep.md
      - api/lasalle.plots.region.md
      - api/lasalle.interop.md
      - api/lasalle.vmath.md
