"""MAZE environment, batched stepping, coordinate frames, planner and scripted expert."""

from __future__ import annotations

import numpy as np
import pytest

from dbc_lite import envs, experts
from dbc_lite.envs import (MEDIUM_MAZE, OPEN_MAZE, PointMazeBatch, d4rl_to_pointmaze,
                           flatten_obs, get_task, make_env, maze_cell_to_xy, maze_xy_to_cell)
from dbc_lite.experts import bfs_path

FREE_MEDIUM = [(r, c) for r, row in enumerate(MEDIUM_MAZE) for c, v in enumerate(row) if v == 0]


# -------------------------------------------------------------------------- tasks


def test_get_task_known_and_unknown():
    task = get_task("maze")
    assert (task.obs_dim, task.action_dim, task.max_steps) == (6, 2, 600)
    assert task.gym_id == "PointMaze_Medium-v3"
    with pytest.raises(ValueError, match=r"unknown task 'nope'; known tasks: \['fetch_pick', .*'maze', 'open_maze'"):
        get_task("nope")


def test_make_env_observation_layout():
    env = make_env("maze")
    try:
        obs, _ = env.reset(seed=3)
        flat = flatten_obs(obs)
        assert flat.shape == (6,) and flat.dtype == np.float32
        np.testing.assert_array_equal(flat[:4], obs["observation"].astype(np.float32))
        np.testing.assert_array_equal(flat[4:], obs["desired_goal"].astype(np.float32))
        assert env.spec.max_episode_steps == 600
    finally:
        env.close()


# ----------------------------------------------------------------- batched stepping


@pytest.mark.parametrize("seed", [0, 11])
def test_point_maze_batch_matches_gym_step_for_step(seed):
    """Same reset seed, same actions (many outside [-1, 1]): bit-identical observations,
    and the batch's success flag equals gymnasium's ``terminated``."""
    rng = np.random.default_rng(seed)
    env = make_env("maze")
    batch = PointMazeBatch("maze", 2)
    try:
        gym_obs, _ = env.reset(seed=seed)
        # Slot 1 runs the same episode as the gym env; slot 0 another, stepped with it.
        batch.reset_slot(0, seed + 1)
        start = batch.reset_slot(1, seed)
        np.testing.assert_array_equal(start, flatten_obs(gym_obs))
        n_steps = 0
        for t in range(300):
            action = rng.uniform(-3.0, 3.0, size=2)
            if t % 50 == 0:
                action = np.array([1e3, -1e3])  # far out of range
            gym_obs, _, terminated, truncated, _ = env.step(action)
            # Slot 0 is only stepped on even t: slots are independent.
            slots = np.array([0, 1]) if t % 2 == 0 else np.array([1])
            acts = np.stack([rng.uniform(-1, 1, 2), action])[-len(slots):]
            obs, success = batch.step(slots, acts)
            np.testing.assert_array_equal(obs[-1], flatten_obs(gym_obs), err_msg=f"step {t}")
            assert bool(success[-1]) == bool(terminated), f"step {t}"
            n_steps += 1
            if terminated or truncated:
                break
        assert n_steps >= 100
    finally:
        env.close()
        batch.close()


def test_point_maze_batch_velocity_is_clipped_like_gym():
    """Full force for many steps: the velocity is limited to ±5 before each step."""
    env = make_env("maze")
    batch = PointMazeBatch("maze", 1)
    try:
        o, _ = env.reset(seed=5)
        batch.reset_slot(0, 5)
        for _ in range(40):
            o, *_ = env.step(np.array([1.0, 1.0]))
            obs, _ = batch.step(np.array([0]), np.array([[5.0, 5.0]]))
            np.testing.assert_array_equal(obs[0], flatten_obs(o))
    finally:
        env.close()
        batch.close()


def test_point_maze_batch_clips_a_fast_velocity_before_stepping():
    """From a state moving at 8 units/s, both clip to 5 before the step."""
    env = make_env("maze")
    batch = PointMazeBatch("maze", 1)
    try:
        env.reset(seed=0)
        batch.reset_slot(0, 0)
        xy = maze_cell_to_xy(MEDIUM_MAZE, 1, 1)
        point = env.unwrapped.point_env
        point.set_state(xy, np.array([8.0, -8.0]))
        batch.set_position(0, xy)
        batch.data[0].qvel[:] = [8.0, -8.0]
        gym_obs, *_ = env.step(np.zeros(2))
        obs, _ = batch.step(np.array([0]), np.zeros((1, 2)))
        np.testing.assert_array_equal(obs[0], flatten_obs(gym_obs))
        assert np.abs(obs[0, 2:4]).max() <= 5.0 + 1e-6
        # Unclipped, the point would have moved 0.08 in one step of 0.01 s.
        assert np.abs(obs[0, :2] - xy).max() <= 0.05 + 1e-6
    finally:
        env.close()
        batch.close()


