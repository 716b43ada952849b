"""The student edition drops exactly the solution cells and all outputs."""

import json
from pathlib import Path

import pytest

from dbc_book.student import (SOLUTION_TAG, names_only_solutions_define, strip_solutions,
                              write_student_edition)

NOTEBOOKS = Path(__file__).resolve().parent.parent / "notebooks"


def _cell(kind, source, tags=()):
    cell = {"cell_type": kind, "source": source, "metadata": {"tags": list(tags)}}
    if kind == "code":
        cell.update(outputs=[{"output_type": "stream", "text": "x"}], execution_count=3)
    return cell


def test_strip_solutions_removes_tagged_cells_and_outputs():
    nb = {"cells": [_cell("markdown", "# Exercise"), _cell("code", "answer()", [SOLUTION_TAG]),
                    _cell("markdown", "Solution", [SOLUTION_TAG, "x"]), _cell("code", "keep()")],
          "metadata": {}, "nbformat": 4, "nbformat_minor": 5}
    out = strip_solutions(nb)
    assert [c["source"] for c in out["cells"]] == ["# Exercise", "keep()"]
    assert out["cells"][1]["outputs"] == [] and out["cells"][1]["execution_count"] is None
    assert len(nb["cells"]) == 4  # the teacher's notebook is untouched


def test_every_chapter_has_solutions_and_the_edition_has_none(tmp_path):
    written = write_student_edition(NOTEBOOKS, tmp_path)
    assert {p.name for p in written} == {p.name for p in NOTEBOOKS.glob("*.ipynb")}
    for path in written:
        cells = json.loads(path.read_text())["cells"]
        assert not any(SOLUTION_TAG in c["metadata"].get("tags", []) for c in cells)
        assert any("## Exercises" in "".join(c["source"]) for c in cells), path.name


def test_bad_input(tmp_path):
    with pytest.raises(FileNotFoundError, match="no notebooks"):
        write_student_edition(tmp_path, tmp_path / "out")
    with pytest.raises(ValueError, match="must not overwrite"):
        write_student_edition(NOTEBOOKS, NOTEBOOKS)
    (tmp_path / "plain.ipynb").write_text(json.dumps(
        {"cells": [_cell("markdown", "no exercises")], "metadata": {}, "nbformat": 4,
         "nbformat_minor": 5}))
    with pytest.raises(ValueError, match="no cell tagged"):
        write_student_edition(tmp_path, tmp_path / "out")
    assert not (tmp_path / "out").exists()  # nothing half-written


def test_a_cell_that_needs_what_only_a_solution_defines_is_refused(tmp_path):
    """The student edition is not executed: what would stop it, a cell that reads a name
    only a removed solution cell bound, is found in the code instead."""
    nb = {"cells": [_cell("code", "import numpy as np\nx = np.ones(2)"),
                    _cell("code", "answer = x.sum()\ndef helper(): pass", [SOLUTION_TAG]),
                    _cell("code", "print(answer, x)"),
                    _cell("code", "%matplotlib inline\nhelper()"),
                    _cell("code", "for k in range(2):\n    print(k, [y for y in x])")],
          "metadata": {}, "nbformat": 4, "nbformat_minor": 5}
    assert names_only_solutions_define(nb) == ["cell 3: answer", "cell 4: helper"]
    (tmp_path / "nb.ipynb").write_text(json.dumps(nb))
    with pytest.raises(ValueError, match=r"nb.ipynb: .*\(cell 3: answer, cell 4: helper\)"):
        write_student_edition(tmp_path, tmp_path / "out")
    assert not (tmp_path / "out").exists()  # nothing half-written
    nb["cells"].insert(0, _cell("code", "answer = 0\nfrom x import helper"))  # now it stays
    assert names_only_solutions_define(nb) == []


def test_every_chapters_student_edition_runs_without_its_solutions():
    for path in sorted(NOTEBOOKS.glob("*.ipynb")):
        assert names_only_solutions_define(json.loads(path.read_text())) == [], path.name
