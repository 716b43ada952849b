# dbc-lite: `make book` builds the rendered book, `make test` runs every test.
# Both create the virtual environment .venv when it is missing.

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
# Tests and CI read the authors' datasets from a local copy when there is one;
# elsewhere the library downloads them (and checks their sha256).
export DBC_LITE_DATA_DIR ?= $(abspath $(wildcard ../shared/datasets/official-dbc))
# A local MathJax (npm package), so that the book renders math without internet.
export DBC_LITE_MATHJAX ?= $(abspath _build/vendor/node_modules/mathjax/es5)

.PHONY: book test venv mathjax browser-deps student refresh-notebooks clean

venv: $(STAMP)

# torch is pinned first: torch==2.13.0 is a CPU wheel, while an unpinned torch would pull
# a CUDA build of several GB.
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q torch==2.13.0
	$(BIN)/python -m pip install -q -e ".[book,test]"
	touch $(STAMP)

mathjax:
	@[ -f $(DBC_LITE_MATHJAX)/tex-mml-chtml.js ] || { command -v npm >/dev/null && \
	  npm install --prefix _build/vendor mathjax@3 --no-audit --no-fund --silent; } || \
	  echo "(no npm: the book will load MathJax from its CDN)"

# Headless Chromium for the browser check of the rendered book (Debian packages).
browser-deps: mathjax
	@if ! command -v chromium >/dev/null || ! command -v chromedriver >/dev/null; then \
	  if [ "$$(id -u)" = 0 ] && command -v apt-get >/dev/null; then \
	    apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq \
	      chromium chromium-driver >/dev/null; \
	  else echo "(chromium/chromedriver missing: the browser check will be skipped," \
	    "and fail when CI is set; install Debian's chromium and chromium-driver)"; fi; \
	fi

# The book renders the notebooks' committed outputs, made at the default settings by
# `refresh-notebooks` (below), so that a page shows what a student's run of the chapter
# shows; the build itself executes nothing.
book: $(STAMP) mathjax
	@mkdir -p _build && date +%s > _build/.book-start
	$(BIN)/jupyter-book build . --warningiserror --keep-going
	@echo "The book is in _build/html/index.html (the notebooks' committed outputs," \
	  "built in $$(( $$(date +%s) - $$(cat _build/.book-start) )) s)."

# Re-execute every chapter at the default settings (one torch thread each, two at a time)
# and write its outputs back: after a change of a chapter's cells, of the code or of the
# stored results (tests/test_notebook_outputs.py names the stale ones).
refresh-notebooks: $(STAMP)
	$(BIN)/python -m dbc_book refresh-notebooks --jobs 2

# The student edition: the notebooks without their solution cells.
student: $(STAMP)
	$(BIN)/python -m dbc_book student-edition notebooks _build/student

# The notebooks run once, under nbmake at the smoke budget, two at a time (one torch
# thread each), in a staged copy of the book (_stage/book; nbmake skips any path under a
# _build folder); their quick-check outputs are not kept, so the staged book renders the
# committed outputs, as `make book` does. The student edition is written beside them
# and checked, not run: `student-edition` refuses a notebook whose remaining cells need a
# name only a solution defines. Then the unit tests run on both cores. Each phase runs on
# a simulated other kind of CPU, so that the smoke reference checks compare as they do on
# a reader's machine, by the training losses where rounding moved the rows (README,
# "Reproducing a result"): the notebooks on ATen's portable kernels, the unit tests on
# MKL's reproducible-mode kernels (MKL_CBWR=AUTO: other bits at this CPU's speed, where
# MKL_CBWR=COMPATIBLE took twice as long);
# tests/test_book.py builds the staged book with warnings as errors,
# and tests/test_browser.py opens every page of it in headless Chromium.
test: $(STAMP) browser-deps
	$(BIN)/python tests/stage_book.py _stage/book
	$(BIN)/python -m dbc_book student-edition notebooks _stage/book/student
	@date +%s > _stage/.t0
	ATEN_CPU_CAPABILITY=$${ATEN_CPU_CAPABILITY:-default} DBC_LITE_BUDGET=smoke OMP_NUM_THREADS=1 \
		$(BIN)/python -m pytest -p no:cacheprovider -n 2 --nbmake --nbmake-timeout=900 \
		--durations=0 _stage/book/notebooks
	@date +%s > _stage/.t1
	MKL_CBWR=$${MKL_CBWR:-AUTO} DBC_LITE_BUDGET=smoke OMP_NUM_THREADS=1 \
		$(BIN)/python -m pytest -p no:cacheprovider -n 2 --dist loadgroup --durations=15 tests
	@echo "notebooks $$(( $$(cat _stage/.t1) - $$(cat _stage/.t0) )) s, unit tests" \
	  "$$(( $$(date +%s) - $$(cat _stage/.t1) )) s"

clean:
	rm -rf _build _stage