def test_point_maze_batch_set_goal_and_position():
    batch = PointMazeBatch("maze", 1)
    try:
        batch.reset_slot(0, 0)
        xy = maze_cell_to_xy(MEDIUM_MAZE, 1, 1)
        obs = batch.set_position(0, xy)
        np.testing.assert_allclose(obs[:2], xy, atol=1e-6)
        np.testing.assert_array_equal(obs[2:4], 0.0)
        obs = batch.set_goal(0, xy + np.array([0.1, 0.0]))
        np.testing.assert_allclose(obs[4:], xy + [0.1, 0.0], atol=1e-6)
        # Standing still 0.1 from the goal counts as success.
        _, success = batch.step(np.array([0]), np.zeros((1, 2)))
        assert success[0]
    finally:
        batch.close()


def _episode(batch: PointMazeBatch, seed: int, options: dict | None = None) -> np.ndarray:
    """Slot 0 reset with ``seed`` and pushed right for 30 steps: its observations."""
    rows = [batch.reset_slot(0, seed, options)]
    for _ in range(30):
        rows.append(batch.step(np.array([0]), np.array([[1.0, 0.3]]))[0][0])
    return np.stack(rows)


def test_a_batch_on_a_reused_reset_env_runs_the_episodes_of_a_fresh_one(monkeypatch):
    """Batches share their task's resetting env (it compiles a MuJoCo model): after other
    batches and episodes have used it, an episode starts and runs bit for bit as on a
    freshly built env, for PointMaze's own resets and for reset cells given."""
    cases = [(seed, None) for seed in (0, 7, 3)] + [
        (5, {"reset_cell": np.array([1, 1]), "goal_cell": np.array([6, 6])})]
    fresh = []
    for seed, options in cases:
        monkeypatch.setattr(envs, "_RESET_ENVS", {})  # a new env for each episode
        fresh.append(_episode(PointMazeBatch("maze", 1), seed, options))
    PointMazeBatch("open_maze", 2)  # another layout in between
    reused = [_episode(PointMazeBatch("maze", 1), seed, options)
              for seed, options in cases + cases]
    for got, want in zip(reused, fresh + fresh):
        np.testing.assert_array_equal(got, want)
    assert len(envs._RESET_ENVS) == 2


def test_point_maze_batch_rejects_zero_slots():
    with pytest.raises(ValueError, match="n >= 1"):
        PointMazeBatch("maze", 0)


# -------------------------------------------------------------- coordinate frames


def test_maze_cell_to_xy_and_back():
    assert maze_cell_to_xy(MEDIUM_MAZE, 0, 0).tolist() == [-3.5, 3.5]
    assert maze_cell_to_xy(MEDIUM_MAZE, 7, 7).tolist() == [3.5, -3.5]
    for r, c in FREE_MEDIUM:
        xy = maze_cell_to_xy(MEDIUM_MAZE, r, c)
        assert maze_xy_to_cell(MEDIUM_MAZE, xy) == (r, c)
        assert maze_xy_to_cell(MEDIUM_MAZE, xy + np.array([0.49, -0.49])) == (r, c)


def test_d4rl_cell_centres_map_to_pointmaze_cell_centres():
    """D4RL puts cell (i, j) at (x, y) = (i, j); it must land on PointMaze's centre."""
    cells = np.array(FREE_MEDIUM, dtype=np.float32)
    obs = np.concatenate([cells, np.zeros_like(cells), cells[::-1]], axis=1)
    out, _ = d4rl_to_pointmaze(obs, np.zeros((len(cells), 2)))
    for k, (i, j) in enumerate(FREE_MEDIUM):
        np.testing.assert_allclose(out[k, :2], maze_cell_to_xy(MEDIUM_MAZE, i, j))
        gi, gj = FREE_MEDIUM[len(cells) - 1 - k]
        np.testing.assert_allclose(out[k, 4:], maze_cell_to_xy(MEDIUM_MAZE, gi, gj))


