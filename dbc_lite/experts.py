"""Scripted experts and demonstration collection (book chapter "Behavioral cloning on
MAZE").

The MAZE expert plans a path over the maze's grid with breadth-first search and follows
its cell centres with a PD controller, ``a = clip(10 (waypoint - pos) - 1 * vel, -1, 1)``
(REFERENCE §3). Each intermediate waypoint is jittered by up to 0.2 so that the
demonstrations are not all on one line, as in the authors' data.
"""

from __future__ import annotations

from collections import deque

import numpy as np
from tqdm.auto import tqdm

from dbc_lite.data import Demonstrations
from dbc_lite.envs import (
    SUCCESS_DISTANCE,
    flatten_obs,
    get_task,
    make_env,
    maze_cell_to_xy,
    maze_xy_to_cell,
    rollout_from_starts,
)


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

    def __init__(
        self,
        maze_map: list[list[int]],
        kp: float = 10.0,
        kd: float = 1.0,
        jitter: float = 0.2,
        switch_radius: float = 0.3,
    ):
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


def collect(
    task_id: str,
    n_episodes: int,
    seed: int = 0,
    expert: MazeExpert | None = None,
    reset_options=None,
    only_successes: bool = True,
    progress: bool = True,
) -> Demonstrations:
    """Roll out a scripted expert and record its ``(obs, action)`` pairs.

    Args:
        task_id: the task (``"maze"``, ``"open_maze"``).
        n_episodes: number of episodes to keep.
        seed: episode ``k`` is reset with seed ``seed * 100_003 + k``.
        expert: the controller; the task's maze expert by default.
        reset_options: ``None``, a dict of ``env.reset`` options, or a function
            ``(rng) -> (options, goal_xy or None)`` for goal regions off the cell grid.
        only_successes: drop episodes in which the expert did not reach the goal.
        progress: show a progress bar.
    """
    if n_episodes < 1:
        raise ValueError(f"n_episodes must be >= 1, got {n_episodes}")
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
                env, expert, seed * 100_003 + k, reset_options, rng, task.max_steps)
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
    ep_obs, ep_act = [], []
    for _ in range(max_steps):
        action = expert.act(obs)
        ep_obs.append(obs)
        ep_act.append(action)
        o, _, _, truncated, _ = env.step(action)
        obs = _flat(o, goal)
        if np.linalg.norm(obs[:2] - obs[4:6]) <= SUCCESS_DISTANCE:
            return ep_obs, ep_act, True
        if truncated:
            break
    return ep_obs, ep_act, False


