# Jupyter Book 1.x configuration (Sphinx + MyST-NB). Builds offline.
title: "dbc-lite: Diffusion Model-Augmented Behavioral Cloning, reproduced"
author: the dbc-lite authors
copyright: "2026"
logo: ""
only_build_toc_files: true
exclude_patterns: [".venv", "_build", "_stage", "tests", "results", "README.md", "**.ipynb_checkpoints"]

execute:
  # The book renders the notebooks' committed outputs: those of a run of every chapter at
  # the default settings (`python -m dbc_book refresh-notebooks`, which stamps them;
  # tests/test_notebook_outputs.py fails on stale ones). `make test` executes copies at
  # the quick check with nbmake, and never shows them.
  execute_notebooks: "off"
  allow_errors: false
  stderr_output: show  # the training cells' progress bars and losses (tqdm writes to stderr)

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
