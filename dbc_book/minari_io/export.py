"""Write :class:`~dbc_lite.core.demonstrations.Demonstrations` as a local Minari dataset (book chapter 1,
``01_bc_maze``); what it adds to the data is in :mod:`dbc_book.minari_io`'s docstring."""

from __future__ import annotations

import os
import shutil
import tempfile
import warnings
from pathlib import Path

import numpy as np

from dbc_lite.core.demonstrations import Demonstrations
from dbc_lite.envs import SUCCESS_DISTANCE, PointMazeBatch, Task, make_env
from dbc_book.minari_io.common import (_datasets_root, _import_minari, _minari_datasets_path,
                                       _supported_task)


def _final_observations(task: Task, demos: Demonstrations) -> np.ndarray:
    """The observation after each episode's last action: one step of the task's physics
    (:class:`~dbc_lite.envs.PointMazeBatch`, which repeats ``PointMazeEnv.step``) from the
    episode's last state ``[x, y, vx, vy]`` and goal."""
    import mujoco

    last = demos.episode_ends - 1
    batch = PointMazeBatch(task.id, 1, maze_map=task.maze_map)
    finals = np.empty((len(last), task.obs_dim), dtype=np.float32)
    data = batch.data[0]
    for k, i in enumerate(last):
        mujoco.mj_resetData(batch.model, data)
        data.qpos[:] = demos.obs[i, 0:2]
        data.qvel[:] = demos.obs[i, 2:4]
        mujoco.mj_forward(batch.model, data)
        batch.goals[0] = demos.obs[i, 4:6]
        finals[k] = batch.step(np.array([0]), demos.actions[i : i + 1])[0][0]
    batch.close()
    return finals


def _episode_buffers(task: Task, demos: Demonstrations, EpisodeBuffer) -> list:
    finals = _final_observations(task, demos)
    starts = np.concatenate([[0], demos.episode_ends[:-1]])
    buffers = []
    for k, (s, e) in enumerate(zip(starts, demos.episode_ends)):
        obs = np.concatenate([demos.obs[s:e], finals[k : k + 1]]).astype(np.float64)
        pos, goal = obs[:, 0:2], obs[:, 4:6]
        reached = np.linalg.norm(pos[1:] - goal[1:], axis=1) <= SUCCESS_DISTANCE
        ends = np.zeros(e - s, dtype=bool)
        ends[-1] = True
        buffers.append(EpisodeBuffer(
            id=k,
            observations={"observation": obs[:, 0:4], "achieved_goal": pos.copy(),
                          "desired_goal": goal.copy()},
            actions=demos.actions[s:e].copy(),
            rewards=reached.astype(np.float64),
            terminations=ends & reached[-1],
            truncations=ends & (not reached[-1]),
        ))
    return buffers


def export_minari(
    demos: Demonstrations,
    dataset_id: str,
    task: str = "maze",
    *,
    root: str | os.PathLike | None = None,
    author: str = "dbc_lite",
    algorithm_name: str = "dbc_lite demonstrations",
    description: str | None = None,
    overwrite: bool = False,
) -> Path:
    """Write demonstrations as a local Minari dataset (chapter 1, ``01_bc_maze``).

    Works for our expert data (:func:`dbc_lite.experts.collect`) and for the authors'
    ``maze.pt`` as :func:`dbc_lite.data.load_official` returns it (already in
    PointMaze's frame). The dataset records the task's environment (id, maze layout,
    episode limit), its dict observation space and action space; see the module
    docstring for the final observations, rewards and episode ends it adds.

    The dataset is built in a temporary folder inside ``root`` and renamed into place,
    so a failure leaves nothing half-written.

    Args:
        demos: the demonstrations.
        dataset_id: a Minari id, ``[namespace/]name-v<version>``, e.g.
            ``"dbc-lite/maze-expert-v0"``.
        task: a PointMaze task, ``"maze"`` or ``"open_maze"``.
        root: the Minari datasets folder to write into; by default
            ``$MINARI_DATASETS_PATH``, else Minari's own ``~/.minari/datasets`` (where
            ``minari.load_dataset`` looks).
        author: stored in the dataset's metadata.
        algorithm_name: stored in the dataset's metadata.
        description: stored in the dataset's metadata; a default one says where the
            data comes from and how the final observations were made.
        overwrite: replace an existing dataset with the same id.

    Returns:
        The dataset's folder, ``root / dataset_id``.

    Raises:
        ValueError: an unsupported task, shapes that do not match the task, actions
            outside the task's ``[-1, 1]`` box, or a malformed id.
        FileExistsError: the dataset exists and ``overwrite`` is false.
        ImportError: Minari is not installed.
    """
    minari, EpisodeBuffer = _import_minari()
    from minari.dataset.minari_dataset import parse_dataset_id

    t = _check_export(demos, task, dataset_id, parse_dataset_id)
    root = _datasets_root(root)
    target = root / dataset_id
    if target.exists() and not overwrite:
        raise FileExistsError(f"{target} exists; pass overwrite=True to replace it")

    buffers = _episode_buffers(t, demos, EpisodeBuffer)
    if description is None:
        description = _default_description(demos, task)
    _write(minari, buffers, task, root, target, dataset_id, parse_dataset_id(dataset_id)[0],
           author=author, algorithm_name=algorithm_name, description=description)
    return target