def test_d4rl_velocities_and_actions_rotate_the_same_way():
    # D4RL +x (down the rows) is PointMaze −y; D4RL +y (along columns) is PointMaze +x.
    obs = np.array([[1.0, 1.0, 2.0, 0.5, 1.0, 1.0]])
    actions = np.array([[0.3, -0.7]])
    out, act = d4rl_to_pointmaze(obs, actions)
    np.testing.assert_allclose(out[0, 2:4], [0.5, -2.0])
    np.testing.assert_allclose(act[0], [-0.7, -0.3])
    # A step along the D4RL velocity maps to a step along the mapped velocity.
    moved, _ = d4rl_to_pointmaze(obs + [[0.01 * 2.0, 0.01 * 0.5, 0, 0, 0, 0]], actions)
    np.testing.assert_allclose(moved[0, :2] - out[0, :2], 0.01 * out[0, 2:4], atol=1e-6)


# ------------------------------------------------------------------------ planner


def _assert_valid_path(maze, path, start, goal):
    assert path[0] == start and path[-1] == goal
    assert len(set(path)) == len(path), "path revisits a cell"
    for r, c in path:
        assert maze[r][c] == 0, f"{(r, c)} is a wall"
    for (r0, c0), (r1, c1) in zip(path, path[1:]):
        assert abs(r0 - r1) + abs(c0 - c1) == 1, f"{(r0, c0)} -> {(r1, c1)} is not a move"


def test_bfs_path_is_valid_on_the_medium_maze():
    rng = np.random.default_rng(0)
    for _ in range(20):
        start, goal = (FREE_MEDIUM[i] for i in rng.choice(len(FREE_MEDIUM), 2))
        _assert_valid_path(MEDIUM_MAZE, bfs_path(MEDIUM_MAZE, start, goal), start, goal)
    assert bfs_path(MEDIUM_MAZE, (1, 1), (1, 1)) == [(1, 1)]


def test_bfs_path_is_shortest_in_the_open_maze():
    for start, goal in [((1, 1), (5, 5)), ((3, 2), (1, 5)), ((5, 1), (5, 2))]:
        path = bfs_path(OPEN_MAZE, start, goal)
        _assert_valid_path(OPEN_MAZE, path, start, goal)
        assert len(path) == abs(start[0] - goal[0]) + abs(start[1] - goal[1]) + 1


def test_bfs_path_takes_the_detour():
    maze = [[1, 1, 1, 1, 1],
            [1, 0, 1, 0, 1],
            [1, 0, 1, 0, 1],
            [1, 0, 0, 0, 1],
            [1, 1, 1, 1, 1]]
    path = bfs_path(maze, (1, 1), (1, 3))
    _assert_valid_path(maze, path, (1, 1), (1, 3))
    assert len(path) == 7


def test_bfs_path_errors():
    maze = [[1, 1, 1, 1, 1],
            [1, 0, 1, 0, 1],
            [1, 1, 1, 1, 1]]
    with pytest.raises(ValueError, match=r"no path from \(1, 1\) to \(1, 3\)"):
        bfs_path(maze, (1, 1), (1, 3))
    with pytest.raises(ValueError, match=r"start cell \(0, 0\) is a wall"):
        bfs_path(maze, (0, 0), (1, 3))
    with pytest.raises(ValueError, match=r"goal cell \(1, 2\) is a wall"):
        bfs_path(maze, (1, 1), (1, 2))


# ------------------------------------------------------------------------- expert


def test_maze_expert_succeeds_in_at_least_95_percent():
    demos = experts.collect("maze", 50, seed=0, only_successes=False, progress=False)
    assert demos.n_episodes == 50
    lengths = np.diff(demos.episode_ends, prepend=0)
    success = lengths < get_task("maze").max_steps
    assert success.mean() >= 0.95, f"expert success {success.mean():.0%}"
    # Expert actions are clipped PD commands.
    assert np.abs(demos.actions).max() <= 1.0
    assert demos.obs.shape[1] == 6 and demos.actions.shape[1] == 2


def test_expert_episode_ends_at_the_goal():
    """Replaying an episode's actions in gym reaches the goal on the last action."""
    demos = experts.collect("maze", 2, seed=4, progress=False)
    env = make_env("maze")
    try:
        for k, (obs, actions) in enumerate(demos.episodes()):
            o, _ = env.reset(seed=4 * 100_003 + k)
            np.testing.assert_array_equal(flatten_obs(o), obs[0])
            for t, a in enumerate(actions):
                if t > 0:
                    np.testing.assert_array_equal(flatten_obs(o), obs[t])
                o, _, terminated, _, _ = env.step(a)
                assert terminated == (t == len(actions) - 1)
    finally:
        env.close()


