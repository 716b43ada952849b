"""The book builds with warnings treated as errors (Jupyter Book 1.x).

Under ``make test`` the staged notebooks in _stage/book were executed by nbmake just
before this runs, so the build renders their outputs. Run alone, it stages a fresh copy
and builds it without outputs.
"""

import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from stage_book import ROOT, build_once  # noqa: E402

STAGE = ROOT / "_stage" / "book"


@pytest.mark.slow
@pytest.mark.xdist_group("book")  # test_browser reads this build, in the same worker
def test_book_builds_without_warnings():
    proc = build_once(STAGE)
    assert proc.returncode == 0, proc.stdout[-4000:] + proc.stderr[-4000:]
    html = STAGE / "_build" / "html"
    for page in ["book/intro.html", "book/claims.html", "notebooks/01_bc_maze.html",
                 "notebooks/03_dbc.html",
                 "book/references.html"]:
        assert (html / page).exists(), f"{page} missing from the built book"
    # Notebook pages offer their .ipynb for download.
    assert list((html / "_sources" / "notebooks").glob("*.ipynb"))
