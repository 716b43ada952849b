"""The chapters' committed outputs: made by running each notebook at the default settings,
and checked for staleness (the README, "Building the book").

The book renders the notebooks as they are committed (``_config.yml``: execution off), so
a page shows what a student's run of the chapter printed and drew, at the settings a
student gets without setting anything, and its live training runs with them.
``python -m dbc_book refresh-notebooks`` re-executes notebooks one torch thread each and
writes their outputs back, with a stamp in the notebook's metadata: a hash of its code
cells, of the code (:func:`dbc_book.provenance.code_hash`) and of the stored results the
chapters read, and the run's wall time and machine. :func:`staleness` compares a notebook
with its stamp; ``tests/test_notebook_outputs.py`` fails on any difference and names the
command that refreshes it.

Each notebook has a text twin, ``notebooks/text/<name>.py`` (jupytext's percent format,
without outputs), so that a change to a chapter's cells reads as a diff. The refresh writes
it; :func:`staleness` also checks that its cells are the notebook's.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import os
import re
import time
import uuid
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import nbformat

from dbc_book.provenance import REPO_ROOT, code_hash, machine
from dbc_lite.files import atomic_write

NOTEBOOKS = REPO_ROOT / "notebooks"
TEXT_FORMAT = "py:percent"
# The pairing jupytext reads (`jupytext --sync`, or Jupyter with jupytext): the notebook and
# its twin in the folder text/ beside it.
PAIRING = "ipynb,text//py:percent"
STAMP_KEY = "dbc_book"
REFRESH_COMMAND = "python -m dbc_book refresh-notebooks"
# What a notebook's stored tables and figures read at the default settings: the stored
# results of the book and paper budgets (the smoke references are read only by the quick
# check, which the committed outputs never show).
_RESULT_PATTERNS = ("*-book.csv", "*-book.json", "*-paper.csv", "*-paper.json")
# A progress bar redraws its line with carriage returns; only its last state is kept.
_REDRAWN = re.compile(r"^.*\r(?=[^\r\n])", re.MULTILINE)


def text_path(notebook: Path) -> Path:
    """The notebook's text twin, ``notebooks/text/<name>.py``."""
    notebook = Path(notebook)
    return notebook.parent / "text" / (notebook.stem + ".py")


def results_hash(results: Path | None = None) -> str:
    """First 16 hex digits of the sha256 of the stored results the chapters read."""
    results = Path(results or REPO_ROOT / "results")
    h = hashlib.sha256()
    paths = sorted({p for pattern in _RESULT_PATTERNS for p in results.glob(pattern)})
    for path in paths:
        h.update(str(path.relative_to(results)).encode() + b"\0" + path.read_bytes() + b"\0")
    return h.hexdigest()[:16]


def cells_hash(nb: nbformat.NotebookNode) -> str:
    """First 16 hex digits of the sha256 of the code cells' sources, in order."""
    h = hashlib.sha256()
    for cell in nb.cells:
        if cell.cell_type == "code":
            h.update(cell.source.encode() + b"\0")
    return h.hexdigest()[:16]


def fingerprint(nb: nbformat.NotebookNode) -> dict:
    """What the outputs were made from: the code cells, the code, the stored results."""
    return {"cells": cells_hash(nb), "code": code_hash(), "results": results_hash()}


_WHAT = {"cells": "its code cells changed", "code": "the code (dbc_lite, dbc_book) changed",
         "results": "the stored results changed"}


def staleness(notebook: Path) -> str | None:
    """Why the committed outputs of ``notebook`` are not those of its cells at today's code
    and stored results, or ``None`` when they are."""
    import jupytext

    notebook = Path(notebook)
    nb = nbformat.read(notebook, as_version=4)
    stamp = nb.metadata.get(STAMP_KEY, {}).get("executed")
    if not stamp:
        return "it was never executed by the refresh"
    now = fingerprint(nb)
    changed = [_WHAT[k] for k in now if stamp.get(k) != now[k]]
    if changed:
        return " and ".join(changed)
    twin = text_path(notebook)
    if not twin.exists():
        return f"its text twin {twin.relative_to(notebook.parent.parent)} is missing"
    # jupytext drops a cell's trailing newlines; nothing else of a source may differ
    twin_cells = [c.source.rstrip("\n") for c in jupytext.read(twin).cells]
    if twin_cells != [c.source.rstrip("\n") for c in nb.cells]:
        return f"its text twin {twin.name} has other cells"
    return None


def _clean_streams(nb: nbformat.NotebookNode) -> None:
    """One output per run of a stream (the kernel sends a progress bar's every redraw as
    a message of its own), keeping only a bar's last state."""
    for cell in nb.cells:
        merged = []
        for out in cell.get("outputs", []):
            last = merged[-1] if merged else None
            if (out.get("output_type") == "stream" and last is not None
                    and last.get("output_type") == "stream" and last["name"] == out["name"]):
                last["text"] += out["text"]
            else:
                merged.append(out)
        for out in merged:
            if out.get("output_type") == "stream":
                out["text"] = _REDRAWN.sub("", out["text"])
        if "outputs" in cell:
            cell["outputs"] = merged


