"""The MAZE experts and the collection of their demonstrations (book chapter "Behavioral
cloning on MAZE"; the open maze's expert: chapter "Generalization").

The MAZE expert plans a path over the maze's grid with breadth-first search and follows
its cell centres with a PD controller, ``a = clip(10 (waypoint - pos) - 1 * vel, -1, 1)``
(the authors' MAZE expert). Each intermediate waypoint is jittered by up to 0.2 so that the
demonstrations are not all on one line, as in the authors' data.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from tqdm.auto import tqdm

from dbc_lite import validate
from dbc_lite.core.demonstrations import Demonstrations
from dbc_lite.experts.episodes import demo_seed, expert_episode
from dbc_lite.envs import (
    SUCCESS_DISTANCE,
    flatten_obs,
    get_task,
    make_env,
    maze_cell_to_xy,
    maze_xy_to_cell,
)

# The PD gains of the maze experts, ``a = clip(kp (target - pos) - kd vel, -1, 1)``: their
# one home; the experiments' configurations read them from here.
MAZE_KP, MAZE_KD = 10.0, 1.0


def bfs_path(
    maze_map: list[list[int]], start: tuple[int, int], goal: tuple[int, int]
) -> list[tuple[int, int]]:
    """Shortest 4-connected path of free cells from ``start`` to ``goal`` (both included).

    Raises:
        ValueError: if either cell is outside the maze or a wall, or no path exists.
    """
    for name, (r, c) in (("start", start), ("goal", goal)):
        if not (0 <= r < len(maze_map) and 0 <= c < len(maze_map[0])):
            raise ValueError(f"{name} cell {(r, c)} is outside the {len(maze_map)}x"
                             f"{len(maze_map[0])} maze")
        if maze_map[r][c] == 1:
            raise ValueError(f"{name} cell {(r, c)} is a wall")
    parent: dict[tuple[int, int], tuple[int, int] | None] = {start: None}
    queue = deque([start])
    while queue:
        cell = queue.popleft()
        if cell == goal:
            break
        r, c = cell
        for nxt in ((r + 1, c), (r - 1, c), (r, c + 1), (r, c - 1)):
            if maze_map[nxt[0]][nxt[1]] != 1 and nxt not in parent:
                parent[nxt] = cell
                queue.append(nxt)
    if goal not in parent:
        raise ValueError(f"no path from {start} to {goal}")
    path = [goal]
    while parent[path[-1]] is not None:
        path.append(parent[path[-1]])
    return path[::-1]


class MazeExpert:
    """Planner + PD waypoint controller for PointMaze.

    Args:
        maze_map: the maze layout (1 wall, 0 free).
        kp: proportional gain on the waypoint error.
        kd: derivative gain on the velocity.
        jitter: half-width of the uniform noise added to intermediate waypoints.
        switch_radius: distance at which the controller moves to the next waypoint.
    """

    def __init__(self, maze_map: list[list[int]], kp: float = MAZE_KP, kd: float = MAZE_KD,
                 jitter: float = 0.2, switch_radius: float = 0.3):
        self.maze_map = maze_map
        self.kp, self.kd, self.jitter, self.switch_radius = kp, kd, jitter, switch_radius
        self.waypoints: list[np.ndarray] = []

    def reset(self, obs: np.ndarray, rng: np.random.Generator) -> None:
        """Plan waypoints from the position ``obs[:2]`` to the goal ``obs[4:6]``."""
        pos, goal = obs[:2], obs[4:6]
        cells = bfs_path(
            self.maze_map,
            maze_xy_to_cell(self.maze_map, pos),
            maze_xy_to_cell(self.maze_map, goal),
        )
        # Skip the start cell: the point is already in it.
        self.waypoints = [
            maze_cell_to_xy(self.maze_map, *cell) + rng.uniform(-self.jitter, self.jitter, 2)
            for cell in cells[1:-1]
        ] + [np.asarray(goal, dtype=np.float64)]

    def act(self, obs: np.ndarray) -> np.ndarray:
        pos, vel = obs[:2], obs[2:4]
        while len(self.waypoints) > 1 and (
            np.linalg.norm(self.waypoints[0] - pos) < self.switch_radius
        ):
            self.waypoints.pop(0)
        action = self.kp * (self.waypoints[0] - pos) - self.kd * vel
        return np.clip(action, -1.0, 1.0).astype(np.float32)


def collect(task_id: str, n_episodes: int, seed: int = 0, expert: MazeExpert | None = None,
            reset_options=None, only_successes: bool = True,
            progress: bool = True) -> Demonstrations:
    """Roll out a scripted expert (the task's maze expert by default) and keep the
    ``(obs, action)`` pairs of ``n_episodes`` episodes (only successful ones, with
    ``only_successes``); episode ``k`` is reset with
    :func:`~dbc_lite.experts.episodes.demo_seed`. ``reset_options``: ``None``, a dict of
    ``env.reset`` options, or ``(rng) -> (options, goal_xy or None)`` for goal regions."""
    validate.integer("n_episodes", n_episodes, 1)
    task = get_task(task_id)
    expert = expert or MazeExpert(task.maze_map)
    env = make_env(task_id)
    rng = np.random.default_rng(seed)
    obs_list, act_list, ends = [], [], []
    k = 0
    with tqdm(total=n_episodes, desc=f"expert on {task_id}", disable=not progress) as bar:
        while len(ends) < n_episodes:
            if k > 10 * n_episodes:
                raise RuntimeError(f"the expert succeeded in only {len(ends)} of {k} episodes")
            ep_obs, ep_act, success = run_episode(
                env, expert, demo_seed(seed, k), reset_options, rng, task.max_steps)
            k += 1
            if success or not only_successes:
                obs_list += ep_obs
                act_list += ep_act
                ends.append(len(obs_list))
                bar.update()
    env.close()
    return Demonstrations(np.array(obs_list), np.array(act_list), np.array(ends))


def run_episode(env, expert: MazeExpert, seed: int, reset_options, rng: np.random.Generator,
                max_steps: int) -> tuple[list[np.ndarray], list[np.ndarray], bool]:
    """One expert episode: its observations, actions, and whether it reached the goal."""
    obs, goal = _reset(env, seed, reset_options, rng)
    expert.reset(obs, rng)

    def outcome(obs, info, terminated, truncated):  # at the goal: success, and it ends
        reached = bool(np.linalg.norm(obs[:2] - obs[4:6]) <= SUCCESS_DISTANCE)
        return reached, reached or truncated

    return expert_episode(env, expert, obs, max_steps, lambda o: _flat(o, goal), outcome)


def expert_success_rate(task_id: str, n_episodes: int, seed: int = 0,
                        expert: MazeExpert | None = None, reset_options=None) -> float:
    """Percentage of ``n_episodes`` in which the scripted expert reaches its goal."""
    task = get_task(task_id)
    expert = expert or MazeExpert(task.maze_map)
    env = make_env(task_id)
    rng = np.random.default_rng(seed)
    wins = sum(run_episode(env, expert, demo_seed(seed, k), reset_options, rng,
                           task.max_steps)[2] for k in range(n_episodes))
    env.close()
    return 100.0 * wins / n_episodes


def _reset(env, seed: int, reset_options, rng: np.random.Generator):
    """Reset ``env``; a goal off the cell grid is written into the env directly."""
    goal = None
    options = reset_options
    if callable(reset_options):
        options, goal = reset_options(rng)
    o, _ = env.reset(seed=seed, options=options)
    if goal is not None:
        env.unwrapped.goal = np.asarray(goal, dtype=np.float64)
        env.unwrapped.update_target_site_pos()
    return _flat(o, goal), goal


def _flat(o: dict, goal) -> np.ndarray:
    obs = flatten_obs(o)
    if goal is not None:
        obs[4:6] = goal
    return obs


class OpenMazeExpert(MazeExpert):
    """The MAZE expert's PD law aimed straight at the goal (Section 5.4, chapter
    "Generalization").

    In the open maze nothing stands between the start and the goal, so the planner is not
    needed: ``a = clip(kp (goal - pos) - kd vel, -1, 1)``. (The grid planner would route
    every demonstration through cell (1, 3), one of the *unseen* goal regions.) The paper
    used a PPO expert here. The controller has no internal state, so :meth:`act` also
    takes a batch of observations.
    """

    def reset(self, obs: np.ndarray, rng: np.random.Generator) -> None:
        """Nothing to plan: the only waypoint is the goal in the observation."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Actions for one observation ``(6,)`` or a batch ``(B, 6)``."""
        pos, vel, goal = obs[..., :2], obs[..., 2:4], obs[..., 4:6]
        return np.clip(self.kp * (goal - pos) - self.kd * vel, -1.0, 1.0).astype(np.float32)


