"""What export and load share: the supported tasks, their gymnasium ids, Minari's import
and datasets folder, and the flattening of PointMaze's dict observations (book chapter
1, ``01_bc_maze``)."""

from __future__ import annotations

import contextlib
import os
from pathlib import Path

import numpy as np

from dbc_lite.envs import Task, get_task

SUPPORTED_TASKS: tuple[str, ...] = ("maze", "open_maze")
# The gymnasium ids whose datasets a task reads: its own and the dense-reward variant of
# the same maze (rewards are not used by behavioral cloning).
GYM_IDS: dict[str, tuple[str, ...]] = {
    "maze": ("PointMaze_Medium-v3", "PointMaze_MediumDense-v3"),
    "open_maze": ("PointMaze_Open-v3", "PointMaze_OpenDense-v3"),
}
INSTALL_HINT = 'Minari is an optional extra: pip install -e ".[minari]"'


def _import_minari():
    try:
        import minari  # noqa: F401
        from minari.data_collector import EpisodeBuffer
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError(f"{INSTALL_HINT} ({e})") from e
    return minari, EpisodeBuffer


def _supported_task(task_id: str) -> Task:
    if task_id not in SUPPORTED_TASKS:
        raise ValueError(
            f"Minari interop supports the tasks {list(SUPPORTED_TASKS)} (PointMaze, dict "
            f"observations); got {task_id!r}"
        )
    return get_task(task_id)


def _datasets_root(root: str | os.PathLike | None) -> Path:
    """``root``, else ``$MINARI_DATASETS_PATH``, else Minari's ``~/.minari/datasets``."""
    if root is not None:
        return Path(root)
    env = os.environ.get("MINARI_DATASETS_PATH")
    if env:
        return Path(env)
    return Path.home() / ".minari" / "datasets"


@contextlib.contextmanager
def _minari_datasets_path(path: Path):
    """Point Minari at ``path`` for the duration of the block (Minari reads the variable
    on every call), then restore the caller's setting."""
    old = os.environ.get("MINARI_DATASETS_PATH")
    os.environ["MINARI_DATASETS_PATH"] = str(path)
    try:
        yield
    finally:
        if old is None:
            os.environ.pop("MINARI_DATASETS_PATH", None)
        else:
            os.environ["MINARI_DATASETS_PATH"] = old


def _walls(maze_map) -> list[list[int]]:
    """A maze layout as walls (1) and free cells (0); PointMaze also allows markers such
    as ``"g"`` (goal) and ``"r"`` (reset) in free cells."""
    return [[1 if c == 1 else 0 for c in row] for row in maze_map]


def flatten_obs_batch(obs: dict) -> np.ndarray:
    """:func:`dbc_lite.envs.flatten_obs` for a batch: ``(T, ...)`` arrays of a dict
    observation -> ``(T, obs_dim)`` float32 ``[observation, desired_goal]``."""
    return np.concatenate(
        [np.asarray(obs["observation"]), np.asarray(obs["desired_goal"])], axis=1
    ).astype(np.float32)