def refresh(notebook: Path, timeout: int = 1800) -> float:
    """Execute ``notebook`` at the default settings, write its outputs and stamp back (and
    its text twin), and return the wall seconds. The file is replaced only after a run
    without errors: a failing cell leaves the committed notebook as it was."""
    from nbclient import NotebookClient

    from dbc_book.budget import get_budget

    notebook = Path(notebook).resolve()
    nb = nbformat.read(notebook, as_version=4)
    for cell in nb.cells:  # nbformat 4.5 gives every cell an id; a new cell may lack one
        cell.setdefault("id", uuid.uuid4().hex[:8])
        cell.metadata.pop("execution", None)  # timings of an older run: noise in a diff
    t0 = time.perf_counter()
    NotebookClient(nb, timeout=timeout, kernel_name="python3", record_timing=False,
                   resources={"metadata": {"path": str(notebook.parent)}}).execute()
    seconds = round(time.perf_counter() - t0, 1)
    _clean_streams(nb)
    nb.metadata["jupytext"] = {"formats": PAIRING}
    nb.metadata[STAMP_KEY] = {"executed": {
        **fingerprint(nb), "budget": get_budget().name, "seconds": seconds,
        "date": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
        "machine": machine()["name"]}}
    atomic_write(notebook, (nbformat.writes(nb) + "\n").encode())
    write_twin(notebook)
    return seconds


def write_twin(notebook: Path) -> Path:
    """Write the notebook's text twin again (after an edit of its Markdown alone, which
    leaves its outputs current); returns the twin's path."""
    import jupytext

    nb = nbformat.read(notebook, as_version=4)
    twin = text_path(notebook)
    twin.parent.mkdir(parents=True, exist_ok=True)
    return atomic_write(twin, jupytext.writes(nb, fmt=TEXT_FORMAT).encode())


def default_settings_env() -> None:
    """This process's environment as a student's: no budget set, one torch thread (the
    kernels inherit it)."""
    from dbc_lite.device import BUDGET_ENV_VAR

    os.environ.pop(BUDGET_ENV_VAR, None)
    os.environ["OMP_NUM_THREADS"] = "1"
    os.environ["MKL_NUM_THREADS"] = "1"
    import torch

    torch.set_num_threads(1)  # so that the stamp's machine says what the kernels ran with


def refresh_many(notebooks: list[Path], jobs: int = 1) -> dict[str, float]:
    """:func:`refresh` each notebook, ``jobs`` at a time; their wall seconds by name."""
    missing = [str(p) for p in notebooks if not Path(p).is_file()]
    if missing:  # before any run
        raise ValueError(f"no such notebook: {', '.join(missing)}")
    default_settings_env()
    with ProcessPoolExecutor(max_workers=jobs) as pool:  # one kernel and client each
        seconds = list(pool.map(refresh, notebooks))
    return {Path(p).name: s for p, s in zip(notebooks, seconds)}


# A cell that trains a model: what the chapter-times table counts (the calls of dbc_lite
# that fit a network, and the experiments' wrappers of them).
TRAINS = re.compile(r"train_policy\(|\.fit\(|fit_guide\(|train_policies_batched\(|"
                    r"fit_maze_guide\(|train_diffusion_policy\(|train_ibc\(")
_HIDDEN = {"hide-cell", "remove-cell"}


def training_cells(nb: nbformat.NotebookNode) -> tuple[int, int]:
    """(visible, in solutions) code cells that train a model; comments do not count."""
    visible = solutions = 0
    for cell in nb.cells:
        if cell.cell_type != "code" or not TRAINS.search(re.sub(r"#.*", "", cell.source)):
            continue
        tags = set(cell.metadata.get("tags", []))
        if "solution" in tags:
            solutions += 1
        elif not tags & _HIDDEN:
            visible += 1
    return visible, solutions


def chapter_times_markdown(folder: Path = NOTEBOOKS) -> str:
    """The instructors' table: per chapter, what it trains, its training cells and its
    minutes at the default settings on one core, as its committed run measured them."""
    rows = ["| chapter | what it trains | training cells (visible + in solutions) | "
            "minutes, one core |", "|---|---|---|---|"]
    for path in sorted(Path(folder).glob("*.ipynb")):
        nb = nbformat.read(path, as_version=4)
        stamp = nb.metadata.get(STAMP_KEY, {}).get("executed", {})
        trains = nb.metadata.get("dbc_lite", {}).get("trains", "nothing: it reads stored "
                                                              "results")
        visible, solutions = training_cells(nb)
        minutes = f"{stamp['seconds'] / 60:.1f}" if "seconds" in stamp else "not run"
        rows.append(f"| {{doc}}`{path.stem[:2].lstrip('0')} <../notebooks/{path.stem}>` | "
                    f"{trains} | {visible} + {solutions} | {minutes} |")
    return "\n".join(rows)
