"""Shared fixtures of the dbc_lite unit tests.

The suite is sized for a 2-core laptop: torch is kept to one thread (on a shared, small
machine more threads only oversubscribe the cores), and the expert demonstrations that
several tests need are collected once per session.
"""

from __future__ import annotations

import os
from pathlib import Path

import pytest
import torch

torch.set_num_threads(1)

DEFAULT_OFFICIAL_DIR = Path(__file__).resolve().parents[2] / "shared/datasets/official-dbc"
# Read once, before any test's monkeypatching.
ENV_OFFICIAL_DIR = os.environ.get("DBC_LITE_DATA_DIR")


@pytest.fixture(scope="session")
def official_dir() -> Path:
    """Directory holding the authors' published datasets (maze.pt, ...).

    ``$DBC_LITE_DATA_DIR`` if set, else ``<repo>/../shared/datasets/official-dbc``; the
    test is skipped when neither holds maze.pt (tests never download).
    """
    candidates = []
    if ENV_OFFICIAL_DIR:
        candidates.append(Path(ENV_OFFICIAL_DIR))
    candidates.append(DEFAULT_OFFICIAL_DIR)
    for d in candidates:
        if (d / "maze.pt").is_file():
            return d
    pytest.skip(
        "the authors' datasets are not available: set DBC_LITE_DATA_DIR to a directory "
        f"holding maze.pt (looked in {[str(c) for c in candidates]})"
    )


@pytest.fixture(autouse=True)
def _no_ambient_data_dir(monkeypatch):
    """Tests choose their data directory and budget explicitly: no test may fall back
    to a download or to the caller's budget."""
    monkeypatch.delenv("DBC_LITE_DATA_DIR", raising=False)
    monkeypatch.delenv("DBC_LITE_BUDGET", raising=False)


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
