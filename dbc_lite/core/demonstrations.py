"""Expert demonstrations and their normalization (book chapter "Behavioral cloning on
MAZE"): the container of state-action pairs grouped into episodes, the normalizer of the
authors' code, and :func:`normalized_pairs`, what the guide and the policy both train on.
The authors' published datasets are read by :mod:`dbc_lite.data`.
"""

from __future__ import annotations

import zipfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from dbc_lite import device
from dbc_lite.validate import DatasetError, InputError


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
        from dbc_lite.files import atomic_write  # saving sits beside the method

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

    @classmethod
    def from_saved(cls, stats: dict[str, torch.Tensor]) -> "Normalizer":
        """The normalizer whose :meth:`stats` a checkpoint saved."""
        return cls.from_stats(stats["mean"], stats["std"], stats.get("keep"))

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


def check_demonstrations(demos) -> None:
    """``demos`` is a :class:`Demonstrations` (which checks its own arrays)."""
    if not isinstance(demos, Demonstrations):
        raise InputError(f"demos must be dbc_lite.core.demonstrations.Demonstrations, got "
                         f"{type(demos).__name__}")
