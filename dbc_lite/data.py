"""The authors' published datasets (book chapter "Behavioral cloning on MAZE"): where they
are, their checksums, the verified download, and :func:`load_official`, which reads one as
:class:`~dbc_lite.core.demonstrations.Demonstrations`.
"""

from __future__ import annotations

import hashlib
import os
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import torch

from dbc_lite.core.demonstrations import Demonstrations
from dbc_lite.validate import DatasetError
from dbc_lite.files import staged

DATA_DIR_ENV = "DBC_LITE_DATA_DIR"
CACHE_DIR = Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "dbc_lite"

# The demonstrations published with the authors' code (commit 72fd19c, expert_datasets/).
OFFICIAL_URL = (
    "https://github.com/NTURobotLearningLab/DBC/raw/"
    "72fd19c9ce8ec27b4ab9ee6dfc65f72670bd570f/expert_datasets/{name}.pt"
)
OFFICIAL_SHA256 = {
    "maze": "12d5ea4cf12cde783302b8e581cee259c1e20eb2a9b5d1d5c7f01289947ac6ca",
    "walker": "2da47af2407ecf8ea02cd5869e66823273fe2fccb77006b339d7e7026a0a9be5",
    "halfcheetah": "749db866cbb6778e4ce83b49441297f7f6a05e779c6fd6558b2558dd8bdc9ff0",
    # Not demonstrations: the authors' trained MAZE diffusion model, a state_dict of their
    # MLPDiffusion (dbc_book.authors_ddpm reads it), from data/dm/trained_models/.
    "maze_ddpm": "8a220c8ec85ca3e96174f7d9a3f65fee943a106936c433354fc5c28aba0af3fb",
}
# The files published outside expert_datasets/, by their folder in the same commit.
OFFICIAL_FOLDERS = {"maze_ddpm": "data/dm/trained_models"}


def official_url(name: str) -> str:
    """Where the authors' ``<name>.pt`` is published (their repository, commit 72fd19c)."""
    folder = OFFICIAL_FOLDERS.get(name)
    if folder is None:
        return OFFICIAL_URL.format(name=name)
    return OFFICIAL_URL.replace("expert_datasets", folder).format(name=name)


def sha256_of(path: str | Path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def official_path(name: str, data_dir: str | Path | None = None) -> Path:
    """Path of a verified copy of one of the authors' datasets.

    Looks in ``data_dir`` or ``$DBC_LITE_DATA_DIR`` when given (tests and CI point it at
    a local copy), otherwise downloads into ``~/.cache/dbc_lite``. The sha256 is checked
    before use; a download that fails the check is deleted, never cached.

    Raises:
        ValueError: unknown dataset name.
        DatasetError: file missing from the local directory, or checksum mismatch.
    """
    if name not in OFFICIAL_SHA256:
        raise ValueError(f"unknown official dataset {name!r}; known: {sorted(OFFICIAL_SHA256)}")
    expected = OFFICIAL_SHA256[name]
    data_dir = data_dir or os.environ.get(DATA_DIR_ENV)
    if data_dir:
        path = Path(data_dir) / f"{name}.pt"
        if not path.exists():
            raise DatasetError(
                f"{path} does not exist (the folder is set by {DATA_DIR_ENV} or data_dir); "
                f"put the authors' {name}.pt there (from {official_url(name)}), "
                f"or unset {DATA_DIR_ENV} to download it into {CACHE_DIR}")
        actual = sha256_of(path)
        if actual != expected:
            raise DatasetError(
                f"{path} has sha256 {actual}, expected {expected}: the file is corrupt or "
                "not the authors' dataset"
            )
        return path
    path = CACHE_DIR / f"{name}.pt"
    if path.exists() and sha256_of(path) == expected:
        return path
    _download(name, path, expected)
    return path


def _download(name: str, path: Path, expected: str) -> None:
    """Download the authors' ``<name>.pt`` to ``path``, checking its sha256; on any
    failure nothing is left behind (no partial file, no folder this call created).

    Raises:
        DatasetError: no network, an HTTP error, or a checksum mismatch, naming the URL,
            ``DBC_LITE_DATA_DIR`` and where the file can be put by hand.
    """
    url = official_url(name)
    created = [d for d in (path.parent, *path.parent.parents) if not d.exists()]
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = None
    try:
        with urllib.request.urlopen(url, timeout=60) as response:
            tmp = staged(path, lambda f: _copy(response, f))
        actual = sha256_of(tmp)
        if actual != expected:
            raise DatasetError(f"downloaded {name}.pt from {url} has sha256 {actual}, "
                               f"expected {expected}; not cached")
        os.replace(tmp, path)
    except (urllib.error.URLError, OSError) as e:
        reason = getattr(e, "reason", None) or e
        raise DatasetError(
            f"could not download {name}.pt from {url} ({reason}); without network, put "
            f"the authors' {name}.pt (from {url}) in a folder "
            f"and set {DATA_DIR_ENV} to it, or copy it to {path}") from None
    finally:
        if tmp is not None:
            tmp.unlink(missing_ok=True)
        for d in created:  # innermost first: only folders this call made, if still empty
            if d.is_dir() and not any(d.iterdir()):
                d.rmdir()


def _copy(source, f, chunk: int = 1 << 20) -> None:
    for block in iter(lambda: source.read(chunk), b""):
        f.write(block)


def load_official(name: str, data_dir: str | Path | None = None,
                  d4rl_offset: float = 0.0) -> Demonstrations:
    """Load one of the authors' datasets as :class:`Demonstrations`.

    ``maze`` is converted from D4RL's maze2d frame to PointMaze's
    (:func:`dbc_lite.envs.d4rl_to_pointmaze`, with the particle's ``d4rl_offset``), so
    that it can be used in our MAZE.
    """
    from dbc_lite.envs import d4rl_to_pointmaze  # data does not otherwise need envs

    raw = torch.load(official_path(name, data_dir), weights_only=True)
    missing = {"obs", "actions", "done"} - set(raw)
    if missing:
        raise DatasetError(f"{name}.pt lacks the keys {sorted(missing)}")
    obs, actions = raw["obs"].numpy(), raw["actions"].numpy()
    ends = np.flatnonzero(raw["done"].numpy() > 0.5) + 1
    if len(ends) == 0 or ends[-1] != len(obs):
        ends = np.append(ends, len(obs))
    if name == "maze":
        obs, actions = d4rl_to_pointmaze(obs, actions, offset=d4rl_offset)
    return Demonstrations(obs, actions, ends)


