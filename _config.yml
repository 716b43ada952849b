# Jupyter Book 1.x configuration (Sphinx + MyST-NB). Builds offline.
title: "dbc-lite: Diffusion Model-Augmented Behavioral Cloning, reproduced"
author: the dbc-lite authors
copyright: "2026"
logo: ""
only_build_toc_files: true
exclude_patterns: [".venv", "_build", "_stage", "tests", "results", "README.md", "**.ipynb_checkpoints"]

execute:
  # `make book` executes every notebook at $DBC_LITE_BUDGET; `make test` executes them
  # once with nbmake and builds from those outputs with execution off.
  execute_notebooks: force
  timeout: 1800
  allow_errors: false
  stderr_output: remove  # progress bars (tqdm writes to stderr)

parse:
  myst_enable_extensions:
    - dollarmath
    - amsmath
    - colon_fence
    - deflist

bibtex_bibfiles:
  - book/references.bib

# The repository link (book/run_it_yourself.md): set url to your copy and
# html.use_repository_button to true; launch buttons (Binder, Colab) then appear on the
# chapters (book/_ext/launch_buttons.py leaves them out while the url is empty).
repository:
  url: ""
  path_to_book: ""
  branch: main

launch_buttons:
  binderhub_url: "https://mybinder.org"
  colab_url: "https://colab.research.google.com"

html:
  use_issues_button: false
  use_repository_button: false
  use_download_button: true

latex:
  latex_documents:
    targetname: book.tex

sphinx:
  local_extensions:
    local_mathjax: book/_ext
    stored_tables: book/_ext
    figure_outputs: book/_ext
    launch_buttons: book/_ext
  config:
    bibtex_reference_style: author_year
    suppress_warnings: ["mystnb.unknown_mime_type"]
    # One output box per stream: a run's progress lines render as one block.
    nb_merge_streams: true
    html_show_copyright: false
