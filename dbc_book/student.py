"""The student edition: copies of the chapter notebooks without their solutions (book
page "For instructors").

Solution cells carry the cell tag ``solution``. ``python -m dbc_book student-edition
notebooks _build/student`` writes every notebook of ``notebooks/`` into
``_build/student/`` with those cells and all outputs removed; the exercises stay. It
refuses a notebook where a cell that stays uses a name only a solution defines
(:func:`names_only_solutions_define`): the edition would stop there.
"""

from __future__ import annotations

import ast
import builtins
import json
import os
import tempfile
from pathlib import Path

SOLUTION_TAG = "solution"


def strip_solutions(notebook: dict) -> dict:
    """A copy of a notebook (as parsed JSON) without solution cells and without outputs
    (nor the stamp of the run that made them: :mod:`dbc_book.notebook_outputs`)."""
    cells = []
    for cell in notebook["cells"]:
        if _is_solution(cell):
            continue
        cell = dict(cell)
        if cell["cell_type"] == "code":
            cell["outputs"], cell["execution_count"] = [], None
        cells.append(cell)
    metadata = {k: v for k, v in notebook.get("metadata", {}).items() if k != "dbc_book"}
    return {**notebook, "metadata": metadata, "cells": cells}


def _is_solution(cell: dict) -> bool:
    return SOLUTION_TAG in cell.get("metadata", {}).get("tags", [])


def _names(source: str) -> tuple[set[str], set[str]]:
    """The names a cell's code binds and the names it reads (IPython's ``%`` and ``!``
    lines left out)."""
    code = "\n".join(line for line in source.splitlines()
                     if not line.lstrip().startswith(("%", "!")))
    bound, read = set(), set()
    for node in ast.walk(ast.parse(code)):
        if isinstance(node, ast.Name):
            (read if isinstance(node.ctx, ast.Load) else bound).add(node.id)
        elif isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            bound.add(node.name)
        elif isinstance(node, ast.alias):
            bound.add((node.asname or node.name).split(".")[0])
        elif isinstance(node, ast.arg):
            bound.add(node.arg)
        elif isinstance(node, ast.ExceptHandler) and node.name:
            bound.add(node.name)
    return bound, read


def names_only_solutions_define(notebook: dict) -> list[str]:
    """The names that a cell of the student edition reads and that, before it, only a
    solution cell binds, as ``"cell <k>: <name>"`` (``k`` counts the notebook's cells
    from 1); ``[]`` when the edition runs without its solutions."""
    ours, theirs, found = set(dir(builtins)), set(), []
    for k, cell in enumerate(notebook["cells"], 1):
        if cell["cell_type"] != "code":
            continue
        bound, read = _names("".join(cell["source"]))
        if _is_solution(cell):
            theirs |= bound
            continue
        found += [f"cell {k}: {name}" for name in sorted((read & theirs) - ours - bound)]
        ours |= bound
    return found


def write_student_edition(source: str | Path, dest: str | Path) -> list[Path]:
    """Write the student edition of every ``*.ipynb`` in ``source`` into ``dest``.

    Raises:
        FileNotFoundError: if ``source`` holds no notebook.
        ValueError: if a notebook has no solution cell (its exercises would be lost
            silently otherwise), a cell that stays needs a name only a solution defines,
            or ``dest`` is ``source``.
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
        needs = names_only_solutions_define(notebook)
        if needs:
            raise ValueError(f"{path.name}: without its solutions a cell reads a name only a "
                             f"solution cell defines ({', '.join(needs)}); define it in a "
                             "cell that stays")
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
