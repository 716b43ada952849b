"""What every experiment shares (book chapter "Introduction", section on stored results):
the base of its configuration, the one recorder of its rows and runs, in the columns of
the results store, ``experiment, task, method, variant, seed, metric, value``, and the
run of an experiment as a sequence of independent pieces (:func:`run_pieces`).

A *piece* is the part of a run that needs nothing from the others: a seed, a (task,
method, seed) cell, or the stacked training of every seed's BC. An experiment lists its
pieces in the order it runs them (``<experiment>_pieces(config)``) and runs one piece
into a recorder (``run_<experiment>_piece(config, piece, rec)``); its whole run is the
pieces one after another, into one recorder. Run one by one, in any order or in other
processes (:mod:`dbc_book.fanout`), the pieces give the same rows, because everything a
piece draws is seeded inside it; joined in the listed order they are the sequential run.
"""

from __future__ import annotations

import contextlib
import contextvars
import re
import dataclasses
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Hashable, Sequence

import pandas as pd

from dbc_book import loss_traces, resume
from dbc_book.budget import Budget
from dbc_book.seeds import SEEDS

COLUMNS = ["experiment", "task", "method", "variant", "seed", "metric", "value"]
# Where :meth:`Recorder.keep` saves the trained models of a run (``reproduce
# --save-models``); ``None``: they are not kept.
_MODELS_DIR: contextvars.ContextVar[Path | None] = contextvars.ContextVar("models_dir",
                                                                         default=None)


@contextlib.contextmanager
def saving_models(directory: str | Path | None):
    """Inside the block, the experiments save each trained model into ``directory``
    (nothing when it is ``None``)."""
    token = _MODELS_DIR.set(Path(directory) if directory is not None else None)
    try:
        yield
    finally:
        _MODELS_DIR.reset(token)


def model_filename(*parts) -> str:
    """``<experiment>-<task>-<method>-<variant>-seed<seed>.pt`` in plain characters."""
    text = "-".join(str(p) for p in parts if p not in ("", None)).replace("λ", "lam")
    return re.sub(r"[^A-Za-z0-9.=-]+", "_", text).strip("_") + ".pt"


def with_study_seeds(budget: Budget) -> Budget:
    """``budget`` with the study seeds of its name (:data:`dbc_book.seeds.SEEDS`; else as
    it is): what an
    ablation's ``from_budget`` runs on, so that every seed loop of the run sees them."""
    seeds = SEEDS["study"].get(budget.name)
    return budget if seeds is None else dataclasses.replace(budget, seeds=seeds)


class StudySeeds:
    """A configuration mixin: ``from_budget`` runs on :func:`with_study_seeds`' budget
    (the ablations and Section 5.4's studies, 5 seeds at book and paper)."""

    @classmethod
    def from_budget(cls, budget: Budget):
        return cls(with_study_seeds(budget))


@dataclass(frozen=True)
class ExperimentConfig:
    """The base of every experiment's configuration: a frozen dataclass built from the
    budget (:meth:`from_budget`), which is both what runs and what is hashed and stored.
    Subclasses add their settings as fields with defaults, taken from where each setting
    lives (the registry's task entries, the experts' gains...)."""

    budget: Budget

    @classmethod
    def from_budget(cls, budget: Budget):
        return cls(budget)


class Recorder:
    """Collects the rows of one experiment and the wall times of its runs.

    Args:
        experiment: the experiment's name, the first column of every row.
        progress: print :meth:`say`'s lines.
    """

    def __init__(self, experiment: str, progress: bool = False):
        self.experiment, self.progress = experiment, progress
        self.rows: list[list] = []
        self.runs: list[dict] = []
        self._shared: dict = {}

    def shared(self, key: Hashable, make: Callable):
        """``make()``, computed once per recorder for ``key``: what the pieces of one run
        share and each piece run alone recomputes (deterministic data, the demonstrations
        of a task), so that it must not depend on which pieces ran before."""
        if key not in self._shared:
            self._shared[key] = make()
        return self._shared[key]

    def for_piece(self) -> "Recorder":
        """An empty recorder for one piece, sharing this one's :meth:`shared` data (made
        once for all the pieces of a run)."""
        piece = Recorder(self.experiment, self.progress)
        piece._shared = self._shared
        return piece

    def extend(self, rows: list[list], runs: list[dict]) -> None:
        """Append the rows and runs of a piece recorded elsewhere (another process)."""
        self.rows.extend(rows)
        self.runs.extend(runs)

    def add(self, task: str, method: str, variant: str, seed: int, metrics: dict,
            skip: tuple[str, ...] = ()) -> None:
        """One row per metric of one run (``skip``: metrics kept out of the table)."""
        self.rows.extend([self.experiment, task, method, variant, seed, m, v]
                         for m, v in metrics.items() if m not in skip)

    def run(self, **info) -> None:
        """One run's provenance (method, seed, seconds...); seconds to 0.01 s."""
        self.runs.append({k: round(v, 2) if isinstance(v, float) else v
                          for k, v in info.items()})

    def keep(self, model, task: str, method: str, variant: str, seed: int) -> Path | None:
        """Save a trained model of this run (``model.save(path, task)``) when the run
        keeps its models (:func:`saving_models`); returns its path, or ``None``."""
        directory = _MODELS_DIR.get()
        if directory is None:
            return None
        path = directory / model_filename(self.experiment, task, method, variant,
                                          f"seed{seed}")
        model.save(path, task=task)
        self.say(f"saved {path}")
        return path

    def say(self, line: str) -> None:
        if self.progress:
            print(line, flush=True)

    def result(self) -> tuple[pd.DataFrame, list[dict]]:
        """The rows as a DataFrame, and the runs."""
        return pd.DataFrame(self.rows, columns=COLUMNS), self.runs


def run_pieces(experiment: str, run_piece: Callable, config, pieces: Sequence,
               progress: bool = True) -> tuple[pd.DataFrame, list[dict]]:
    """An experiment's run: ``run_piece(config, piece, rec)`` for each piece in order,
    into one :class:`Recorder`; its rows and runs."""
    rec, store = Recorder(experiment, progress), resume.current()
    for piece in pieces:
        kept = store.get(piece) if store is not None else None
        if kept is not None:  # finished by an earlier run of this command (dbc_book.resume)
            take(rec, *kept)
            rec.say(f"{experiment}: piece {piece} taken from {store.folder}")
            continue
        if store is None:
            with loss_traces.piece(piece):  # what it trains, for the smoke reference check
                run_piece(config, piece, rec)
            continue
        alone = rec.for_piece()
        with loss_traces.recording() as traces, loss_traces.piece(piece):
            run_piece(config, piece, alone)
        store.put(piece, alone.rows, alone.runs, traces)
        take(rec, alone.rows, alone.runs, traces)
    return rec.result()


def take(rec: Recorder, rows: list, runs: list, traces: list) -> None:
    """Append a piece recorded elsewhere (another process, an earlier run): its rows and
    runs into ``rec``, its training losses into the open recording, under its piece."""
    rec.extend(rows, runs)
    for key, label, losses in traces:
        loss_traces.record(label, losses, of_piece=key)


def seed_pieces(config) -> list[int]:
    """The pieces of an experiment that runs one seed after another: its budget's seeds."""
    return list(config.budget.seeds)


def seed_rows(config, seed: int) -> dict:
    """The rows of a piece that is one seed (:func:`seed_pieces`): those of the seed."""
    return {"seed": seed}
