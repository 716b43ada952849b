"""The one recorder of an experiment's rows and runs (book chapter "Introduction", section
on stored results): every experiment writes its numbers through it, in the columns of the
results store, ``experiment, task, method, variant, seed, metric, value``.
"""

from __future__ import annotations

import pandas as pd

COLUMNS = ["experiment", "task", "method", "variant", "seed", "metric", "value"]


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

    def say(self, line: str) -> None:
        if self.progress:
            print(line, flush=True)

    def result(self) -> tuple[pd.DataFrame, list[dict]]:
        """The rows as a DataFrame, and the runs."""
        return pd.DataFrame(self.rows, columns=COLUMNS), self.runs
