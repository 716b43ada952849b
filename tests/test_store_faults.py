"""Faults of the results store: a failed or interrupted write leaves the previous stored
files byte-identical and no temporary file behind, a full disk is one line on the command
line, two writers keep each other's cells, and a corrupt file is named.
"""

from __future__ import annotations

import errno
import os
import sys
import threading
import time
from pathlib import Path

import pandas as pd
import pytest

from dbc_book import reproduction, results

from dbc_lite import files
from dbc_book.__main__ import main
from dbc_book.experiments.base import COLUMNS

sys.path.insert(0, str(Path(__file__).parent))
from expect import cli_fails, log, snapshot  # noqa: E402


# ------------------------------------------------------------ the results store


def _cell(task: str, method: str, value: float = 60.0):
    def fake_run(name, budget, progress, tasks, methods, *args, **kwargs):  # no training
        config = results.get_experiment(name).config.from_budget(results.get_budget(budget))
        rows = [["benchmark", t, m, "", 1, "success_rate", value] for t in tasks for m in methods]
        return pd.DataFrame(rows, columns=COLUMNS), {
            "config_hash": results.config_hash(config), "wall_seconds": 0.0,
            "completed": [[t, m] for t in tasks for m in methods],
            "runs": [{"task": t, "method": m, "seed": 1} for t in tasks for m in methods]}
    return fake_run


@pytest.mark.parametrize("fault", ["disk full on the JSON", "disk full on the CSV",
                                   "interrupted while writing"])
def test_a_failed_write_leaves_the_stored_pair_byte_identical(monkeypatch, stored, fault):
    before = snapshot(stored)
    real = files.staged

    def staged(path, write):
        def failing(f):
            f.write(b'{"partial')
            if fault.startswith("interrupted"):
                raise KeyboardInterrupt
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        hit = path.suffix == (".csv" if "CSV" in fault or "interrupted" in fault else ".json")
        return real(path, failing if hit else write)
    monkeypatch.setattr(files, "staged", staged)
    monkeypatch.setattr(results, "run", _cell("fetch_push", "BC", 70.0))
    with pytest.raises(KeyboardInterrupt if fault.startswith("interrupted") else OSError):
        reproduction.reproduce("benchmark", "smoke", stored, False, ["fetch_push"], ["bc"])
    assert snapshot(stored) == before  # the same files, byte for byte, no .tmp left


def test_a_disk_full_write_in_the_cli_is_one_line(capsys, monkeypatch, stored):
    before = snapshot(stored)

    real = files.staged

    def full(f):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    monkeypatch.setattr(files, "staged", lambda path, write: real(path, full))
    monkeypatch.setattr(results, "run", _cell("fetch_push", "BC"))
    cli_fails(capsys, ["reproduce", "benchmark", "--budget", "smoke", "--task", "fetch_push",
                       "--method", "bc", "--results-dir", str(stored)],
              "could not write", "benchmark-smoke.csv", "No space left on device")
    assert snapshot(stored) == before


def test_two_writers_keep_each_others_cells(monkeypatch, stored):
    real_read = results.read_pair

    def slow_read(*args):  # widen the read-merge-write window
        stored_pair = real_read(*args)
        time.sleep(0.3)
        return stored_pair
    monkeypatch.setattr(results, "run", _cell("x", "y"))
    monkeypatch.setattr(results, "read_pair", slow_read)
    threads = [threading.Thread(target=reproduction.reproduce,
                                args=("benchmark", "smoke", stored, False, ["fetch_push"], [m]))
               for m in ("dp", "ibc")]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    df, meta = real_read(*results.stored_paths("benchmark", "smoke", stored))
    assert sorted(map(tuple, meta["completed"])) == [
        ("fetch_push", "BC"), ("fetch_push", "Diffusion Policy"), ("fetch_push", "Implicit BC")]
    assert len(df) == 3 and not list(stored.glob("*.tmp")) and not list(stored.glob(".*.tmp"))


def test_check_results_names_a_corrupt_json(stored, capsys):
    (stored / "benchmark-smoke.json").write_text("{not json")
    assert main(["check-results", "--results-dir", str(stored)]) == 1
    err = capsys.readouterr().err
    assert "benchmark-smoke.json does not parse" in err and "Traceback" not in err
    log(err.strip().splitlines()[0])
