"""Smoke references for this machine's kind of CPU (``results/cpu/<kind>/``).

A smoke reference (``results/<experiment>-smoke.*``) is made on one kind of CPU; another
kind rounds floats differently, training amplifies the last digits, and the same code then
gives other smoke numbers. This runs each experiment's smoke run here and, where it differs
from the stored reference, stores it as this CPU kind's reference, which the reference
check (``dbc_lite.results.reference_differences``) accepts as well. Run it only on code
whose numbers have not changed (for example a fresh clone of a commit whose tests passed on
the reference's machine): it records what this code makes here, not what is right.

    python tools/cpu_references.py            # every experiment
    python tools/cpu_references.py maze lambda
"""

from __future__ import annotations

import datetime as dt
import sys

import torch

from dbc_lite import results
from dbc_lite.provenance import cpu_kind, git_commit, machine


def main(names: list[str]) -> None:
    torch.set_num_threads(1)  # as the tests and the notebooks run: threads change rounding
    for name in names or list(results.EXPERIMENTS):
        df, provenance = results.run(name, results.REFERENCE_BUDGET, progress=False)
        alt_csv, alt_json = results.cpu_reference_paths(name)
        primary = results.stored_paths(name, results.REFERENCE_BUDGET)[1]
        if not results._differences(df, *results.stored_paths(name, results.REFERENCE_BUDGET),
                                    results.get_experiment(name).cell_columns):
            print(f"{name}: matches results/{primary.name} here; nothing to store")
            alt_csv.unlink(missing_ok=True)
            alt_json.unlink(missing_ok=True)
            continue
        provenance.update(
            cpu_kind=cpu_kind(), made_for=f"results/{primary.name}",
            primary_numbers_sha256=results._read_json(primary).get("numbers_sha256"),
            why=f"the same code's smoke run on this kind of CPU ({cpu_kind()}) differs from "
                f"results/{primary.name}, made on "
                f"{results._read_json(primary).get('machine', {}).get('name', '?')}: float "
                "rounding differs between CPU kinds",
            recorded=dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
            recorded_by=f"tools/cpu_references.py at {git_commit()} on {machine()['name']}")
        results.write_pair(name, results.REFERENCE_BUDGET, df, provenance, alt_csv.parent)
        print(f"{name}: differs here from results/{primary.name}; stored {alt_csv}")


if __name__ == "__main__":
    main(sys.argv[1:])
