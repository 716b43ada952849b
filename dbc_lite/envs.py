"""The tasks: how to build each environment, flatten its observation and score it.

MAZE (book chapter "Behavioral cloning on MAZE") is gymnasium-robotics'
``PointMaze_Medium-v3`` with ``continuing_task=False``: a point mass pushed by a 2-D force
in [-1, 1]^2 must reach a goal; an episode ends on success (distance <= 0.45) or after
600 steps. The policy sees ``[x, y, vx, vy, goal_x, goal_y]``. :class:`PointMazeBatch`
steps many copies of its MuJoCo model as ``PointMazeEnv.step`` does (a test checks it
step for step), so that evaluation calls the policy once per step for all episodes.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field

import contextlib
import io

import gymnasium as gym
import mujoco
import numpy as np

# Importing gymnasium_robotics registers the PointMaze ids with gymnasium. It prints a
# notice about Adroit envs (unused here) to stderr, which would clutter every notebook.
with contextlib.redirect_stderr(io.StringIO()):
    import gymnasium_robotics  # noqa: F401
from gymnasium_robotics.envs.maze import maps

SUCCESS_DISTANCE = 0.45  # PointMaze's own threshold (maze_v4.compute_terminated)
VELOCITY_LIMIT = 5.0  # PointEnv._clip_velocity

MEDIUM_MAZE: list[list[int]] = [list(row) for row in maps.MEDIUM_MAZE]
# D4RL's maze2d-open is a 5x5 free area inside walls (paper Section 5.4).
OPEN_MAZE: list[list[int]] = (
    [[1] * 7] + [[1, 0, 0, 0, 0, 0, 1] for _ in range(5)] + [[1] * 7]
)


@dataclass(frozen=True)
class Task:
    """A task of the book: its id (``"maze"``), the gymnasium id it is built from, the
    sizes of its flattened observation (state and goal) and action, its step limit, its
    metric (``"success_rate"`` or ``"return"``) and, for a maze, its layout (1 wall)."""

    id: str
    gym_id: str
    obs_dim: int
    action_dim: int
    max_steps: int
    metric: str
    maze_map: list[list[int]] | None = field(default=None, compare=False)


TASKS: dict[str, Task] = {
    "maze": Task("maze", "PointMaze_Medium-v3", 6, 2, 600, "success_rate", MEDIUM_MAZE),
    "open_maze": Task("open_maze", "PointMaze_Open-v3", 6, 2, 300, "success_rate", OPEN_MAZE),
}


def get_task(task_id: str) -> Task:
    """Return the task with this id.

    Raises:
        ValueError: for an unknown id, naming the known ones.
    """
    if task_id not in TASKS:
        raise ValueError(f"unknown task {task_id!r}; known tasks: {sorted(TASKS)}")
    return TASKS[task_id]


def make_env(task_id: str, maze_map: list[list[int]] | None = None, **kwargs) -> gym.Env:
    """Build the gymnasium environment of a task (episodes end on success).

    Args:
        task_id: a key of :data:`TASKS`.
        maze_map: a custom maze layout replacing the task's own.
        **kwargs: passed to ``gym.make``.
    """
    task = get_task(task_id)
    if task.maze_map is None:  # the Table 1 tasks (end of this module)
        return make_benchmark_env(task, **kwargs)
    kwargs.setdefault("continuing_task", False)
    kwargs.setdefault("max_episode_steps", task.max_steps)
    env = gym.make(task.gym_id, maze_map=maze_map or task.maze_map, **kwargs)
    # gymnasium-robotics writes the generated maze XML to a temporary file per env.
    path = getattr(env.unwrapped, "tmp_xml_file_path", None)
    if path and os.path.exists(path):
        os.remove(path)
    return env


def flatten_obs(obs: dict) -> np.ndarray:
    """``{observation, desired_goal, ...}`` -> ``[observation, desired_goal]`` (float32)."""
    return np.concatenate([obs["observation"], obs["desired_goal"]]).astype(np.float32)


def maze_cell_to_xy(maze_map: list[list[int]], row: int, col: int) -> np.ndarray:
    """Centre of cell (row, col) in PointMaze's frame (x along columns, y up)."""
    n_rows, n_cols = len(maze_map), len(maze_map[0])
    return np.array([col + 0.5 - n_cols / 2, n_rows / 2 - (row + 0.5)])


