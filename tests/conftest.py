"""Shared fixtures of the dbc_lite unit tests.

The suite is sized for a 2-core laptop: torch is kept to one thread (on a shared, small
machine more threads only oversubscribe the cores), and the expert demonstrations that
several tests need are collected once per session.

Outside CI a test whose browser, dataset or optional package is missing is skipped. When
the ``CI`` environment variable is set (to anything but ``""``, ``0``, ``false`` or
``no``), every skip fails the run instead, with a message that says what to install: CI
must not pass by testing less than it did.
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from dbc_book import results
from dbc_lite.core.demonstrations import Demonstrations, normalized_pairs
from dbc_lite.core.guide import DiffusionGuide
from dbc_book.experiments.base import COLUMNS

torch.set_num_threads(1)

DEFAULT_OFFICIAL_DIR = Path(__file__).resolve().parents[2] / "shared/datasets/official-dbc"
# Read once, before any test's monkeypatching.
ENV_OFFICIAL_DIR = os.environ.get("DBC_LITE_DATA_DIR")


IN_CI = os.environ.get("CI", "").strip().lower() not in ("", "0", "false", "no")

DATASETS_HINT = (
    "to install them, download the authors' datasets (checked against their sha256) with "
    "`.venv/bin/python -c \"from dbc_lite import data; [data.official_path(n) for n in "
    "('maze', 'walker')]\"` and set DBC_LITE_DATA_DIR=~/.cache/dbc_lite, or point "
    "DBC_LITE_DATA_DIR at a folder that holds maze.pt and walker.pt")
# What to install, by a word of the skip's reason (the first match is given).
INSTALL_HINTS = (
    ("chromium", "install Debian's chromium and chromium-driver: `make browser-deps` as "
                 "root, or `sudo apt-get install chromium chromium-driver`"),
    ("selenium", "install the test extras: `.venv/bin/pip install -e '.[test]'`"),
    ("datasets", DATASETS_HINT),
    (".pt", DATASETS_HINT),
    ("stored results", "run `.venv/bin/python -m dbc_book reproduce <experiment> --budget "
                       "book` or restore results/ from git"),
    ("cluster extra", "install the cluster extra: `.venv/bin/pip install -e '.[cluster]'` "
                      "(.ci/run does)"),
)


def install_hint(reason: str) -> str:
    """What to install so that a test skipped for ``reason`` runs."""
    lowered = reason.lower()
    for word, hint in INSTALL_HINTS:
        if word in lowered:
            return hint
    return "install what the reason names, or remove the skip"


def _ci_failure(reason: str) -> str:
    hint = install_hint(reason)
    return f"CI is set, so this skip fails the run: {reason}" + (
        "" if hint in reason else f"\nWhat to do: {hint}")


def _skip_reason(longrepr) -> str:
    # A skip's longrepr is (file, line, "Skipped: reason").
    if isinstance(longrepr, tuple) and len(longrepr) == 3:
        return str(longrepr[2]).removeprefix("Skipped: ")
    return str(longrepr)


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_makereport(item, call):
    """Under CI, a skipped test (skip marks, ``pytest.skip``, ``importorskip``) fails."""
    outcome = yield
    report = outcome.get_result()
    if IN_CI and report.skipped and not hasattr(report, "wasxfail"):
        report.outcome = "failed"
        report.longrepr = _ci_failure(_skip_reason(report.longrepr))


def pytest_collection_modifyitems(items):
    """The tests marked ``slow`` run first: on two xdist workers, a minute-long test
    started last keeps one core busy while the other has finished."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)  # stable


@pytest.hookimpl(hookwrapper=True)
def pytest_make_collect_report(collector):
    """Under CI, a module skipped at import (a module-level ``importorskip``) fails."""
    outcome = yield
    report = outcome.get_result()
    if IN_CI and report.skipped:
        report.outcome = "failed"
        report.longrepr = _ci_failure(_skip_reason(report.longrepr))


