# Jupyter Book 1.x configuration. Build with: jupyter-book build . -W -n --keep-going
title: "Learning from Diverse Experts"
author: The moirl_lite authors
copyright: "2026"
logo: ""
only_build_toc_files: true
exclude_patterns: [".venv/*", ".pytest_cache/*", "**/.pytest_cache/*", "_build/*", "**/.ipynb_checkpoints/*", "tests/*", "benchmarks/*", "results/*", "data/*", "README.md"]

execute:
  # Every notebook runs at build time, so the book shows what this code computes today.
  execute_notebooks: force
  timeout: 1800
  allow_errors: false
  stderr_output: remove-warn

parse:
  myst_enable_extensions:
    - amsmath
    - dollarmath
    - colon_fence
    - deflist

sphinx:
  extra_extensions:
    - sphinx-mathjax-offline  # copies MathJax 3 into _build/html/_static: no CDN, equations render offline
  config:
    html_show_copyright: false
    suppress_warnings: ["mystnb.unknown_mime_type"]
    nb_merge_streams: true
    nb_render_markdown_format: gfm  # tables in cells' Markdown output (the default, commonmark, has none)
    html_theme_options:
      use_download_button: true
      use_repository_button: false
      show_toc_level: 2

html:
  use_issues_button: false
  use_repository_button: false

launch_buttons:
  notebook_interface: jupyterlab
