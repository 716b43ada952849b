"""The smoke references: each experiment's run at the smoke budget, stored as
``results/<experiment>-smoke.{csv,json}``, which the tests and the notebooks recompute and
compare row by row, so that a code change that changes an experiment's numbers fails until
its reference is regenerated (book chapter "Introduction", section on stored results).

A reference is made on one kind of CPU; another kind rounds floats differently and
training amplifies the last digits, so a machine of another kind may keep its own,
``results/cpu/<kind>/<experiment>-smoke.*`` (made by ``tools/cpu_references.py`` with
:func:`store_cpu_reference`), which the check accepts as well.
"""

from __future__ import annotations

import datetime as dt
import io
from pathlib import Path

import numpy as np
import pandas as pd

from dbc_lite.experiments import get_experiment
from dbc_lite.provenance import cpu_kind, git_commit, machine
from dbc_lite.results import (REFERENCE_BUDGET, TIMING_METRICS, read_json, read_pair,
                              regenerate_command, results_dir, run, stored_paths,
                              write_pair)

# Reference rows agree when |ours - stored| <= ATOL + RTOL * |stored|: the same code on the
# same kind of machine gives the same bits; this allows for rounding elsewhere, not for a
# change of method (a success rate moves by whole episodes, 10% at the smoke budget).
RTOL, ATOL = 1e-4, 1e-6


def cpu_reference_paths(name: str, directory: Path | None = None) -> tuple[Path, Path]:
    """Where the smoke reference of ``name`` for this machine's kind of CPU
    (:func:`dbc_lite.provenance.cpu_kind`) lies: ``results/cpu/<kind>/<name>-smoke.*``."""
    return stored_paths(name, REFERENCE_BUDGET,
                        Path(directory or results_dir()) / "cpu" / cpu_kind())


def row_differences(df: pd.DataFrame, csv_path: Path, json_path: Path, columns) -> list[str]:
    """The rows of ``df`` that differ from the stored pair at ``csv_path``/``json_path``,
    among the cells (values of ``columns``) that ``df`` holds; timing metrics left out."""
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
    return out


def reference_differences(name: str, df: pd.DataFrame, directory: Path | None = None
                          ) -> list[str]:
    """How ``df``, a fresh smoke run of ``name`` (or some of its cells), differs from the
    stored reference, row by row, timing metrics left out; ``[]`` when it agrees.

    A reference is made on one kind of CPU, and another kind rounds floats differently
    (training amplifies the last digits). So a run that differs from it is compared with
    the reference of this machine's kind (:func:`cpu_reference_paths`, made by
    ``tools/cpu_references.py``) where there is one, and agrees if it matches that.

    Raises:
        StoredResultError: there is no reference, or it does not verify.
    """
    columns = get_experiment(name).cell_columns  # the cells, or points, that ran
    out = row_differences(df, *stored_paths(name, REFERENCE_BUDGET, directory), columns)
    if out and cpu_reference_paths(name, directory)[1].is_file():
        # Agrees if it matches either; else the rows that differ from the nearer one.
        out = min(out, row_differences(df, *cpu_reference_paths(name, directory), columns),
                  key=len)
    return out


def check_reference(name: str, df: pd.DataFrame, directory: Path | None = None) -> None:
    """Raise ``AssertionError`` naming the rows where a fresh smoke run of ``name``
    differs from its stored reference, and the command that regenerates it."""
    diff = reference_differences(name, df, directory)
    if diff:
        made_on = read_json(stored_paths(name, REFERENCE_BUDGET, directory)[1]).get(
            "machine", {}).get("name", "?")
        alt = cpu_reference_paths(name, directory)[1]
        cpu = (f"results/{alt.parent.name}'s reference for this CPU" if alt.is_file() else
               f"no reference for this kind of CPU ({cpu_kind()}; the reference was made on "
               f"{made_on}): if the code is unchanged, make one with "
               f"`python tools/cpu_references.py {name}`")
        raise AssertionError(
            f"the smoke run of {name!r} differs from results/{name}-smoke.csv and {cpu}, "
            f"in {len(diff)} rows: the code changed its numbers. If that is intended, "
            f"regenerate the reference ({regenerate_command(name, REFERENCE_BUDGET)}) and "
            f"then its other budgets' results. First rows:\n" + "\n".join(diff[:10]))


def store_cpu_reference(name: str) -> str:
    """Run the smoke run of ``name`` here and, where it differs from the stored reference,
    store it as this CPU kind's reference (removing a stale one where it agrees). Run it
    only on code whose numbers have not changed: it records what this code makes here,
    not what is right. Returns a line saying which it did."""
    df, provenance = run(name, REFERENCE_BUDGET, progress=False)
    alt_csv, alt_json = cpu_reference_paths(name)
    primary_csv, primary = stored_paths(name, REFERENCE_BUDGET)
    if not row_differences(df, primary_csv, primary, get_experiment(name).cell_columns):
        alt_csv.unlink(missing_ok=True)
        alt_json.unlink(missing_ok=True)
        return f"{name}: matches results/{primary.name} here; nothing to store"
    stored = read_json(primary)
    provenance.update(
        cpu_kind=cpu_kind(), made_for=f"results/{primary.name}",
        primary_numbers_sha256=stored.get("numbers_sha256"),
        why=f"the same code's smoke run on this kind of CPU ({cpu_kind()}) differs from "
            f"results/{primary.name}, made on {stored.get('machine', {}).get('name', '?')}: "
            "float rounding differs between CPU kinds",
        recorded=dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
        recorded_by=f"tools/cpu_references.py at {git_commit()} on {machine()['name']}")
    write_pair(name, REFERENCE_BUDGET, df, provenance, alt_csv.parent)
    return f"{name}: differs here from results/{primary.name}; stored {alt_csv}"


__all__ = ["ATOL", "RTOL", "check_reference", "cpu_reference_paths", "reference_differences",
           "row_differences", "store_cpu_reference"]
