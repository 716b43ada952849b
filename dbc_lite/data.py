"""Expert demonstrations: container, validation, normalizer, save/load, and the
authors' published datasets (book chapter "Behavioral cloning on MAZE").
"""

from __future__ import annotations

import hashlib
import os
import urllib.error
import urllib.request
import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from dbc_lite import device
from dbc_lite.files import atomic_write, staged
from dbc_lite.errors import InputError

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
    # MLPDiffusion (dbc_lite.guides.authors_dm reads it), from data/dm/trained_models/.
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


class DatasetError(ValueError):
    """A dataset file is missing, corrupt, or not what it claims to be."""


@dataclass
class Demonstrations:
    """Expert state-action pairs grouped into episodes.

    Attributes:
        obs: ``(N, obs_dim)`` float32 observations (state and goal).
        actions: ``(N, action_dim)`` float32 expert actions.
        episode_ends: ``(n_episodes,)`` exclusive end index of each episode, increasing,
            the last equal to ``N``.
    """

    obs: np.ndarray
    actions: np.ndarray
    episode_ends: np.ndarray

    def __post_init__(self) -> None:
        self.obs = np.asarray(self.obs, dtype=np.float32)
        self.actions = np.asarray(self.actions, dtype=np.float32)
        ends = np.asarray(self.episode_ends)
        if ends.dtype.kind not in "iu" and not (
                ends.dtype.kind == "f" and np.isfinite(ends).all() and (ends == np.round(ends)).all()):
            raise InputError(f"episode_ends must be integer indices, got dtype {ends.dtype} "
                             f"with values {ends.ravel()[:5].tolist()}...: a fraction would be "
                             "truncated silently")
        self.episode_ends = ends.astype(np.int64)
        if self.obs.ndim != 2 or self.actions.ndim != 2:
            raise InputError(
                f"obs and actions must be 2-D (N, dim); got shapes {self.obs.shape} "
                f"and {self.actions.shape}"
            )
        if len(self.obs) != len(self.actions):
            raise InputError(
                f"obs has {len(self.obs)} rows but actions has {len(self.actions)}"
            )
        if len(self.obs) == 0:
            raise InputError("demonstrations are empty: obs and actions have 0 rows")
        for name, x in (("obs", self.obs), ("actions", self.actions)):
            if not np.isfinite(x).all():
                raise InputError(f"{name} contains NaN or infinite values")
        ends = self.episode_ends
        if ends.ndim != 1 or len(ends) == 0 or ends[-1] != len(self.obs) or (
            np.diff(ends, prepend=0) <= 0
        ).any():
            raise InputError(
                "episode_ends must be increasing positive indices ending at N="
                f"{len(self.obs)}; got {ends[:5]}...{ends[-3:]}"
            )

    def __len__(self) -> int:
        return len(self.obs)

    @property
    def n_episodes(self) -> int:
        return len(self.episode_ends)

    def episodes(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The demonstrations split into ``(obs, actions)`` per episode."""
        starts = np.concatenate([[0], self.episode_ends[:-1]])
        return [(self.obs[s:e], self.actions[s:e]) for s, e in zip(starts, self.episode_ends)]

    def first(self, n_episodes: int) -> "Demonstrations":
        """The first ``n_episodes`` whole episodes (book chapter "Where DBC helps": the
        smaller data sets are prefixes of one collection, so each contains the next
        smaller one).

        Raises:
            InputError: ``n_episodes`` is not an integer from 1 to :attr:`n_episodes`.
        """
        if isinstance(n_episodes, bool) or not isinstance(n_episodes, (int, np.integer)) or \
                not 1 <= n_episodes <= self.n_episodes:
            raise InputError(f"n_episodes must be an integer from 1 to {self.n_episodes} (the "
                             f"episodes these demonstrations hold), got {n_episodes!r}")
        end = int(self.episode_ends[n_episodes - 1])
        return Demonstrations(self.obs[:end], self.actions[:end],
                              self.episode_ends[:n_episodes])

    def save(self, path: str | Path) -> None:
        """Write an ``.npz`` file atomically (a temporary file, then a rename)."""
        atomic_write(path, lambda f: np.savez(f, obs=self.obs, actions=self.actions,
                                              episode_ends=self.episode_ends))

    @classmethod
    def load(cls, path: str | Path) -> "Demonstrations":
        """Read a file written by :meth:`save`.

        Raises:
            DatasetError: the file is missing, not an ``.npz`` file, or lacks the arrays
                ``obs``, ``actions`` and ``episode_ends``; InputError: its arrays are not
                valid demonstrations.
        """
        path = Path(path)
        if not path.is_file():
            raise DatasetError(f"{path} does not exist (Demonstrations.load needs a file "
                               "written by Demonstrations.save)")
        try:
            with np.load(path, allow_pickle=False) as z:
                if not hasattr(z, "files"):
                    raise DatasetError(f"{path} holds one array, not demonstrations")
                missing = sorted({"obs", "actions", "episode_ends"} - set(z.files))
                if missing:
                    raise DatasetError(f"{path} is not a demonstrations file: it lacks the "
                                       f"arrays {missing} (it has {sorted(z.files)})")
                obs, actions, ends = z["obs"], z["actions"], z["episode_ends"]
        except (OSError, ValueError, EOFError, zipfile.BadZipFile) as e:
            if isinstance(e, DatasetError):
                raise
            raise DatasetError(f"{path} is not a demonstrations file written by "
                               "Demonstrations.save (an .npz file of the arrays obs, "
                               f"actions, episode_ends): numpy cannot read it "
                               f"({type(e).__name__})") from None
        return cls(obs, actions, ends)


class Normalizer:
    """``(x - mean) / (std + 1e-8)`` clamped to ±10, as in the authors' code.

    A dimension of (near-)constant data would otherwise map float32 rounding to ±10: with
    ``min_std`` set, dimensions whose standard deviation is below it are zeroed, as the
    authors zero those of zero spread (``_norm_state`` in ``rl-toolkit/rlf/algos/il/dbc.py``
    of NTURobotLearningLab/DBC; :data:`dbc_lite.protocols.MIN_STD` states our threshold).

    Args:
        x: ``(N, dim)`` data to take the mean and standard deviation from.
        min_std: the threshold (``None``: no dimension is zeroed, as under the book's
            first protocol, ``dbc-lite-v1``).
    """

    CLAMP = 10.0
    EPS = 1e-8

    def __init__(self, x: np.ndarray | torch.Tensor, min_std: float | None = None):
        x = torch.as_tensor(np.asarray(x), dtype=torch.float32)
        if x.ndim != 2 or len(x) < 2:
            raise InputError(f"a Normalizer needs (N >= 2, dim) data, got shape {tuple(x.shape)}")
        self.mean = x.mean(0)
        self.std = x.std(0)
        # Float64 statistics for the test of spread: float32 rounding is what it guards against.
        std64 = torch.as_tensor(np.asarray(x, dtype=np.float64)).std(0)
        self.keep = None if min_std is None else (std64 >= min_std).to(torch.float32)

    @classmethod
    def from_stats(cls, mean: torch.Tensor, std: torch.Tensor,
                   keep: torch.Tensor | None = None) -> "Normalizer":
        """A normalizer with a known mean and standard deviation (a saved model's), and
        the mask of its kept dimensions when it zeroes some."""
        norm = cls.__new__(cls)
        norm.mean = torch.as_tensor(mean, dtype=torch.float32).clone()
        norm.std = torch.as_tensor(std, dtype=torch.float32).clone()
        norm.keep = None if keep is None else torch.as_tensor(keep, dtype=torch.float32).clone()
        return norm

    def stats(self) -> dict[str, torch.Tensor]:
        """``{"mean", "std"}`` (and ``"keep"`` when it zeroes dimensions), what
        :meth:`from_stats` takes (for checkpoints)."""
        out = {"mean": self.mean.clone(), "std": self.std.clone()}
        if self.keep is not None:
            out["keep"] = self.keep.clone()
        return out

    def normalize(self, x: torch.Tensor) -> torch.Tensor:
        z = ((x - self.mean) / (self.std + self.EPS)).clamp(-self.CLAMP, self.CLAMP)
        return z if self.keep is None else z * self.keep

    def denormalize(self, x: torch.Tensor) -> torch.Tensor:
        return x * (self.std + self.EPS) + self.mean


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


def normalized_pairs(
    demos: Demonstrations, min_std: float | None = None,
) -> tuple[torch.Tensor, torch.Tensor, Normalizer, Normalizer]:
    """Normalized ``(states, actions)`` of the demonstrations and their two normalizers.

    The guide and the policy both call this, so they see the same normalization;
    ``min_std`` zeroes the states' near-constant dimensions (:class:`Normalizer`). The
    normalizers stay on the CPU, at the boundary with NumPy; the pairs are normalized there
    and then placed on the current device (:mod:`dbc_lite.device`).
    """
    obs_norm, act_norm = Normalizer(demos.obs, min_std), Normalizer(demos.actions)
    states = obs_norm.normalize(torch.as_tensor(demos.obs))
    actions = act_norm.normalize(torch.as_tensor(demos.actions))
    on = device.current()
    return states.to(on), actions.to(on), obs_norm, act_norm
