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
   (:mod:`dbc_book.loss_traces`), which the reference records too, piece by piece.
   Rounding moves them by about 1e-6 of their size over the smoke budget's steps (now
   and then a training drifts further, after its first steps: :func:`compare_traces`);
   a change of method moves them by percents from the first steps on (removing the hinge
   of Eq. 5: 5% at the first step; training DBC as BC: 8% at the second). Where they
   agree, the run agrees *within rounding*; where one does not, the code changed its
   numbers (:class:`ReferenceMismatch`).
"""

from __future__ import annotations

import io
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd

from dbc_book.experiments import get_experiment
from dbc_book.loss_traces import GUIDED_POLICY, POLICY
from dbc_book.provenance import cpu_kind
from dbc_book.results import (REFERENCE_BUDGET, TIMING_METRICS, read_json, read_pair,
                              regenerate_command, stored_paths)

# Reference rows agree when |ours - stored| <= ATOL + RTOL * |stored|: the same code on the
# same kind of machine gives the same bits.
RTOL, ATOL = 1e-4, 1e-6
# Loss traces agree when their first TRACE_FIRST_STEPS losses are each within TRACE_RTOL
# of the stored loss's size (and of TRACE_FLOOR times the trace's largest loss, for losses
# near 0), and the rest within DRIFT_RTOL of the trace's largest loss (see compare_traces).
# Measured between three kinds of rounding here (AVX2, ATen's default kernels, MKL's
# compatible mode): the first steps within 1e-4, most whole trainings within 1e-5, a few
# drifting later on (a diffusion model by 7e-3; Table 1's FETCHPUSH BC, whose loss jumps
# from 1.3 to 8.4 in its first steps, by 1e-1 of a late loss of 0.1, 1e-3 of its largest);
# a change of method moves the first steps by 5e-2 and more.
TRACE_RTOL, TRACE_FLOOR, TRACE_FIRST_STEPS, DRIFT_RTOL = 1e-3, 1e-4, 10, 5e-2
# A training that moved by more than this leaves what is trained after it in its piece
# compared for kind and length only.
EXACT_RTOL = 1e-5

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
        loosely: the trainings compared for their kind and length only (trained after
            one that rounding made diverge: :func:`compare_traces`).
        made_on: the machine that made the reference.
    """

    outcome: str
    rows_differing: int
    rows: int
    trainings: int
    loosely: int
    made_on: str

    def notice(self) -> str | None:
        """One line for a reader, or ``None`` when the run is identical."""
        if self.outcome == IDENTICAL:
            return None
        also = (f" ({self.loosely} more, trained after one that rounding made drift, "
                f"were compared for their kind and length)" if self.loosely else "")
        return (f"This computer rounds floating-point numbers differently from the one that "
                f"made the stored check ({self.made_on}): the training losses of "
                f"{self.trainings} trainings agree with it{also}, and {self.rows_differing} "
                f"of its {self.rows} outcome rows differ, as rounding moves a few "
                f"evaluation episodes.")

    def as_provenance(self) -> dict:
        """What a stored result records of the check made before its run."""
        return {"outcome": self.outcome, "rows_differing": self.rows_differing,
                "rows": self.rows, "trainings_compared": self.trainings,
                "trainings_compared_loosely": self.loosely,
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


def _close(ours: list[float], ref: list[float], rtol: float,
           floor_rtol: float = TRACE_FLOOR) -> bool:
    """Each loss within ``rtol`` of the stored one, or of ``floor_rtol`` times the trace's
    largest loss (for losses near 0)."""
    a, b = np.asarray(ours), np.asarray(ref)
    floor = floor_rtol * np.nanmax(np.abs(b), initial=0.0)
    return bool(np.all(np.abs(a - b) <= rtol * np.abs(b) + floor))


def _within_scale(ours: list[float], ref: list[float], rtol: float) -> bool:
    """Each loss within ``rtol`` of the reference trace's largest loss."""
    a, b = np.asarray(ours), np.asarray(ref)
    return bool(np.all(np.abs(a - b) <= rtol * np.nanmax(np.abs(b), initial=0.0)))


def _by_piece(traces: list[dict]) -> dict[str | None, list[dict]]:
    out: dict[str | None, list[dict]] = {}
    for t in traces:
        out.setdefault(t.get("piece"), []).append(t)
    return out


def compare_traces(ours: list[dict], ref: list[dict]) -> tuple[list[str], int]:
    """The trainings of a fresh run whose losses rounding does not explain (``[]``: none),
    and how many trainings were compared only for their kind and length.

    Each piece's trainings are matched in order with the reference's trainings of that
    piece, kind and length. A training agrees when its first :data:`TRACE_FIRST_STEPS`
    losses are within :data:`TRACE_RTOL` of the stored ones (a change of method shows
    there) and the rest within :data:`DRIFT_RTOL` of the trace's largest loss: rounding
    can make a training drift
    later on, since Adam divides a gradient by its own size, so a gradient that is almost
    zero on one CPU and exactly zero on another turns one ulp into a step of its own. A
    guide's loss is a small difference of two large ones (Eq. 5), so a policy guided by a
    model that moved by 1e-4 moves by 1e-2: the guided policies a piece trains after a
    model (a diffusion model, another guide) that moved by more than :data:`EXACT_RTOL`,
    or after a stored model absent from the run (one that a cache shared between
    experiments did not refit), are compared for their kind (guided) and length only.
    """
    problems, loose = [], 0
    stored_by_piece = _by_piece(ref)
    for key, trainings in _by_piece(ours).items():
        left, guide_moved = list(stored_by_piece.get(key, [])), False
        for k, trace in enumerate(trainings):
            what = f"piece {key}, training {k + 1} ({trace['trained']}, {trace['steps']} steps)"
            j = next((j for j, r in enumerate(left) if (r["trained"], r["steps"])
                      == (trace["trained"], trace["steps"])), None)
            if j is None:
                problems.append(f"{what}: the reference trains nothing of that kind and "
                                "length there")
                continue
            skipped, stored, left = left[:j], left[j], left[j + 1:]
            model = trace["trained"] not in (POLICY, GUIDED_POLICY)
            # a model the policies after it may use came from a cache, unchecked here
            guide_moved = guide_moved or any(r["trained"] not in (POLICY, GUIDED_POLICY)
                                             for r in skipped)
            first = TRACE_FIRST_STEPS
            if trace["trained"] == GUIDED_POLICY and guide_moved:
                loose += 1
            elif (_close(trace["losses"][:first], stored["losses"][:first], TRACE_RTOL)
                  and _within_scale(trace["losses"], stored["losses"], DRIFT_RTOL)):
                if model:  # a new model: the policies after it are guided by it
                    # (its floor as tight as its tolerance: a VAE whose loss of about 1
                    # moved by 8e-5 moved its guided policy's first loss by 1e-3)
                    guide_moved = not _close(trace["losses"], stored["losses"], EXACT_RTOL,
                                             EXACT_RTOL)
            else:
                problems.append(f"{what}: losses {trace['losses'][:3]}..., the reference's "
                                f"{stored['losses'][:3]}...")
    return problems, loose


# ------------------------------------------------------------------- the check


def check_reference(name: str, df: pd.DataFrame, traces: list[dict] | None,
                    directory: Path | None = None) -> ReferenceCheck:
    """Compare a fresh smoke run of ``name`` (its rows ``df`` and the loss traces of its
    trainings, as its provenance's ``loss_traces`` holds them:
    :func:`dbc_book.loss_traces.stored`) with the stored reference; see the module's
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
        return ReferenceCheck(IDENTICAL, 0, compared, 0, 0, made_on)
    ours, ref, loose = traces or [], stored.get("loss_traces"), 0
    if ref is None:
        unmatched = [f"results/{json_path.name} records no training losses to compare"]
    elif not ours:
        unmatched = ["this run recorded no training losses to compare"]
    else:
        unmatched, loose = compare_traces(ours, ref)
    if unmatched:
        raise ReferenceMismatch(
            f"the smoke run of {name!r} differs from results/{csv_path.name} in "
            f"{len(diff)} rows, and its training losses differ too, which rounding on "
            f"another CPU does not explain: the code changed its numbers. If that is "
            f"intended, regenerate the reference ({regenerate_command(name, REFERENCE_BUDGET)})"
            f" and then its other budgets' results. Trainings: {'; '.join(unmatched[:3])}. "
            f"Rows: {'; '.join(diff[:5])}")
    return ReferenceCheck(WITHIN_ROUNDING, len(diff), compared, len(ours) - loose, loose,
                          made_on)


__all__ = ["ATOL", "RTOL", "TRACE_RTOL", "TRACE_FLOOR", "TRACE_FIRST_STEPS", "DRIFT_RTOL",
           "EXACT_RTOL", "IDENTICAL", "WITHIN_ROUNDING",
           "ReferenceCheck", "ReferenceMismatch", "check_reference", "reference_differences",
           "compare_traces", "row_differences"]
