# `make docs` builds this into site/ with --strict: a warning (a broken link, a page missing from the nav, a
# docstring mkdocstrings cannot parse) fails the build.
site_name: naraehon_fit
site_description: Differentiable inverse rendering of mineral-pigment paint layers (iwa-enogu) in JAX
docs_dir: docs
site_dir: site
strict: true
theme:
  name: mkdocs
  navigation_depth: 3
nav:
  - Home: index.md
  - The model: model.md
  - User guide: user-guide.md
  - Whole pages: pages.md
  - Architecture: architecture.md
  - API reference:
      - naraehon_fit: reference/naraehon_fit.md
      - naraehon_fit.optics: reference/optics.md
      - naraehon_fit.physics: reference/physics.md
      - naraehon_fit.physics.grains: reference/grains.md
      - naraehon_fit.physics.transport: reference/transport.md
      - naraehon_fit.library: reference/library.md
      - naraehon_fit.page: reference/page.md
markdown_extensions:
  - tables
  - admonition
  - toc:
      permalink: true
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: google
            docstring_options:
              # The Returns sections are prose ("rho_dt, dimensionless, ..."), not "name (type): text".
              returns_named_value: false
            show_source: false
            show_root_heading: true
            show_root_full_path: true
            show_signature_annotations: true
            separate_signature: true
            members_order: source
            heading_level: 2
            filters: ["!^_"]