class RowFirstExpert(OpenMazeExpert):
    """An open-maze expert that bends: it first reaches the goal's row, then its column
    (book chapter "Generalization", the stricter test).

    While the goal's row is more than ``row_tolerance`` away in PointMaze's ``y``, the PD
    law aims at ``(x, goal_y)``, straight up or down from where the mass is; then it aims
    at the goal. Where the path turns depends on the goal, so a policy that learned it for
    goals in the top row has to move that turn to reach a goal in another row: harder to
    extrapolate than :class:`OpenMazeExpert`'s straight line, whose action is a linear
    function of ``goal - pos`` until it saturates.
    """

    def __init__(self, maze_map: list[list[int]], kp: float = MAZE_KP, kd: float = MAZE_KD,
                 row_tolerance: float = 0.3):
        super().__init__(maze_map, kp=kp, kd=kd)
        self.row_tolerance = row_tolerance

    def act(self, obs: np.ndarray) -> np.ndarray:
        """Actions for one observation ``(6,)`` or a batch ``(B, 6)``."""
        pos, vel, goal = obs[..., :2], obs[..., 2:4], obs[..., 4:6]
        off_row = np.abs(goal[..., 1] - pos[..., 1]) > self.row_tolerance
        target = np.where(off_row[..., None], np.stack([pos[..., 0], goal[..., 1]], -1), goal)
        return np.clip(self.kp * (target - pos) - self.kd * vel, -1.0, 1.0).astype(np.float32)