@pytest.fixture(scope="session")
def official_dir() -> Path:
    """Directory holding the authors' published datasets (maze.pt, ...).

    ``$DBC_LITE_DATA_DIR`` when it is set, else ``<repo>/../shared/datasets/official-dbc``;
    the test is skipped (fails under CI) when that folder lacks maze.pt: tests never
    download.
    """
    directory = Path(ENV_OFFICIAL_DIR) if ENV_OFFICIAL_DIR else DEFAULT_OFFICIAL_DIR
    if (directory / "maze.pt").is_file():
        return directory
    pytest.skip(f"the authors' datasets are not available: {directory} holds no maze.pt "
                f"(from {'DBC_LITE_DATA_DIR' if ENV_OFFICIAL_DIR else 'the default'}); "
                + DATASETS_HINT)


@pytest.fixture(scope="session")
def walker_dir(official_dir) -> Path:
    """:func:`official_dir`, when it also holds walker.pt (skipped, or failed under CI,
    otherwise)."""
    if not (official_dir / "walker.pt").is_file():
        pytest.skip(f"walker.pt is not in the local copy of the authors' datasets "
                    f"({official_dir}); " + DATASETS_HINT)
    return official_dir


@pytest.fixture(autouse=True)
def _no_ambient_data_dir(monkeypatch):
    """Tests choose their data directory, budget and device explicitly: no test may fall
    back to a download or to the caller's budget or device."""
    monkeypatch.delenv("DBC_LITE_DATA_DIR", raising=False)
    monkeypatch.delenv("DBC_LITE_BUDGET", raising=False)
    monkeypatch.delenv("DBC_LITE_DEVICE", raising=False)


@pytest.fixture(scope="session")
def maze_demos_20():
    """20 successful MAZE expert episodes (seed 0)."""
    from dbc_lite import experts

    return experts.collect("maze", 20, progress=False)


@pytest.fixture(scope="session")
def maze_demos_50():
    """50 successful MAZE expert episodes (seed 0)."""
    from dbc_lite import experts

    return experts.collect("maze", 50, progress=False)


@pytest.fixture
def refused(monkeypatch, tmp_path, capsys):
    """``refused(*args)`` runs ``python -m dbc_book reproduce maze --budget smoke *args``,
    which must stop before any run: exit status 2, one line on stderr (returned), nothing
    written."""
    from dbc_book import results
    from dbc_book.__main__ import main

    monkeypatch.setattr(results, "run", lambda *a, **k: pytest.fail("a run started"))

    def reproduce(*args: str) -> str:
        with pytest.raises(SystemExit) as exc:
            main(["reproduce", "maze", "--budget", "smoke", "--results-dir", str(tmp_path),
                  *args])
        err = capsys.readouterr().err
        assert exc.value.code == 2 and len(err.splitlines()) == 1, err
        assert list(tmp_path.iterdir()) == []
        return err

    return reproduce


# ------------------------------------ small data and a results folder for the fault tests


@pytest.fixture(scope="module")
def demos() -> Demonstrations:
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(200, 6)).astype(np.float32)
    return Demonstrations(obs, np.tanh(obs[:, :2] - obs[:, 4:]), [100, 200])


@pytest.fixture(scope="module")
def guide(demos) -> DiffusionGuide:
    states, actions, obs_norm, act_norm = normalized_pairs(demos)
    g = DiffusionGuide(6, 2, width=16, depth=1)
    g.fit(states, actions, 5, 1e-3, 32, progress=False)
    g.obs_normalizer, g.action_normalizer = obs_norm, act_norm
    return g


@pytest.fixture
def stored(tmp_path) -> Path:
    """A verified stored pair of the benchmark (smoke budget) in a results folder."""
    directory = tmp_path / "results"
    df = pd.DataFrame([["benchmark", "fetch_push", "BC", "", 1, "success_rate", 50.0]],
                      columns=COLUMNS)
    config = results.get_experiment("benchmark").config.from_budget(results.get_budget("smoke"))
    provenance = {"config_hash": results.config_hash(config), "wall_seconds": 1.0,
                  "completed": [["fetch_push", "BC"]],
                  "runs": [{"task": "fetch_push", "method": "BC", "seed": 1}]}
    results.write_pair("benchmark", "smoke", df, provenance, directory)
    return directory