def _default_description(demos: Demonstrations, task: str) -> str:
    return (f"{demos.n_episodes} episodes ({len(demos)} steps) of dbc_lite demonstrations "
            f"on the {task!r} task; each episode's final observation was recomputed by "
            "one MuJoCo step from its last state and action.")


def _write(minari, buffers: list, task: str, root: Path, target: Path, dataset_id: str,
           namespace: str | None, **metadata) -> None:
    """Build the dataset in a temporary folder inside ``root``, then rename it into place:
    a failure leaves nothing half-written."""
    root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=root, prefix=".dbc_lite-export-"))
    env = make_env(task)
    try:
        with _minari_datasets_path(tmp), warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=r"`(code_permalink|author_email)`")
            minari.create_dataset_from_buffers(dataset_id, buffers, env=env, eval_env=env,
                                               **metadata)
        _move_into_place(tmp, root, target, namespace, dataset_id)
    finally:
        env.close()
        shutil.rmtree(tmp, ignore_errors=True)


def _check_export(demos: Demonstrations, task: str, dataset_id: str, parse_dataset_id
                  ) -> Task:
    """The task, after checking the demonstrations fit it and the id is a Minari id."""
    t = _supported_task(task)
    if not isinstance(demos, Demonstrations):
        raise ValueError(f"export_minari needs Demonstrations, got {type(demos).__name__}")
    if demos.obs.shape[1] != t.obs_dim or demos.actions.shape[1] != t.action_dim:
        raise ValueError(
            f"task {task!r} has observations of size {t.obs_dim} and actions of size "
            f"{t.action_dim}; the demonstrations have {demos.obs.shape[1]} and "
            f"{demos.actions.shape[1]}"
        )
    if np.abs(demos.actions).max() > 1.0:
        raise ValueError(
            f"task {task!r} takes actions in [-1, 1]; the demonstrations reach "
            f"{np.abs(demos.actions).max():.3g}"
        )
    try:
        parse_dataset_id(dataset_id)
    except Exception as e:
        raise ValueError(f"{dataset_id!r} is not a Minari dataset id ({e})") from e
    if Path(dataset_id).is_absolute() or ".." in Path(dataset_id).parts:
        raise ValueError(f"{dataset_id!r} is not a Minari dataset id (a path, not a name)")
    return t


def _move_into_place(tmp: Path, root: Path, target: Path, namespace: str | None,
                     dataset_id: str) -> None:
    """Rename the dataset built in ``tmp`` to ``target`` (swapping out an old one, and
    putting it back if the rename fails), with its namespace's metadata file."""
    target.parent.mkdir(parents=True, exist_ok=True)
    if namespace is not None:  # Minari keeps a metadata file per namespace
        meta = Path(namespace) / "namespace_metadata.json"
        if (tmp / meta).exists() and not (root / meta).exists():
            os.replace(tmp / meta, root / meta)
    if target.exists():  # overwrite: swap the old one out, then delete it
        old = tmp / ".replaced"
        os.replace(target, old)
        try:
            os.replace(tmp / dataset_id, target)
        except BaseException:
            os.replace(old, target)  # put the old dataset back
            raise
    else:
        os.replace(tmp / dataset_id, target)
