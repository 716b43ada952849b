"""Finished pieces of a long run, kept on disk, so that a stopped run resumes where it
stopped (book chapter "Introduction", section on stored results; ``python -m dbc_lite
reproduce``).

An experiment runs as independent pieces (a seed, a cell, a point and seed:
:func:`dbc_lite.experiments.base.run_pieces`, :mod:`dbc_lite.fanout`), and a piece run
alone gives the rows it gives in the whole run. :func:`dbc_lite.reproduction.reproduce`
keeps each finished piece of a ``book`` or ``paper`` run in
``<results>/.pieces/<experiment>-<budget>-<configuration hash>/``: its rows and its runs
(not its training losses, which only a smoke reference's provenance keeps), with the
commit and the hash of the library's code that made it. Run again, the same command
takes the pieces it finds there, runs only the others, and removes the folder once the
result is written; the result's provenance lists each piece it took with the commit that
made it (``resumed_pieces``). A piece is taken only into a run of its configuration (the
folder's name), and only after the run has checked that this code still makes the
experiment's smoke reference (:func:`dbc_lite.references.check_reference`), as every book
or paper run does first. Commit the folder of a run of hours to keep its finished seeds
across machines.

A study given more seeds keeps the seeds it has: where the stored result of a run is the
same configuration at other seeds (for an experiment of points, point by point: a point
given seeds of its own), :func:`dbc_lite.reproduction.reproduce` puts its pieces of the
seeds both share into the store first, for the experiments whose pieces are one seed each
(:attr:`dbc_lite.experiments.Experiment.rows_of_piece`).
"""

from __future__ import annotations

import contextlib
import contextvars
import hashlib
import json
import shutil
from pathlib import Path
from typing import Iterator

from dbc_lite.files import atomic_write
from dbc_lite.provenance import code_hash, git_commit

FOLDER = ".pieces"
_ACTIVE: contextvars.ContextVar["PieceStore | None"] = contextvars.ContextVar(
    "piece_store", default=None)


class PieceStore:
    """The finished pieces of one run: one JSON file per piece in ``folder``, with its
    training losses when ``traces`` (a smoke reference's provenance keeps them; at book and
    paper they would be most of a piece's file, 12 MB at the paper budget's MAZE)."""

    def __init__(self, folder: Path, traces: bool = True):
        self.folder, self.traces = Path(folder), traces
        self.code, self.commit = code_hash(), git_commit()
        self.taken: list[dict] = []  # the pieces taken from an earlier run, and their code

    def _path(self, piece) -> Path:
        return self.folder / f"{hashlib.sha256(repr(piece).encode()).hexdigest()[:16]}.json"

    def has(self, piece) -> bool:
        """Whether the store holds a file of the piece (without taking it)."""
        return self._path(piece).is_file()

    def get(self, piece) -> tuple[list, list, list] | None:
        """The piece's rows, runs and loss traces, if an earlier run kept them."""
        path = self._path(piece)
        if not path.is_file():
            return None
        kept = json.loads(path.read_text())
        if kept.get("piece") != repr(piece):
            return None  # another piece whose name hashes alike: run it
        self.taken.append({"piece": kept["piece"], "git_commit": kept["git_commit"],
                           "code": kept["code"]})
        # Each run names the commit that trained it, not the one that takes it.
        runs = [{**run, "git_commit": run.get("git_commit", kept["git_commit"])}
                for run in kept["runs"]]
        return kept["rows"], runs, [tuple(t) for t in kept["traces"]]

    def put(self, piece, rows: list, runs: list, traces: list,
            made_by: tuple[str | None, str | None] | None = None) -> None:
        """Keep a finished piece (written atomically: a stop never leaves half a file);
        ``made_by``: the commit and code hash that made it, where not this process (a
        piece taken from a stored result)."""
        self.folder.mkdir(parents=True, exist_ok=True)
        commit, code = made_by or (self.commit, self.code)
        text = json.dumps({"piece": repr(piece), "git_commit": commit,
                           "code": code, "rows": rows, "runs": runs,
                           "traces": traces if self.traces else []}, default=_plain)
        atomic_write(self._path(piece), lambda f: f.write(text.encode()))

    def count(self) -> int:
        return len(list(self.folder.glob("*.json"))) if self.folder.is_dir() else 0

    def clear(self) -> None:
        shutil.rmtree(self.folder, ignore_errors=True)


def _plain(x):
    """NumPy scalars as the Python numbers they hold (rows carry a few)."""
    if hasattr(x, "item"):
        return x.item()
    raise TypeError(f"cannot keep {type(x).__name__} in a piece file")


def store_for(directory: Path, name: str, budget_name: str, config_hash: str) -> PieceStore:
    """The piece store of a run of ``name`` at ``budget_name`` into ``directory``; its
    pieces keep their training losses only at the smoke budget, whose provenance records
    them (:func:`dbc_lite.results.run`)."""
    return PieceStore(Path(directory) / FOLDER / f"{name}-{budget_name}-{config_hash}",
                      traces=budget_name == "smoke")


@contextlib.contextmanager
def keeping(store: PieceStore | None) -> Iterator[PieceStore | None]:
    """Inside the block, runs keep their finished pieces in ``store`` and take those it
    holds (``None``: nothing is kept)."""
    token = _ACTIVE.set(store)
    try:
        yield store
    finally:
        _ACTIVE.reset(token)


def current() -> PieceStore | None:
    """The store of the run in progress, or ``None``."""
    return _ACTIVE.get()
