"""What every experiment shares (book chapter "Introduction", section on stored results):
the base of its configuration, and the one recorder of its rows and runs, in the columns
of the results store, ``experiment, task, method, variant, seed, metric, value``.
"""

from __future__ import annotations

import contextlib
import contextvars
import re
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from dbc_lite.budget import Budget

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
