"""The smoke references: each experiment's run at the smoke budget, stored as
``results/<experiment>-smoke.{csv,json}``, which the tests, the notebooks and ``reproduce``
recompute and compare, so that a code change that changes an experiment's numbers fails
until its reference is regenerated (book chapter "Introduction", section on stored
results).

A reader's computer is not the one that made a reference: another kind of CPU (another
vector unit, another vendor's maths library) rounds floats differently, and one rounding
difference can flip an evaluation episode, so the outcome rows may differ while nothing
changed but the machine. The comparison therefore has two steps:

1. the rows, to the last digits (:data:`RTOL`): where they agree, the run is *identical*;
2. where they do not, the training losses of every model the run trained
   (:mod:`dbc_lite.loss_traces`), which the reference records too. Rounding moves them by
   about 1e-6 of their size over the smoke budget's steps, a change of method by percents
   from the second step on (removing the hinge of Eq. 5, training DBC as BC: both seen at
   1e-2 and more), so they are compared at :data:`TRACE_RTOL`. Where they agree, the run
   agrees *within rounding*; where one does not, the code changed its numbers
   (:class:`ReferenceMismatch`).
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from dbc_lite.experiments import get_experiment
from dbc_lite.provenance import cpu_kind
from dbc_lite.results import (REFERENCE_BUDGET, TIMING_METRICS, read_json, read_pair,
                              regenerate_command, stored_paths)

# Reference rows agree when |ours - stored| <= ATOL + RTOL * |stored|: the same code on the
# same kind of machine gives the same bits.
RTOL, ATOL = 1e-4, 1e-6
# Loss traces agree when every stored loss is within TRACE_RTOL of its size (and of
# TRACE_FLOOR times the trace's largest loss, for losses near 0): 1,000 times the rounding
# measured between two kinds of CPU (AVX2 and ATen's default kernels: at most 5e-6), 10 to
# 100 times below what a change of method moves.
TRACE_RTOL, TRACE_FLOOR = 1e-3, 1e-4

IDENTICAL, WITHIN_ROUNDING = "identical", "within rounding"


class ReferenceMismatch(ValueError):
    """A smoke run whose training losses are not those its reference records: the code
    changed its numbers (not the CPU)."""


@dataclass(frozen=True)
class ReferenceCheck:
    """How a fresh smoke run compares with its stored reference.

    Attributes:
        outcome: :data:`IDENTICAL` (the rows agree) or :data:`WITHIN_ROUNDING` (rows
            differ, the training losses agree: this CPU rounds differently).
        rows_differing: the outcome rows that differ beyond :data:`RTOL`.
        rows: the rows compared.
        trainings: the trainings whose losses were compared (0 when identical).
        made_on: the machine that made the reference.
    """

    outcome: str
    rows_differing: int
    rows: int
    trainings: int
    made_on: str

    def notice(self) -> str | None:
        """One line for a reader, or ``None`` when the run is identical."""
        if self.outcome == IDENTICAL:
            return None
        return (f"This computer rounds floating-point numbers differently from the one that "
                f"made the stored check ({self.made_on}): the training losses of all "
                f"{self.trainings} trainings agree with it, and {self.rows_differing} of "
                f"its {self.rows} outcome rows differ, by what rounding does to a few "
                f"evaluation episodes.")

    def as_provenance(self) -> dict:
        """What a stored result records of the check made before its run."""
        return {"outcome": self.outcome, "rows_differing": self.rows_differing,
                "rows": self.rows, "trainings_compared": self.trainings,
                "cpu_kind": cpu_kind(), "reference_made_on": self.made_on}


def row_differences(df: pd.DataFrame, csv_path: Path, json_path: Path, columns
                    ) -> tuple[list[str], int]:
    """The rows of ``df`` that differ from the stored pair at ``csv_path``/``json_path``,
    among the cells (values of ``columns``) that ``df`` holds, timing metrics left out;
    and how many rows were compared."""
    ref, _ = read_pair(csv_path, json_path)
    key = ["task", "method", "variant", "seed", "metric"]
    ours = pd.read_csv(io.StringIO(df.to_csv(index=False)))
    ours, ref = (d[~d.metric.isin(TIMING_METRICS)].assign(
        variant=d.variant.astype(object).fillna("").astype(str)) for d in (ours, ref))
    cells = set(zip(*(ours[k] for k in columns)))
    ref = ref[[c in cells for c in zip(*(ref[k] for k in columns))]]
    both = ours.merge(ref, on=key, how="outer", suffixes=("", "_ref"), indicator=True)
    out = [f"{'missing from' if r._merge == 'right_only' else 'not in'} the reference: "
           f"{dict(zip(key, (getattr(r, k) for k in key)))}"
           for r in both[both._merge != "both"].itertuples()]
    same = both[both._merge == "both"]
    close = np.isclose(same.value, same.value_ref, rtol=RTOL, atol=ATOL, equal_nan=True)
    out += [f"{dict(zip(key, (getattr(r, k) for k in key)))}: {r.value!r}, the reference "
            f"{r.value_ref!r}" for r in same[~close].itertuples()]
    return out, len(same)


def reference_differences(name: str, df: pd.DataFrame, directory: Path | None = None
                          ) -> list[str]:
    """How ``df``, a fresh smoke run of ``name`` (or some of its cells), differs from the
    stored reference, row by row, timing metrics left out; ``[]`` when it agrees.

    Raises:
        StoredResultError: there is no reference, or it does not verify.
    """
    columns = get_experiment(name).cell_columns  # the cells, or points, that ran
    return row_differences(df, *stored_paths(name, REFERENCE_BUDGET, directory), columns)[0]


# ------------------------------------------------------------------ loss traces


def _agree(ours: dict, ref: dict) -> bool:
    if (ours["trained"], ours["steps"]) != (ref["trained"], ref["steps"]):
        return False
    a, b = np.asarray(ours["losses"]), np.asarray(ref["losses"])
    floor = TRACE_FLOOR * np.nanmax(np.abs(b), initial=0.0)
    return bool(np.all(np.abs(a - b) <= TRACE_RTOL * np.abs(b) + floor))


def unmatched_traces(ours: list[dict], ref: list[dict]) -> list[str]:
    """The trainings of a fresh run whose losses match no training of the reference, each
    reference training matched at most once (a restricted run trains a subset; a model
    that a cache shared between experiments was not refit is absent). ``[]``: all agree."""
    free = list(range(len(ref)))
    out = []
    for k, trace in enumerate(ours):
        j = next((j for j in free if _agree(trace, ref[j])), None)
        if j is None:
            same = [ref[j] for j in free if (ref[j]["trained"], ref[j]["steps"])
                    == (trace["trained"], trace["steps"])]
            near = (f"; the nearest stored one starts {same[0]['losses'][:3]}" if same
                    else "; the reference trains nothing of that kind and length")
            out.append(f"training {k + 1} ({trace['trained']}, {trace['steps']} steps): "
                       f"losses {trace['losses'][:3]}...{near}")
        else:
            free.remove(j)
    return out


# ------------------------------------------------------------------- the check


def check_reference(name: str, df: pd.DataFrame, traces: list[dict] | None,
                    directory: Path | None = None) -> ReferenceCheck:
    """Compare a fresh smoke run of ``name`` (its rows ``df`` and the loss traces of its
    trainings, as its provenance's ``loss_traces`` holds them:
    :func:`dbc_lite.loss_traces.stored`) with the stored reference; see the module's
    docstring.

    Raises:
        ReferenceMismatch: the rows differ and so do the training losses (or the
            reference records none): the code changed its numbers. The message names the
            rows and trainings and the command that regenerates the reference.
        StoredResultError: there is no reference, or it does not verify.
    """
    csv_path, json_path = stored_paths(name, REFERENCE_BUDGET, directory)
    diff, compared = row_differences(df, csv_path, json_path, get_experiment(name).cell_columns)
    stored = read_json(json_path)
    made_on = stored.get("machine", {}).get("name", "?")
    if not diff:
        return ReferenceCheck(IDENTICAL, 0, compared, 0, made_on)
    ours, ref = traces or [], stored.get("loss_traces")
    if ref is None:
        unmatched = [f"results/{json_path.name} records no training losses to compare"]
    elif not ours:
        unmatched = ["this run recorded no training losses to compare"]
    else:
        unmatched = unmatched_traces(ours, ref)
    if unmatched:
        raise ReferenceMismatch(
            f"the smoke run of {name!r} differs from results/{csv_path.name} in "
            f"{len(diff)} rows, and its training losses differ too, which rounding on "
            f"another CPU does not explain: the code changed its numbers. If that is "
            f"intended, regenerate the reference ({regenerate_command(name, REFERENCE_BUDGET)})"
            f" and then its other budgets' results. Trainings: {'; '.join(unmatched[:3])}. "
            f"Rows: {'; '.join(diff[:5])}")
    return ReferenceCheck(WITHIN_ROUNDING, len(diff), compared, len(ours), made_on)


__all__ = ["ATOL", "RTOL", "TRACE_RTOL", "TRACE_FLOOR", "IDENTICAL", "WITHIN_ROUNDING",
           "ReferenceCheck", "ReferenceMismatch", "check_reference", "reference_differences",
           "row_differences", "unmatched_traces"]
