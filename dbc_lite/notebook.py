"""What the chapters' notebooks need from the results store, written once (book chapter
"Introduction", section on stored results): a result of this budget (stored, or run
now), a stored book-budget result or a note that it has not been run, and a verdict of a
claims table in words.

At the smoke budget a notebook always runs its experiment, and checks that the numbers
are still the stored smoke reference's (:func:`dbc_lite.results.check_reference`): the
notebooks' runs in CI are also the test that the code still makes the stored numbers.
"""

from __future__ import annotations

import pandas as pd

from dbc_lite import report, results
from dbc_lite.budget import Budget, get_budget
from dbc_lite.experiments.table1 import LIVE_SELECTION, run_benchmark, BenchmarkConfig
from dbc_lite.registry import resolve


def live(name: str, budget: str | Budget | None = None, progress: bool = False
         ) -> tuple[pd.DataFrame, dict, str]:
    """The results of ``name`` at this notebook's budget and where they came from.

    At the reference budget (smoke) the experiment runs now and must reproduce the stored
    reference; at another budget valid stored results are read, else it runs now.
    """
    budget = get_budget(budget)
    if budget.name == results.REFERENCE_BUDGET:
        df, meta = results.run(name, budget, progress)
        results.check_reference(name, df)
        return df, meta, f"run now; it matches results/{name}-{budget.name}.csv"
    stored = results.load_stored(name, budget)
    if stored is not None:
        return (*stored, "read from results/")
    return (*results.run(name, budget, progress), "run now")


def stored_or_note(name: str, budget: str = "book") -> tuple[pd.DataFrame, dict] | None:
    """The stored results of ``name`` at ``budget``, or ``None`` after displaying a note
    that they have not been run with the current code, and the command that runs them."""
    stored = results.load_stored(name, budget)
    if stored is None:
        _display_markdown(
            f"**No stored `{budget}`-budget results of `{name}` match the current code**: "
            f"run `{results.regenerate_command(name, budget)}`.")
    return stored


def show_verdict(claims: pd.DataFrame, label: str = "the paper's ordering") -> None:
    """Display a claims table and, under it, which claims held, failed and tied."""
    _display(claims)
    _display_markdown(report.verdict_text(claims, label))


def live_selection(budget: str | Budget | None = None, progress: bool = False
                   ) -> tuple[pd.DataFrame, str]:
    """The Table 1 cells of :data:`~dbc_lite.experiments.table1.LIVE_SELECTION` for this
    budget: from the stored benchmark when it holds all of them, else run now (and, at
    the smoke budget, checked against the smoke reference's rows of those cells)."""
    budget = get_budget(budget)
    tasks, methods = resolve(**LIVE_SELECTION[budget.name])
    stored = (results.load_stored("benchmark", budget)
              if budget.name != results.REFERENCE_BUDGET else None)
    if stored is not None:
        df, meta = stored
        completed = {tuple(p) for p in meta.get("completed", [])}
        if all((t, m) in completed for t in tasks for m in methods):
            rows = df[df.task.isin(tasks) & df.method.isin(methods)].reset_index(drop=True)
            return rows, f"read from results/benchmark-{budget.name}.csv"
    df, _ = run_benchmark(BenchmarkConfig.from_budget(budget), progress, tasks, methods)
    if budget.name == results.REFERENCE_BUDGET:
        results.check_reference("benchmark", df)
        return df, "run now; it matches those cells of results/benchmark-smoke.csv"
    return df, "run now"


def _display(obj) -> None:
    from IPython.display import display  # a notebook's; the library does not need it

    display(obj)


def _display_markdown(text: str) -> None:
    from IPython.display import Markdown

    _display(Markdown(text))
