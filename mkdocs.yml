# The documentation site: `mkdocs build --strict` (pip install -e ".[docs]"); tests/test_docs_site.py builds
# it in CI with warnings as errors. The pages are docs/*.md plus README.md and the RESULTS files, which
# docs/site_hooks.py adds and whose repository links it turns into site links.
site_name: warp_sph
site_description: GPU-first smoothed particle hydrodynamics for compressible gas dynamics on NVIDIA Warp
docs_dir: docs
site_dir: site
use_directory_urls: false
theme:
  name: mkdocs
exclude_docs: |
  *.py
hooks:
  - docs/site_hooks.py
nav:
  - Home: index.md
  - README: readme.md
  - User guide: user-guide.md
  - Config reference: config_reference.md
  - Physics: physics.md
  - Validation: validation.md
  - Performance: performance.md
  - Parallel runs: parallel.md
  - Python API: api.md
  - Developing: developing.md
  - References: references.md
  - Results:
      - Validation results: results/validation.md
      - Benchmark results: results/benchmarks.md
markdown_extensions:
  - toc:
      permalink: true
  - tables
  - fenced_code
plugins:
  - search
  - mkdocstrings:
      default_handler: python
      handlers:
        python:
          paths: [.]
          options:
            docstring_style: null
            show_source: false
            show_root_heading: true
            show_root_full_path: false
            members_order: source
            filters: ["!^_"]
            heading_level: 2
validation:
  omitted_files: warn
  absolute_links: warn
  unrecognized_links: warn
  anchors: warn
