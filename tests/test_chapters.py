"""Every chapter notebook follows the book's conventions (DESIGN; issue "A book people can
teach from"): committed without outputs, opens with what the reader will learn and the run
time per budget, links to the notation page, ends with a summary and exercises whose
worked solutions are tagged, and is listed in the table of contents."""

import json
import re
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))


def _text(cell) -> str:
    return "".join(cell["source"])


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_chapter_conventions(path):
    cells = json.loads(path.read_text())["cells"]
    ids = [cell.get("id") for cell in cells]
    # nbformat 4.5 requires an id on every cell (a missing one is a warning now, an error
    # in later nbformat versions)
    assert None not in ids and len(set(ids)) == len(ids), \
        f"{path.name}: a cell id is missing or repeated"
    for cell in cells:
        if cell["cell_type"] == "code":
            assert not cell["outputs"] and cell["execution_count"] is None, \
                f"{path.name} was committed with outputs"
    first = _text(cells[0])
    assert first.startswith("# "), "the first cell is the chapter title"
    assert "What you will learn" in first and "Run time" in first
    assert "smoke" in first and "book" in first, "run time at each budget"
    everything = "\n".join(_text(c) for c in cells)
    assert "{ref}`notation`" in everything, "link to the notation page"
    assert "## Summary" in everything and "## Exercises" in everything
    exercise_cell = next(_text(c) for c in cells if "## Exercises" in _text(c))
    n_exercises = len(re.findall(r"^\d+\. ", exercise_cell.split("## Exercises", 1)[1], re.M))
    solutions = [c for c in cells if "solution" in c["metadata"].get("tags", [])]
    assert 2 <= n_exercises <= 4, f"{n_exercises} exercises"
    assert len([c for c in solutions if c["cell_type"] == "markdown"]) >= n_exercises, \
        "each exercise has a worked solution"
    for cell in solutions:
        if cell["cell_type"] == "code":
            assert "hide-cell" in cell["metadata"]["tags"], "code solutions are hidden"
        else:
            assert ":::{dropdown}" in _text(cell), "markdown solutions are hidden dropdowns"


def test_every_notebook_is_in_the_table_of_contents():
    toc = yaml.safe_load((ROOT / "_toc.yml").read_text())
    files = {ch["file"] for part in toc["parts"] for ch in part["chapters"]}
    for path in NOTEBOOKS:
        assert f"notebooks/{path.stem}" in files, f"{path.name} is not in _toc.yml"
