# dbc-lite: `make book` builds the rendered book, `make test` runs every test.
# Both create the virtual environment .venv when it is missing.

PYTHON ?= python3
VENV   := .venv
BIN    := $(VENV)/bin
STAMP  := $(VENV)/.installed
# Budget at which `make book` executes the notebooks: smoke (minutes), book, or paper.
BUDGET ?= smoke
# Tests and CI read the authors' datasets from a local copy when there is one;
# elsewhere the library downloads them (and checks their sha256).
export DBC_LITE_DATA_DIR ?= $(abspath $(wildcard ../shared/datasets/official-dbc))
export MPLBACKEND := Agg

.PHONY: book test venv clean student

venv: $(STAMP)

# torch is pinned first: torch==2.13.0 is a CPU wheel, while an unpinned torch would pull
# a CUDA build of several GB.
$(STAMP): pyproject.toml
	$(PYTHON) -m venv $(VENV)
	$(BIN)/python -m pip install -q --upgrade pip
	$(BIN)/python -m pip install -q torch==2.13.0
	$(BIN)/python -m pip install -q -e ".[book,test]"
	touch $(STAMP)

book: $(STAMP)
	DBC_LITE_BUDGET=$(BUDGET) $(BIN)/jupyter-book build . --warningiserror --keep-going
	@echo "The book is in _build/html/index.html (notebooks executed at budget $(BUDGET))."

# The notebooks run once, under nbmake at the smoke budget, in a staged copy of the book
# (_build/test) that keeps their outputs; tests/test_book.py then builds that copy with
# execution off and warnings as errors.
test: $(STAMP)
	$(BIN)/python tests/stage_book.py _build/test
	DBC_LITE_BUDGET=smoke $(BIN)/python -m pytest -p no:cacheprovider \
		--nbmake --nbmake-timeout=900 --overwrite _build/test/notebooks tests

clean:
	rm -rf _build