def test_collect_is_reproducible_and_seeded():
    a = experts.collect("maze", 3, seed=2, progress=False)
    b = experts.collect("maze", 3, seed=2, progress=False)
    c = experts.collect("maze", 3, seed=3, progress=False)
    np.testing.assert_array_equal(a.obs, b.obs)
    np.testing.assert_array_equal(a.actions, b.actions)
    np.testing.assert_array_equal(a.episode_ends, b.episode_ends)
    assert a.obs.shape != c.obs.shape or not np.array_equal(a.obs, c.obs)


def test_collect_rejects_zero_episodes():
    with pytest.raises(ValueError, match="n_episodes must be an integer >= 1"):
        experts.collect("maze", 0, progress=False)


def test_expert_pd_law():
    """a = clip(10 (waypoint − pos) − 1 · vel, −1, 1) toward the current waypoint."""
    expert = experts.MazeExpert(OPEN_MAZE)
    # From cell (3, 3) to a goal in the neighbouring cell (3, 4): the goal is the only
    # waypoint, exactly (no jitter).
    obs = np.array([0.0, 0.0, 0.2, -0.1, 1.0, 0.05], dtype=np.float32)
    expert.reset(obs, np.random.default_rng(0))
    assert len(expert.waypoints) == 1
    np.testing.assert_array_equal(expert.waypoints[0], obs[4:6].astype(np.float64))
    np.testing.assert_allclose(expert.act(obs),
                               np.clip(10 * (obs[4:6] - obs[:2]) - obs[2:4], -1, 1), rtol=1e-6)
    near = np.array([0.98, 0.06, 0.3, 0.1, 1.0, 0.05], dtype=np.float32)
    np.testing.assert_allclose(expert.act(near),
                               np.clip(10 * (near[4:6] - near[:2]) - near[2:4], -1, 1),
                               rtol=1e-5)


def test_expert_waypoints_are_jittered_cell_centres():
    expert = experts.MazeExpert(OPEN_MAZE)
    obs = np.array([0.0, 0.0, 0.0, 0.0, 2.0, 0.0], dtype=np.float32)  # (3,3) -> (3,5)
    expert.reset(obs, np.random.default_rng(0))
    assert len(expert.waypoints) == 2
    centre = maze_cell_to_xy(OPEN_MAZE, 3, 4)
    assert np.abs(expert.waypoints[0] - centre).max() <= 0.2
    assert not np.array_equal(expert.waypoints[0], centre)
    wp = expert.waypoints[0].copy()
    np.testing.assert_allclose(expert.act(obs), np.clip(10 * (wp - obs[:2]), -1, 1), rtol=1e-6)
    # Within the switch radius (0.3) of the waypoint, the controller heads for the goal.
    close = np.array([wp[0] - 0.1, wp[1], 0.5, 0.0, 2.0, 0.0], dtype=np.float32)
    np.testing.assert_allclose(expert.act(close),
                               np.clip(10 * (obs[4:6] - close[:2]) - close[2:4], -1, 1),
                               rtol=1e-5)
    assert len(expert.waypoints) == 1


def test_official_maze_states_lie_in_free_cells(official_dir):
    """With the frame mapping, the authors' maze.pt positions and goals are in free cells
    of PointMaze's medium maze (a wrong rotation or offset would put many in walls)."""
    from dbc_lite.data import load_official

    demos = load_official("maze", data_dir=official_dir)
    pos = [maze_xy_to_cell(MEDIUM_MAZE, xy) for xy in demos.obs[:, :2]]
    goals = [maze_xy_to_cell(MEDIUM_MAZE, xy) for xy in demos.obs[:, 4:6]]
    assert np.mean([MEDIUM_MAZE[r][c] == 0 for r, c in pos]) > 0.99
    assert all(MEDIUM_MAZE[r][c] == 0 for r, c in goals)
    # Velocity and position agree: x_{t+1} − x_t ≈ dt · v (dt = 0.01) within episodes.
    for obs, _ in demos.episodes()[:5]:
        dx = np.diff(obs[:, :2], axis=0)
        v = obs[1:, 2:4]
        assert np.median(np.abs(dx - 0.01 * v)) < 0.01 * np.median(np.abs(v)) + 1e-3


def test_envs_module_constants():
    assert envs.SUCCESS_DISTANCE == 0.45
    assert len(OPEN_MAZE) == 7 and all(len(row) == 7 for row in OPEN_MAZE)
