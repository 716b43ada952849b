"""What the tests of bad input and faults expect, shared by test_bad_inputs.py,
test_store_faults.py and test_checkpoints.py: an error of the library's classes in one
line naming what is wrong, a command line that exits with status 2 and one line, no run
started, and a results folder's bytes.

Set ``BAD_INPUTS_LOG=<file>`` to collect every case's message in that file.
"""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

import pytest

from dbc_book import results
from dbc_book.__main__ import main

TINY = {"width": 16, "depth": 1, "batch_size": 32, "progress": False}
LOG = os.environ.get("BAD_INPUTS_LOG")


def log(message: str) -> None:
    if LOG:
        name = os.environ.get("PYTEST_CURRENT_TEST", "?").split(" ")[0].split("::")[-1]
        with open(LOG, "a") as f:
            f.write(f"{name}: {message}\n")


@contextlib.contextmanager
def fails(cls, *names):
    """The block raises ``cls`` (exactly), in one line naming each of ``names``."""
    with pytest.raises(cls) as info:
        yield info
    message = str(info.value)
    assert type(info.value) is cls, (type(info.value), message)
    assert isinstance(info.value, ValueError)
    assert "\n" not in message, message
    for name in names:
        assert name in message, (name, message)
    log(message)


def cli_fails(capsys, argv, *names) -> str:
    """The command line exits with status 2 and one line on stderr naming ``names``."""
    with pytest.raises(SystemExit) as info:
        main(argv)
    err = capsys.readouterr().err
    assert info.value.code == 2, err
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    for name in names:
        assert name in err, (name, err)
    log(err.strip())
    return err


def no_training(monkeypatch):
    """Fail the test if an experiment starts to run."""
    def run(*args, **kwargs):
        pytest.fail("the run started: the error came after work was spent")
    monkeypatch.setattr(results, "run", run)


def snapshot(directory: Path) -> dict[str, bytes]:
    """Every file of a folder, temporary ones included, but the merge lock (empty)."""
    return {p.name: p.read_bytes() for p in sorted(directory.iterdir())
            if not p.name.endswith(".lock")}