def expert_success_rate(task_id: str, n_episodes: int, seed: int = 0,
                        expert: MazeExpert | None = None, reset_options=None) -> float:
    """Percentage of ``n_episodes`` in which the scripted expert reaches its goal."""
    task = get_task(task_id)
    expert = expert or MazeExpert(task.maze_map)
    env = make_env(task_id)
    rng = np.random.default_rng(seed)
    wins = sum(run_episode(env, expert, seed * 100_003 + k, reset_options, rng,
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


# ------------------------------------------------------------- Section 5.4 experts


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


# The scripted policy of "Manifold overfitting" (Section 5.4, Fig. 4b-c): four actions,
# each held for 40 consecutive steps, the cycle repeated.
SPIRAL_ACTIONS = np.array([[0.5, 0.0], [0.0, 0.5], [-0.7, 0.0], [0.0, -0.7]], dtype=np.float32)
SPIRAL_PHASE_STEPS = 40


def spiral_actions(t: int | np.ndarray) -> np.ndarray:
    """The spiral script's action at step ``t`` (or steps ``t``): ``SPIRAL_ACTIONS[(t // 40) % 4]``."""
    return SPIRAL_ACTIONS[(np.asarray(t) // SPIRAL_PHASE_STEPS) % len(SPIRAL_ACTIONS)]


def spiral_expert_act(states: np.ndarray, t: int) -> np.ndarray:
    """The script as a batched controller for :func:`dbc_lite.envs.rollout_from_starts`:
    the same action for every state, chosen by the step ``t`` alone."""
    return np.tile(spiral_actions(t), (len(states), 1))


def collect_spiral(starts: np.ndarray, n_steps: int, script=spiral_expert_act
                   ) -> Demonstrations:
    """Run the spiral script from each start position (at rest) for ``n_steps`` steps.

    The observation is the point mass's state ``[x, y, vx, vy]`` (there is no goal); the
    arena is :data:`dbc_lite.envs.SPIRAL_MAZE`. One episode per start.

    Args:
        starts: ``(B, 2)`` start positions.
        n_steps: steps per episode.
        script: ``(states (B, 4), t) -> actions (B, 2)``; the spiral by default (the
            chapter's exercises swap in other scripts).
    """
    states, actions = rollout_from_starts(script, starts, n_steps)
    obs = states[:, :-1].reshape(-1, 4)  # the state each action was taken in
    ends = n_steps * np.arange(1, len(starts) + 1)
    return Demonstrations(obs, actions.reshape(-1, 2), ends)


# ------------------------------------------------------------ Fetch experts (Table 1)
# Book chapter "The benchmark". FETCHPUSH and FETCHPICK demonstrations come from scripted
# P-controllers (REFERENCE §3). The observation is ``[observation (25), desired_goal (3)]``
# (:func:`dbc_lite.envs.flatten_obs`); in it, ``[0:3]`` is the gripper position,
# ``[3:6]`` the object position and ``[25:28]`` the goal. An action is a
# displacement of the gripper in units of 5 cm per step, and a finger command (+1 opens,
# −1 closes).

FETCH_GRIP, FETCH_OBJECT, FETCH_GOAL = slice(0, 3), slice(3, 6), slice(25, 28)
FETCH_STEP = 0.05  # metres of gripper motion per unit of action


def _move_toward(grip: np.ndarray, target: np.ndarray, gain: float, limit: float = 1.0
                 ) -> np.ndarray:
    """The P-controller ``gain · (target − grip) / 5 cm``, scaled down to length ``limit``
    when longer (scaling, unlike clipping each axis, keeps the direction)."""
    move = gain * (target - grip) / FETCH_STEP
    length = np.linalg.norm(move)
    return move * (limit / length) if length > limit else move


class FetchPushExpert:
    """Scripted FETCHPUSH controller: approach behind the object, lower, push to the goal.

    "Behind" is on the far side of the object from the goal, so that pushing moves the
    object along the line to the goal. The controller picks its phase from the geometry
    at every step, so it goes back to the approach whenever the object slides off line:

    1. *approach*: rise in place, then travel above the point ``behind`` the object;
    2. *lower*: down to the object's height behind it;
    3. *push*: toward the point ``contact`` short of the goal, fingers closed;
    4. *hold*: once the object is within ``done`` of the goal, keep still.

    Args:
        behind: distance behind the object's centre to approach (m).
        contact: distance from the gripper to the object's centre while pushing (m).
        gain: P-gain of the controller.
        hover: height above the object at which to travel to the approach point (m).
        done: the object is left alone once this close to the goal (m).
    """

    def __init__(self, behind: float = 0.06, contact: float = 0.035, gain: float = 1.0,
                 hover: float = 0.08, done: float = 0.02):
        self.behind, self.contact, self.gain = behind, contact, gain
        self.hover, self.done = hover, done

    def reset(self, obs: np.ndarray, rng: np.random.Generator | None = None) -> None:
        """Nothing to plan: the phase is read from each observation."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        grip, obj, goal = obs[FETCH_GRIP], obs[FETCH_OBJECT], obs[FETCH_GOAL]
        to_goal = goal[:2] - obj[:2]
        d = to_goal / max(np.linalg.norm(to_goal), 1e-6)
        rel = grip[:2] - obj[:2]
        along = rel @ d  # negative when the gripper is behind the object
        lateral = np.linalg.norm(rel - along * d)
        behind_xy = obj[:2] - self.behind * d
        low = grip[2] < obj[2] + 0.02
        if np.linalg.norm(to_goal) < self.done:
            move = np.zeros(3)  # at the goal: hold still, do not knock it off again
        elif low and lateral < 0.02 and -self.behind - 0.015 < along < -0.02:
            # Push: aim at the point behind the goal, at the object's height.
            target = np.r_[goal[:2] - self.contact * d, obj[2]]
            move = _move_toward(grip, target, self.gain, limit=0.5)
        elif np.linalg.norm(grip[:2] - behind_xy) < 0.015:
            move = _move_toward(grip, np.r_[behind_xy, obj[2]], self.gain)  # lower
        elif grip[2] < obj[2] + self.hover - 0.01:
            # Rise in place first: travelling low would sweep the object off the table.
            move = _move_toward(grip, np.r_[grip[:2], obj[2] + self.hover], self.gain)
        else:
            move = _move_toward(grip, np.r_[behind_xy, obj[2] + self.hover], self.gain)
        return np.r_[move, -1.0].astype(np.float32)


class FetchPickExpert:
    """Scripted FETCHPICK controller: approach above, descend, grasp, lift, carry.

    A small state machine (its phase persists between steps, because grasping takes a
    few steps with no visible progress):

    0. *approach*: above the object, fingers open;
    1. *descend*: to the object's centre;
    2. *grasp*: close the fingers for ``grasp_steps`` steps;
    3. *carry*: lift and move to the goal; back to 0 if the object slips out.

    Args:
        hover: height above the object to approach at (m).
        gain: P-gain of the controller.
        grasp_steps: steps spent closing the fingers.
    """

    def __init__(self, hover: float = 0.05, gain: float = 1.0, grasp_steps: int = 3):
        self.hover, self.gain, self.grasp_steps = hover, gain, grasp_steps
        self.phase, self.timer = 0, 0

    def reset(self, obs: np.ndarray, rng: np.random.Generator | None = None) -> None:
        self.phase, self.timer = 0, 0

    def act(self, obs: np.ndarray) -> np.ndarray:
        grip, obj, goal = obs[FETCH_GRIP], obs[FETCH_OBJECT], obs[FETCH_GOAL]
        if self.phase == 3 and np.linalg.norm(obj - grip) > 0.03:
            self.phase = 0  # dropped it
        if self.phase == 0:
            target, fingers = obj + [0.0, 0.0, self.hover], 1.0
            if np.linalg.norm(grip[:2] - obj[:2]) < 0.01:
                self.phase = 1
        if self.phase == 1:
            target, fingers = obj, 1.0
            if np.linalg.norm(grip - obj) < 0.01:
                self.phase, self.timer = 2, 0
        if self.phase == 2:
            target, fingers = grip, -1.0
            self.timer += 1
            if self.timer >= self.grasp_steps:
                self.phase = 3
        if self.phase == 3:
            target, fingers = goal, -1.0
        move = _move_toward(grip, target, self.gain)
        return np.r_[move, fingers].astype(np.float32)


FETCH_EXPERTS = {"fetch_push": FetchPushExpert, "fetch_pick": FetchPickExpert}


def fetch_episode(env, expert, seed: int, max_steps: int
                  ) -> tuple[list[np.ndarray], list[np.ndarray], bool]:
    """One scripted Fetch episode: observations, actions, success at its last step."""
    o, _ = env.reset(seed=seed)
    obs = flatten_obs(o)
    expert.reset(obs)
    ep_obs, ep_act, success = [], [], False
    for _ in range(max_steps):
        action = expert.act(obs)
        ep_obs.append(obs)
        ep_act.append(action)
        o, _, terminated, truncated, info = env.step(action)
        obs = flatten_obs(o)
        success = bool(info["is_success"])
        if terminated or truncated:
            break
    return ep_obs, ep_act, success


def collect_fetch(task_id: str, n_transitions: int, seed: int = 0,
                  only_successes: bool = True, progress: bool = True) -> Demonstrations:
    """Demonstrations of the scripted Fetch expert, whole 50-step episodes, until at least
    ``n_transitions`` pairs are kept (Table 1; chapter "The benchmark").

    Episode ``k`` is reset with seed ``seed * 100_003 + k`` (disjoint from evaluation).
    The authors stopped each episode at success (10k pairs were 303 FETCHPICK and 185
    FETCHPUSH episodes); we keep whole episodes, because our metric is success at the
    episode's end, and the policy must learn to hold the object at the goal.

    Raises:
        ValueError: an unknown Fetch task or ``n_transitions < 1``.
    """
    if task_id not in FETCH_EXPERTS:
        raise ValueError(f"no scripted expert for {task_id!r}; known: {sorted(FETCH_EXPERTS)}")
    if n_transitions < 1:
        raise ValueError(f"n_transitions must be >= 1, got {n_transitions}")
    task = get_task(task_id)
    expert = FETCH_EXPERTS[task_id]()
    env = make_env(task_id)
    obs_list, act_list, ends, k = [], [], [], 0
    with tqdm(total=n_transitions, desc=f"expert on {task_id}", disable=not progress) as bar:
        while len(obs_list) < n_transitions:
            if k > 10 + 2 * n_transitions // task.max_steps:
                raise RuntimeError(f"the expert succeeded in only {len(ends)} of {k} episodes")
            ep_obs, ep_act, success = fetch_episode(env, expert, seed * 100_003 + k,
                                                    task.max_steps)
            k += 1
            if success or not only_successes:
                obs_list += ep_obs
                act_list += ep_act
                ends.append(len(obs_list))
                bar.update(len(ep_obs))
    env.close()
    return Demonstrations(np.array(obs_list), np.array(act_list), np.array(ends))


def fetch_expert_success_rate(task_id: str, n_episodes: int, seed: int = 0) -> float:
    """Percentage of ``n_episodes`` the scripted Fetch expert ends at the goal."""
    if task_id not in FETCH_EXPERTS:
        raise ValueError(f"no scripted expert for {task_id!r}; known: {sorted(FETCH_EXPERTS)}")
    task, expert, env = get_task(task_id), FETCH_EXPERTS[task_id](), make_env(task_id)
    wins = sum(fetch_episode(env, expert, seed * 100_003 + k, task.max_steps)[2]
               for k in range(n_episodes))
    env.close()
    return 100.0 * wins / n_episodes
