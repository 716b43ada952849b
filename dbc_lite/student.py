"""The student edition: copies of the chapter notebooks without their solutions (book
page "For instructors").

Solution cells carry the cell tag ``solution``. ``python -m dbc_lite student-edition
notebooks _build/student`` writes every notebook of ``notebooks/`` into
``_build/student/`` with those cells and all outputs removed; the exercises stay.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path

SOLUTION_TAG = "solution"


def strip_solutions(notebook: dict) -> dict:
    """A copy of a notebook (as parsed JSON) without solution cells and without outputs."""
    cells = []
    for cell in notebook["cells"]:
        if SOLUTION_TAG in cell.get("metadata", {}).get("tags", []):
            continue
        cell = dict(cell)
        if cell["cell_type"] == "code":
            cell["outputs"], cell["execution_count"] = [], None
        cells.append(cell)
    return {**notebook, "cells": cells}


def write_student_edition(source: str | Path, dest: str | Path) -> list[Path]:
    """Write the student edition of every ``*.ipynb`` in ``source`` into ``dest``.

    Raises:
        FileNotFoundError: if ``source`` holds no notebook.
        ValueError: if a notebook has no solution cell (its exercises would be lost
            silently otherwise) or ``dest`` is ``source``.
    """
    source, dest = Path(source), Path(dest)
    notebooks = sorted(source.glob("*.ipynb"))
    if not notebooks:
        raise FileNotFoundError(f"no notebooks in {source}")
    if dest.resolve() == source.resolve():
        raise ValueError("the student edition must not overwrite the teacher's notebooks")
    editions = []
    for path in notebooks:
        notebook = json.loads(path.read_text())
        student = strip_solutions(notebook)
        if len(student["cells"]) == len(notebook["cells"]):
            raise ValueError(f"{path.name} has no cell tagged {SOLUTION_TAG!r}")
        editions.append((path.name, student))
    dest.mkdir(parents=True, exist_ok=True)
    written = []
    for name, student in editions:
        target = dest / name
        with tempfile.NamedTemporaryFile("w", dir=dest, delete=False, suffix=".tmp") as f:
            json.dump(student, f, indent=1, ensure_ascii=False)
            f.write("\n")
        os.replace(f.name, target)
        written.append(target)
    return written
