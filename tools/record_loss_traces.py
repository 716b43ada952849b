"""The one-off migration that gave every stored smoke reference its training losses
(``loss_traces`` in ``results/<experiment>-smoke.json``), which the reference check
compares where a reader's CPU rounds differently (``dbc_book.smoke_references``).

For each experiment it runs the smoke run here, with one torch thread and a fresh process
state (no diffusion model shared from an earlier experiment), and checks that its rows are
the stored reference's: exactly, or exactly those of the reference the same code made on
this kind of CPU (``results/cpu/<kind>/``, the per-CPU references this replaces). Only
then does it write the losses into the stored JSON, beside a note of where they were
recorded; the CSV and its numbers hash stay as they were, so every result that records
the reference still verifies. A reference regenerated later (``reproduce <experiment>
--budget smoke``) records its losses itself.

    python tools/record_loss_traces.py            # every experiment
    python tools/record_loss_traces.py maze lambda
"""

from __future__ import annotations

import datetime as dt
import json
import sys

import torch

from dbc_book import loss_traces, results
from dbc_book.experiments import EXPERIMENTS, get_experiment, maze
from dbc_book.results import atomic_write_many
from dbc_book.provenance import cpu_kind, git_commit, machine
from dbc_book.smoke_references import row_differences


def record(name: str) -> str:
    maze._DDPM_CACHE.clear()  # every model the experiment trains is trained, and traced
    df, meta = results.run(name, "smoke", progress=False)
    columns = get_experiment(name).cell_columns
    csv_path, json_path = results.stored_paths(name, "smoke")
    matched = None
    for where in (results.results_dir(), results.results_dir() / "cpu" / cpu_kind()):
        pair = results.stored_paths(name, "smoke", where)
        if pair[1].is_file() and not row_differences(df, *pair, columns)[0]:
            matched = str(pair[0].relative_to(results.REPO_ROOT))
            break
    if matched is None:
        return f"{name}: its rows here are not the stored reference's: nothing written"
    stored = results.read_json(json_path)
    stored["loss_traces"] = meta["loss_traces"]
    stored["loss_traces_recorded"] = {
        "by": "tools/record_loss_traces.py", "git_commit": git_commit(),
        "date": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
        "machine": machine()["name"], "cpu_kind": cpu_kind(),
        "rows_identical_to": matched}
    text = json.dumps(stored, indent=2, ensure_ascii=False) + "\n"
    atomic_write_many([(json_path, text.encode())])
    return f"{name}: {len(meta['loss_traces'])} trainings recorded (rows as {matched})"


def main(names: list[str]) -> None:
    torch.set_num_threads(1)  # as the references were made: threads change rounding
    for name in names or list(EXPERIMENTS):
        print(record(name), flush=True)


if __name__ == "__main__":
    main(sys.argv[1:])
