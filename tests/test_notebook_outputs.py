"""The committed outputs of the chapters are those of their cells at today's code and
stored results (:mod:`dbc_book.notebook_outputs`): the book renders them as committed, so
an output left from older cells or older code would be shown to the reader as current."""

from __future__ import annotations

import shutil
from pathlib import Path

import nbformat
import pytest

from dbc_book import notebook_outputs

NOTEBOOKS = sorted(notebook_outputs.NOTEBOOKS.glob("*.ipynb"))


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_committed_outputs_are_current(path):
    why = notebook_outputs.staleness(path)
    if why and "twin" in why:  # the outputs are current; the text twin is not
        fix = (f"{notebook_outputs.REFRESH_COMMAND} --twins-only notebooks/{path.name} (or, "
               f"after an edit of the twin, jupytext --sync notebooks/{path.name})")
    else:
        fix = f"{notebook_outputs.REFRESH_COMMAND} notebooks/{path.name}"
    assert why is None, f"{path.name}: its outputs are stale ({why}); run {fix}"


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_committed_outputs_were_made_at_the_default_settings(path):
    """No quick-check number reaches the page: the refresh runs with no budget set."""
    stamp = nbformat.read(path, as_version=4).metadata[notebook_outputs.STAMP_KEY]["executed"]
    assert stamp["budget"] == "book", f"{path.name}: executed at budget {stamp['budget']}"


def _stamped_copy(tmp_path: Path) -> Path:
    """A notebook of one code cell, stamped as the refresh stamps it, with its twin."""
    import jupytext

    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_markdown_cell("# t"), nbformat.v4.new_code_cell("x = 1")]
    nb.metadata[notebook_outputs.STAMP_KEY] = {"executed": notebook_outputs.fingerprint(nb)}
    tmp_path.mkdir(exist_ok=True)
    path = tmp_path / "nb.ipynb"
    nbformat.write(nb, str(path))
    twin = notebook_outputs.text_path(path)
    twin.parent.mkdir()
    twin.write_text(jupytext.writes(nb, fmt=notebook_outputs.TEXT_FORMAT))
    return path


def test_a_changed_cell_or_twin_makes_the_outputs_stale(tmp_path):
    path = _stamped_copy(tmp_path)
    assert notebook_outputs.staleness(path) is None
    nb = nbformat.read(path, as_version=4)
    nb.cells[1].source = "x = 2"
    nbformat.write(nb, str(path))
    assert notebook_outputs.staleness(path) == "its code cells changed"
    path = _stamped_copy(tmp_path / "again")  # the twin alone edited
    twin = notebook_outputs.text_path(path)
    twin.write_text(twin.read_text().replace("x = 1", "x = 3"))
    assert "text twin" in notebook_outputs.staleness(path)


def test_changed_results_make_the_outputs_stale(tmp_path):
    results = tmp_path / "results"
    results.mkdir()
    shutil.copy(notebook_outputs.REPO_ROOT / "results" / "maze-book.csv", results)
    before = notebook_outputs.results_hash(results)
    (results / "maze-smoke.csv").write_text("experiment\n")  # the quick check's: not read
    assert notebook_outputs.results_hash(results) == before
    (results / "maze-book.csv").write_text("experiment\n")
    assert notebook_outputs.results_hash(results) != before


def test_a_progress_bar_keeps_its_last_state():
    nb = nbformat.v4.new_notebook()
    nb.cells = [nbformat.v4.new_code_cell("")]
    nb.cells[0].outputs = [nbformat.v4.new_output("stream", name="stderr", text=t) for t in
                           ("policy:  0%| 0/9", "\rpolicy: 50%| 4/9", "\rpolicy: 100%| 9/9",
                            "\n", "guide: 100%| 9/9\n")]
    notebook_outputs._clean_streams(nb)
    assert [o.text for o in nb.cells[0].outputs] == ["policy: 100%| 9/9\nguide: 100%| 9/9\n"]