def maze_xy_to_cell(maze_map: list[list[int]], xy: np.ndarray) -> tuple[int, int]:
    """The (row, col) cell that contains the point ``xy``."""
    n_rows, n_cols = len(maze_map), len(maze_map[0])
    col = int(np.floor(xy[0] + n_cols / 2))
    row = int(np.floor(n_rows / 2 - xy[1]))
    return row, col


def d4rl_to_pointmaze(
    obs: np.ndarray, actions: np.ndarray, maze_map: list[list[int]] = MEDIUM_MAZE,
    offset: float = 0.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Map D4RL maze2d observations ``[x, y, vx, vy, gx, gy]`` and actions to PointMaze.

    D4RL puts cell (row i, column j) at (x, y) = (i, j); PointMaze centres the n x m map,
    x along columns, y up: ``x_gym = y_d4rl - (m - 1) / 2``, ``y_gym = (n - 1) / 2 -
    x_d4rl``; velocities, goals and actions rotate alike. ``offset`` is added to positions
    and goals first: D4RL's particle body sits 0.2 from its joint in the walls' frame
    (``d4rl/d4rl/pointmaze/maze_model.py`` in NTURobotLearningLab/DBC), ``0`` maps as
    the book's first protocol does.
    """
    n_rows, n_cols = len(maze_map), len(maze_map[0])
    obs = np.asarray(obs, dtype=np.float32)
    if offset:
        obs = obs.copy()
        obs[:, [0, 1, 4, 5]] += np.float32(offset)
    actions = np.asarray(actions, dtype=np.float32)
    out = np.empty_like(obs)
    out[:, 0] = obs[:, 1] - (n_cols - 1) / 2
    out[:, 1] = (n_rows - 1) / 2 - obs[:, 0]
    out[:, 2] = obs[:, 3]
    out[:, 3] = -obs[:, 2]
    out[:, 4] = obs[:, 5] - (n_cols - 1) / 2
    out[:, 5] = (n_rows - 1) / 2 - obs[:, 4]
    act = np.stack([actions[:, 1], -actions[:, 0]], axis=1)
    return out, act


# The reset envs of PointMazeBatch, by task and layout. Building one compiles its MuJoCo
# model from XML (0.15 s: chapter "Generalization" evaluates 40 policy-region pairs), and
# every reset the batch does is seeded, so a reused env resets as a fresh one would.
_RESET_ENVS: dict[tuple, gym.Env] = {}
_RESET_ENVS_KEPT = 8  # at most this many layouts at once (about 12 MB each)


def _reset_env(task_id: str, maze_map: list[list[int]] | None) -> gym.Env:
    key = (task_id, None if maze_map is None else tuple(map(tuple, maze_map)))
    if key not in _RESET_ENVS:
        if len(_RESET_ENVS) >= _RESET_ENVS_KEPT:
            _RESET_ENVS.pop(next(iter(_RESET_ENVS))).close()  # the oldest
        _RESET_ENVS[key] = make_env(task_id, maze_map=maze_map).unwrapped
    return _RESET_ENVS[key]


class PointMazeBatch:
    """``n`` PointMaze episodes stepped together, for batched policy calls.

    One shared gymnasium ``PointMazeEnv`` performs the seeded resets (a slot reset with
    seed ``s`` starts as ``env.reset(seed=s)`` would); each of the ``n`` slots owns an
    ``MjData`` of the same MuJoCo model, stepped without the wrappers' overhead (a
    gymnasium env per slot would cost about 12 MB each).
    """

    def __init__(self, task_id: str, n: int, maze_map: list[list[int]] | None = None,
                 success_distance: float = SUCCESS_DISTANCE):
        if n < 1:
            raise ValueError(f"PointMazeBatch needs n >= 1 slots, got {n}")
        self.task = get_task(task_id)
        self.env = _reset_env(task_id, maze_map)
        self.model = self.env.point_env.model
        self.data = [mujoco.MjData(self.model) for _ in range(n)]
        self.n = n
        self.goals = np.zeros((n, 2))
        self.success_distance = success_distance

    def reset_slot(self, i: int, seed: int, options: dict | None = None) -> np.ndarray:
        """Reset slot ``i`` exactly as ``env.reset(seed=seed, options=options)``."""
        obs, _ = self.env.reset(seed=seed, options=options)
        source, data = self.env.point_env.data, self.data[i]
        # What MujocoEnv.reset does: reset the data, set the state, run mj_forward.
        mujoco.mj_resetData(self.model, data)
        data.qpos[:] = source.qpos
        data.qvel[:] = source.qvel
        mujoco.mj_forward(self.model, data)
        self.goals[i] = obs["desired_goal"]
        return self.observe(i)

    def set_goal(self, i: int, goal: np.ndarray) -> np.ndarray:
        """Move slot ``i``'s goal (for goal regions that are not maze cells)."""
        self.goals[i] = np.asarray(goal, dtype=np.float64)
        return self.observe(i)

    def set_position(self, i: int, xy: np.ndarray, velocity: np.ndarray | None = None
                     ) -> np.ndarray:
        """Place slot ``i``'s point mass at ``xy``, at rest or with ``velocity``."""
        data = self.data[i]
        data.qpos[:2] = xy
        data.qvel[:] = 0.0 if velocity is None else velocity
        mujoco.mj_forward(self.model, data)
        return self.observe(i)

    def observe(self, i: int) -> np.ndarray:
        """The flattened observation of slot ``i``."""
        data = self.data[i]
        return np.concatenate([data.qpos, data.qvel, self.goals[i]]).astype(np.float32)

    def step(self, slots: np.ndarray, actions: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Step the given slots with their actions.

        Returns:
            ``(obs, success)`` for those slots: flattened observations and whether each
            is within ``success_distance`` (:data:`SUCCESS_DISTANCE` unless given) of its
            goal.
        """
        actions = np.clip(np.asarray(actions, dtype=np.float64), -1.0, 1.0)
        obs = np.empty((len(slots), self.task.obs_dim), dtype=np.float32)
        model = self.model
        for k, i in enumerate(slots):
            data = self.data[i]
            # PointEnv.step: clip the velocity, then step. (Its set_state also runs
            # mj_forward; mj_step recomputes everything that would change, and a test
            # checks that the trajectories are bit-identical without it.)
            np.clip(data.qvel, -VELOCITY_LIMIT, VELOCITY_LIMIT, out=data.qvel)
            data.ctrl[:] = actions[k]
            mujoco.mj_step(model, data)
            obs[k, :2] = data.qpos
            obs[k, 2:4] = data.qvel
            obs[k, 4:] = self.goals[i]
        success = (np.linalg.norm(obs[:, :2] - self.goals[slots], axis=1)
                   <= self.success_distance)
        return obs, success

    def close(self) -> None:
        """Let go of the slots (the resetting env stays, for the next batch)."""
        self.data = []


# ------------------------------------------------ Section 5.4: open maze and spiral arena
# Book chapters "Generalization" and "Manifold overfitting". The paper gives cells in
# D4RL's frame, (x, y) = (row, column); they are the (row, col) indices of OPEN_MAZE, whose
# centres in PointMaze's frame are maze_cell_to_xy(OPEN_MAZE, row, col).

OPEN_MAZE_START_CELL: tuple[int, int] = (5, 3)
OPEN_MAZE_TRAIN_GOAL_CELLS: tuple[tuple[int, int], ...] = ((1, 2), (1, 4))
OPEN_MAZE_UNSEEN_GOAL_CELLS: tuple[tuple[int, int], ...] = ((1, 1), (1, 3), (1, 5))
START_SPREAD = 0.25  # PointMaze's own reset noise: uniform ±0.25 around a cell centre

# The spiral script of "Manifold overfitting" drifts across more than the 5 x 5 open
# maze in two cycles, so it runs in a 9 x 9 free area where it never touches a wall.
SPIRAL_MAZE: list[list[int]] = (
    [[1] * 11] + [[1] + [0] * 9 + [1] for _ in range(9)] + [[1] * 11]
)


def rollout_from_starts(act, starts: np.ndarray, n_steps: int,
                        maze_map: list[list[int]] = SPIRAL_MAZE
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Rollouts of ``n_steps`` of ``act(states (B, 4), t) -> actions (B, 2)`` from ``(B,
    2)`` start positions (at rest), stepped together, for the goal-less spiral of chapter
    "Manifold overfitting" (Fig. 4c; the state is ``[x, y, vx, vy]``). Returns states
    ``(B, n_steps + 1, 4)`` and actions ``(B, n_steps, 2)``."""
    starts = np.asarray(starts, dtype=np.float64)
    if starts.ndim != 2 or starts.shape[1] != 2:
        raise ValueError(f"starts must have shape (B, 2), got {starts.shape}")
    batch = PointMazeBatch("open_maze", len(starts), maze_map=maze_map)
    slots = np.arange(len(starts))
    for i in slots:
        batch.reset_slot(i, seed=int(i))
    obs = np.stack([batch.set_position(i, xy) for i, xy in zip(slots, starts)])
    states, actions = [obs[:, :4]], []
    for t in range(n_steps):
        a = np.asarray(act(states[-1], t), dtype=np.float32)
        obs, _ = batch.step(slots, a)
        actions.append(a)
        states.append(obs[:, :4])
    batch.close()
    return np.stack(states, axis=1), np.stack(actions, axis=1)


# ------------------------------------------------------------- Table 1: the benchmark
# Book chapter "The benchmark". FETCHPUSH and FETCHPICK (gymnasium-robotics, -v4 ids)
# see ``[observation (25), desired_goal (3)]`` and score success at the
# episode's end; WALKER is Walker2d-v4, the model of the authors' walker.pt, scored by
# its return; HANDROTATE is defined, but it has no expert here (the authors trained SAC
# for 10M steps).

import warnings  # noqa: E402  (kept with the code that uses it)

TASKS.update({
    "fetch_push": Task("fetch_push", "FetchPush-v4", 25 + 3, 4, 50, "success_rate"),
    "fetch_pick": Task("fetch_pick", "FetchPickAndPlace-v4", 25 + 3, 4, 50, "success_rate"),
    "hand_rotate": Task("hand_rotate", "HandManipulateBlockRotateZ-v1", 61 + 7, 20, 100,
                        "success_rate"),
    "walker": Task("walker", "Walker2d-v4", 17, 6, 1000, "return"),
})
BENCHMARK_TASKS: tuple[str, ...] = ("maze", "fetch_pick", "fetch_push", "hand_rotate", "walker")


def make_benchmark_env(task: Task, **kwargs) -> gym.Env:
    """``gym.make`` of a Table 1 task that is not a maze, limited to its episode length."""
    kwargs.setdefault("max_episode_steps", task.max_steps)
    with warnings.catch_warnings():
        # Walker2d-v4 is "out of date" (v5 changed the foot friction): we mean v4.
        warnings.simplefilter("ignore", DeprecationWarning)
        return gym.make(task.gym_id, **kwargs)


def observe(obs: dict | np.ndarray) -> np.ndarray:
    """The policy's view of any task's observation: a goal task's dict is flattened to
    ``[observation, desired_goal]``, a plain array is cast to float32."""
    if isinstance(obs, dict):
        return flatten_obs(obs)
    return np.asarray(obs, dtype=np.float32)
