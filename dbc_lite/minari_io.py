"""Minari interop: write :class:`~dbc_lite.data.Demonstrations` as a local Minari dataset
and read a local Minari dataset back (book chapter 1, ``01_bc_maze``).

Minari (the Farama Foundation's format for offline RL datasets) is an optional extra:
``pip install -e ".[minari]"``. Nothing here downloads: :func:`load_minari` reads a
dataset that is already on disk.

The supported tasks are the PointMaze ones, ``maze`` and ``open_maze`` (see
:mod:`dbc_lite.envs`). Their gymnasium observation is a dict
``{observation: [x, y, vx, vy], achieved_goal: [x, y], desired_goal: [gx, gy]}``, which
the task flattens to ``[observation, desired_goal]`` (:func:`dbc_lite.envs.flatten_obs`).

What a round trip keeps and adds:

* Minari stores ``T + 1`` observations for an episode of ``T`` actions; ours store ``T``.
  :func:`export_minari` recomputes the missing final observation by one MuJoCo step of
  the task's physics from the episode's last state and action (a PointMaze observation
  is the whole state), and :func:`load_minari` drops each episode's final observation,
  so observations, actions and episode ends come back exactly.
* Rewards are PointMaze's sparse reward (1 within 0.45 of the goal, else 0), computed
  from the next observation. The last step of an episode is a termination when it ends
  within 0.45 of the goal (MAZE ends an episode there) and a truncation otherwise; no
  other step ends an episode.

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

import contextlib
import os
import shutil
import tempfile
import warnings
from pathlib import Path

import numpy as np

from dbc_lite.data import Demonstrations
from dbc_lite.envs import SUCCESS_DISTANCE, PointMazeBatch, Task, get_task, make_env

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
    root = _datasets_root(root)
    target = root / dataset_id
    if target.exists() and not overwrite:
        raise FileExistsError(f"{target} exists; pass overwrite=True to replace it")

    buffers = _episode_buffers(t, demos, EpisodeBuffer)
    if description is None:
        description = (
            f"{demos.n_episodes} episodes ({len(demos)} steps) of dbc_lite demonstrations "
            f"on the {task!r} task; each episode's final observation was recomputed by "
            "one MuJoCo step from its last state and action."
        )
    root.mkdir(parents=True, exist_ok=True)
    tmp = Path(tempfile.mkdtemp(dir=root, prefix=".dbc_lite-export-"))
    env = make_env(task)
    try:
        with _minari_datasets_path(tmp), warnings.catch_warnings():
            warnings.filterwarnings("ignore", message=r"`(code_permalink|author_email)`")
            minari.create_dataset_from_buffers(
                dataset_id, buffers, env=env, eval_env=env, author=author,
                algorithm_name=algorithm_name, description=description,
            )
        target.parent.mkdir(parents=True, exist_ok=True)
        namespace = parse_dataset_id(dataset_id)[0]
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
    finally:
        env.close()
        shutil.rmtree(tmp, ignore_errors=True)
    return target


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
    data_path = _resolve(dataset, root)
    ds = minari.MinariDataset(data_path)
    name = ds.id
    spec = ds.env_spec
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

    obs, actions, ends, n = [], [], [], 0
    for ep in ds.iterate_episodes():
        a = np.asarray(ep.actions)
        o = flatten_obs_batch(ep.observations)
        if len(a) == 0:
            continue  # an episode without steps has no (observation, action) pair
        if len(o) != len(a) + 1:
            raise ValueError(
                f"episode {ep.id} of {name!r} has {len(o)} observations for {len(a)} "
                "actions (Minari stores one more observation than actions)"
            )
        if only_successes and (len(a) > t.max_steps or np.linalg.norm(
                o[-1, 0:2] - o[-1, 4:6]) > SUCCESS_DISTANCE):
            continue
        obs.append(o[:-1])
        actions.append(a)
        n += len(a)
        ends.append(n)
    if not ends:
        kept = " in episodes that end in success" if only_successes else ""
        raise ValueError(f"Minari dataset {name!r} has no steps{kept}")
    return Demonstrations(np.concatenate(obs), np.concatenate(actions), np.array(ends))
