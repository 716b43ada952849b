"""Read a local Minari dataset of a PointMaze task back as
:class:`~dbc_lite.core.demonstrations.Demonstrations` (book chapter 1, ``01_bc_maze``).

Remote datasets. With network access, Minari's D4RL PointMaze datasets can be fetched
with ``minari download D4RL/pointmaze/medium-v2`` (also ``medium-dense-v2``,
``umaze-v2``, ``large-v2``, ``open-v2`` and their ``-dense`` variants; the catalogue is
at minari.farama.org). ``D4RL/pointmaze/medium-v2`` was recorded in
``PointMaze_Medium-v3``, the maze of our MAZE task, and loads with
``load_minari("D4RL/pointmaze/medium-v2", task="maze")``. The mapping it needs, and
what the loader does about it:

* Coordinates: those datasets were recorded in gymnasium-robotics' PointMaze, so they
  are already in our frame (centred map, x along columns, y up). Only the authors'
  ``maze.pt``, recorded in D4RL's maze2d frame, needs :func:`dbc_lite.envs.d4rl_to_pointmaze`,
  which :func:`dbc_lite.data.load_official` applies.
* Maze layout: the loader compares the dataset's recorded ``maze_map`` with the task's
  and refuses a different one. ``D4RL/pointmaze/open-v2`` uses PointMaze's 3 x 5 open
  arena, not the 5 x 5 one of our ``open_maze``, and is refused for that task.
* Observations: the dict is flattened as the task does; ``achieved_goal`` is dropped
  (it repeats ``x, y``).
* Episode ends: those datasets were collected in a continuing PointMaze
  (``continuing_task=True``), where reaching the goal ends nothing; the collection
  marked the first success of each episode as a truncation, so episodes end on
  ``truncations``, not ``terminations``, and one episode may start where the previous
  one stopped. The loader takes Minari's episodes as they are. MAZE ends an episode on
  success within 600 steps: ``only_successes=True`` keeps only the episodes whose final
  observation is within 0.45 of the goal, at most 600 steps long, as our expert data
  are. Their actions come from Minari's waypoint controller (see the dataset's card),
  not our expert, and there are far more steps than in chapter 1's demonstrations.
* Rewards: ``medium-dense-v2`` was recorded in ``PointMaze_MediumDense-v3``, the same
  maze with a dense reward; the loader accepts it for ``maze`` (rewards are not read).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from dbc_lite.core.demonstrations import Demonstrations
from dbc_lite.envs import SUCCESS_DISTANCE, get_task
from dbc_book.minari_io.common import (GYM_IDS, SUPPORTED_TASKS, _datasets_root,
                                       _import_minari, _supported_task, _walls,
                                       flatten_obs_batch)


def _resolve(dataset: str | os.PathLike, root: str | os.PathLike | None) -> Path:
    """The ``data`` folder of a dataset given by path or by id."""
    p = Path(dataset)
    for candidate in (p / "data", p):
        if (candidate / "metadata.json").is_file():
            return candidate
    data = _datasets_root(root) / str(dataset) / "data"
    if (data / "metadata.json").is_file():
        return data
    raise FileNotFoundError(
        f"no Minari dataset at {p} nor at {data} (this function never downloads; with "
        f"network access run `minari download {dataset}` first)"
    )


def load_minari(
    dataset: str | os.PathLike,
    task: str | None = None,
    *,
    root: str | os.PathLike | None = None,
    only_successes: bool = False,
) -> Demonstrations:
    """Read a local Minari dataset of a PointMaze task as Demonstrations (chapter 1,
    ``01_bc_maze``).

    Each episode's dict observations are flattened as the task does,
    ``[observation, desired_goal]``; its final observation (Minari stores one more than
    there are actions) is dropped, and Minari's episodes become ``episode_ends``.

    Args:
        dataset: a dataset folder (the one holding ``data/``), or a Minari id looked up
            under ``root``.
        task: ``"maze"`` or ``"open_maze"``; by default the task whose environment the
            dataset records (see :data:`GYM_IDS`).
        root: the Minari datasets folder for an id; by default ``$MINARI_DATASETS_PATH``,
            else ``~/.minari/datasets``.
        only_successes: keep only the episodes that end as MAZE's do: their final
            observation within 0.45 of the goal, in at most the task's ``max_steps``
            actions (for D4RL PointMaze datasets; our own exports all pass).

    Raises:
        FileNotFoundError: no such local dataset (nothing is downloaded).
        ValueError: the dataset's environment is not the task's (or not a supported
            one), its maze layout differs, or its observation or action shapes do not
            match the task.
        ImportError: Minari is not installed.
    """
    minari, _ = _import_minari()
    if task is not None:
        _supported_task(task)
    ds = minari.MinariDataset(_resolve(dataset, root))
    task = _task_of(ds, task)
    t = get_task(task)
    _check_spaces(ds, t)
    obs, actions, ends, n = [], [], [], 0
    for o, a in _episodes(ds, t, only_successes):
        obs.append(o)
        actions.append(a)
        n += len(a)
        ends.append(n)
    if not ends:
        kept = " in episodes that end in success" if only_successes else ""
        raise ValueError(f"Minari dataset {ds.id!r} has no steps{kept}")
    return Demonstrations(np.concatenate(obs), np.concatenate(actions), np.array(ends))


def _task_of(ds, task: str | None) -> str:
    """The task a dataset's recorded environment and maze belong to (``task`` if given,
    checked against them)."""
    name, spec = ds.id, ds.env_spec
    if spec is None:
        if task is None:
            raise ValueError(
                f"Minari dataset {name!r} records no environment; pass task= one of "
                f"{list(SUPPORTED_TASKS)}"
            )
    else:
        by_gym_id = {g: k for k, ids in GYM_IDS.items() for g in ids}
        if task is None:
            if spec.id not in by_gym_id:
                raise ValueError(
                    f"Minari dataset {name!r} was recorded in {spec.id}, which no "
                    f"supported task uses (supported: {GYM_IDS})"
                )
            task = by_gym_id[spec.id]
        elif spec.id not in GYM_IDS[task]:
            raise ValueError(
                f"Minari dataset {name!r} was recorded in {spec.id}, but task {task!r} "
                f"is {' or '.join(GYM_IDS[task])}"
            )
    t = get_task(task)
    maze_map = spec.kwargs.get("maze_map") if spec is not None else None
    if maze_map is not None and _walls(maze_map) != _walls(t.maze_map):
        raise ValueError(
            f"Minari dataset {name!r} was recorded in a different maze layout from task "
            f"{task!r}'s: {_walls(maze_map)} vs {t.maze_map}"
        )
    return task


def _check_spaces(ds, t) -> None:
    """Raise ``ValueError`` unless the dataset's spaces flatten to the task's."""
    name, task = ds.id, t.id
    obs_space, act_space = ds.observation_space, ds.action_space
    keys = set(getattr(obs_space, "spaces", {}) or {})
    if not {"observation", "desired_goal"} <= keys:
        raise ValueError(
            f"task {task!r} needs dict observations with 'observation' and "
            f"'desired_goal'; Minari dataset {name!r} has {obs_space}"
        )
    flat = obs_space["observation"].shape[0] + obs_space["desired_goal"].shape[0]
    if flat != t.obs_dim or tuple(act_space.shape or ()) != (t.action_dim,):
        raise ValueError(
            f"task {task!r} has observations of size {t.obs_dim} and actions of shape "
            f"({t.action_dim},); Minari dataset {name!r} has [observation, desired_goal] "
            f"of size {flat} and actions of shape {act_space.shape}"
        )


def _episodes(ds, t, only_successes: bool):
    """Each kept episode's flattened observations (its final one dropped) and actions."""
    for ep in ds.iterate_episodes():
        a = np.asarray(ep.actions)
        o = flatten_obs_batch(ep.observations)
        if len(a) == 0:
            continue  # an episode without steps has no (observation, action) pair
        if len(o) != len(a) + 1:
            raise ValueError(
                f"episode {ep.id} of {ds.id!r} has {len(o)} observations for {len(a)} "
                "actions (Minari stores one more observation than actions)"
            )
        if only_successes and (len(a) > t.max_steps or np.linalg.norm(
                o[-1, 0:2] - o[-1, 4:6]) > SUCCESS_DISTANCE):
            continue
        yield o[:-1], a
