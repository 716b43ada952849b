"""Evaluation protocols: how a task's demonstrations are made, what the policy sees, and how
its episodes are started and scored (book chapter "The benchmark"). Each Table 1 task has
two, named in :data:`PROTOCOLS`:

* ``"dbc-lite-v1"``, what this book ran first: gymnasium-robotics' own Fetch resets, our
  P-controllers' whole 50-step episodes, the full ``25 + 3`` observation, success at the
  last step; MAZE as ``PointMaze_Medium-v3``, ``maze.pt`` without the particle's offset.
* ``"authors"``, the authors' code (NTURobotLearningLab/DBC), written here from their
  description, not copied. FETCHPICK (``dbc/envs/fetch/custom_fetch.py``): object and goal
  0.1 m to either side of the gripper, each offset by a :class:`HoldoutSampler` (boxes
  widened 1.25 times at evaluation), the goal 0.15 m above the table, success at any step
  ends the episode, demonstrations by :class:`dbc_lite.experts.fetch.AuthorsPickController`,
  16 observed numbers (:func:`observation_view`). FETCHPUSH (no configuration published):
  FETCHPICK's construction with the goal on the table. MAZE (D4RL's ``maze2d-medium-v2``):
  400 steps, success within 0.5, start and goal noise U(−0.1, 0.1)², initial velocity
  N(0, 0.1²), ``maze.pt`` with D4RL's 0.2 particle offset.

A Fetch evaluation records the success at the last step, the first step that reached the
goal and the smallest distance, so that both success rules score one run.
"""

from __future__ import annotations

import dataclasses
import re
from dataclasses import dataclass

import gymnasium as gym
import mujoco
import numpy as np

LEGACY = "dbc-lite-v1"
AUTHORS = "authors"
# The protocols as the book's pages name them, kept beside their ids so that a new
# protocol gets its name here; the ids stay in the stored rows (their configuration hashes
# fix them) and in the commands. Ours is one design for every task, the authors' differ
# per task (their code per task): over several tasks a page names theirs in the plural.
READER_NAMES = {LEGACY: "our first protocol", AUTHORS: "the authors' protocol"}
_ACROSS_TASKS = {AUTHORS: "the authors' protocols"}
# A protocol id standing as a word: not "authors'" (a possessive) nor part of a longer id
_AN_ID = re.compile(r"(?<![\w'-])(" + "|".join(map(re.escape, READER_NAMES)) + r")(?![\w'-])")

# FetchPickAndPlaceDiffHoldout's numbers (dbc/envs/fetch/custom_fetch.py).
HOLDOUT_OFFSET = 0.1  # object at +y, goal at −y of the gripper (m)
HOLDOUT_X = 0.05  # half-width of both boxes along x (m) at ratio 1
HOLDOUT_Y = 0.04  # depth of both boxes along y, away from the gripper (m) at ratio 1
HOLDOUT_BINS = 4  # each box is cut into 4 x 4 regions
PICK_GOAL_HEIGHT = 0.15  # the goal above the table (m), FETCHPICK
# Fetch observation (gymnasium-robotics): grip 0:3, object 3:6, object - grip 6:9,
# fingers 9:11, object rotation 11:14, then 12 velocities 14:25; the goal follows at 25:28.
FETCH_FLAT_DIM = 28
# Normalization: a dimension whose standard deviation over the demonstrations is below
# this (in its raw units: metres, radians, metres per step) is zeroed, as the authors
# zero dimensions of zero spread (``_norm_state`` of ``rl-toolkit/rlf/algos/il/dbc.py``);
# a threshold above float32 rounding also catches dimensions that only jitter.
MIN_STD = 1e-3


class HoldoutSampler:
    """Points of the box ``[low, high]`` drawn as the authors' ``OldHoldoutSampler``
    (``dbc/envs/old_holdout_sampler.py``) draws them at full coverage: the box is cut into
    ``n_bins x n_bins`` regions; a sample picks a row (an x index) uniformly, then one
    region of that row (a y index) uniformly, then a uniform point in the region.

    Args:
        low, high: the box's corners, ``(2,)`` each.
        n_bins: regions per axis.
    """

    def __init__(self, low, high, n_bins: int = HOLDOUT_BINS):
        self.low, self.high = np.asarray(low, dtype=float), np.asarray(high, dtype=float)
        if self.low.shape != (2,) or (self.high <= self.low).any():
            raise ValueError(f"need 2-D low < high, got {low} and {high}")
        self.n_bins = n_bins
        self.step = (self.high - self.low) / n_bins

    def region(self, row: int, col: int) -> tuple[np.ndarray, np.ndarray]:
        """Corners of region ``(row, col)``: row along x, column along y."""
        lo = self.low + self.step * np.array([row, col])
        return lo, lo + self.step

    def sample(self, rng: np.random.Generator) -> np.ndarray:
        row = int(rng.integers(self.n_bins))
        col = int(rng.integers(self.n_bins))
        lo, hi = self.region(row, col)
        return rng.uniform(lo, hi)


def object_sampler(ratio: float) -> HoldoutSampler:
    """The object's offset box at noise ratio ``ratio``: x in ±0.05 r, y in [0, 0.04 r]."""
    return HoldoutSampler([-ratio * HOLDOUT_X, 0.0], [ratio * HOLDOUT_X, ratio * HOLDOUT_Y])


def goal_sampler(ratio: float) -> HoldoutSampler:
    """The goal's offset box at ratio ``ratio``: x in ±0.05 r, y in [−0.04 r, 0]."""
    return HoldoutSampler([-ratio * HOLDOUT_X, -ratio * HOLDOUT_Y], [ratio * HOLDOUT_X, 0.0])


@dataclass(frozen=True)
class FetchReset:
    """Where a Fetch episode's object and goal start (the authors' holdout construction).

    Attributes:
        ratio: the noise ratio that scales both boxes (1.0 demonstrations, 1.25 evaluation).
        goal_height: the goal's height above the table (m); 0 puts it on the table.
    """

    ratio: float
    goal_height: float


class HoldoutReset(gym.Wrapper):
    """A reset hook over gymnasium-robotics' FetchPickAndPlace-v4 / FetchPush-v4: after the
    environment's own (seeded) reset, the object is moved to ``gripper + (0, 0.1) +
    object_sampler`` and the goal to ``gripper + (0, −0.1) + goal_sampler`` at
    ``table + goal_height``, drawn from the environment's own seeded generator.
    """

    def __init__(self, env: gym.Env, reset: FetchReset):
        super().__init__(env)
        self.spec_reset = reset
        self.objects, self.goals = object_sampler(reset.ratio), goal_sampler(reset.ratio)

    def reset(self, **kwargs):
        _, info = self.env.reset(**kwargs)
        u = self.env.unwrapped
        rng, grip = u.np_random, u.initial_gripper_xpos
        qpos = u._utils.get_joint_qpos(u.model, u.data, "object0:joint").copy()
        qpos[:2] = grip[:2] + [0.0, HOLDOUT_OFFSET] + self.objects.sample(rng)
        u._utils.set_joint_qpos(u.model, u.data, "object0:joint", qpos)
        mujoco.mj_forward(u.model, u.data)
        goal = grip[:3] + [0.0, -HOLDOUT_OFFSET, 0.0]
        goal[:2] += self.goals.sample(rng)
        goal[2] = u.height_offset + self.spec_reset.goal_height
        u.goal = goal
        return u._get_obs(), info


class GoalCheck(gym.Wrapper):
    """Records, per episode, whether the goal was reached at any step (``info["found_goal"]``),
    the first such step (``info["first_success"]``, 0 when never) and the smallest distance
    from object to goal (``info["min_distance"]``); with ``end_on_success`` the episode
    terminates at the first success, as the authors' ``GoalCheckerWrapper`` does."""

    def __init__(self, env: gym.Env, end_on_success: bool):
        super().__init__(env)
        self.end_on_success = end_on_success
        self.found, self.first, self.t, self.min_distance = False, 0, 0, np.inf

    def reset(self, **kwargs):
        self.found, self.first, self.t, self.min_distance = False, 0, 0, np.inf
        return self.env.reset(**kwargs)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self.t += 1
        distance = float(np.linalg.norm(obs["achieved_goal"] - obs["desired_goal"]))
        self.min_distance = min(self.min_distance, distance)
        if info.get("is_success", 0.0) and not self.found:
            self.found, self.first = True, self.t
        info = {**info, "found_goal": self.found, "first_success": self.first,
                "min_distance": self.min_distance, "distance": distance}
        return obs, reward, terminated or (self.end_on_success and self.found), truncated, info


def wrap_fetch(env: gym.Env, reset: FetchReset | None, end_on_success: bool) -> gym.Env:
    """A Fetch environment with a protocol's reset hook (``None``: gymnasium's own) and its
    :class:`GoalCheck`."""
    if reset is not None:
        env = HoldoutReset(env, reset)
    return GoalCheck(env, end_on_success)


# --------------------------------------------------------------- observations


def _full(flat: np.ndarray) -> np.ndarray:
    return flat


def _authors16(flat: np.ndarray) -> np.ndarray:
    """The authors' 16 numbers: their environment appends the goal to the 25 numbers of
    the observation, ``EasyObsFetchWrapper`` drops the last 15 of those 28 (the 12
    velocities, the last rotation angle and that goal) and appends the goal again: grip,
    object, object − grip, fingers, two rotation angles, goal."""
    return np.concatenate([flat[..., :FETCH_FLAT_DIM - 15], flat[..., 25:28]], axis=-1)


OBSERVATION_VIEWS = {"full": _full, "authors16": _authors16}


@dataclass(frozen=True)
class Observation:
    """What the policy sees of a Fetch state, and how it is normalized.

    Attributes:
        view: ``"full"`` (``25 + 3``) or ``"authors16"`` (:func:`_authors16`).
        min_std: dimensions of the demonstrations with a smaller standard deviation are
            zeroed by the normalizer (``None``: none are, as under the book's first protocol,
            ``dbc-lite-v1``).
    """

    view: str
    min_std: float | None = None

    def __post_init__(self):
        if self.view not in OBSERVATION_VIEWS:
            raise ValueError(f"unknown view {self.view!r}; known: {sorted(OBSERVATION_VIEWS)}")

    def project(self, flat: np.ndarray) -> np.ndarray:
        return OBSERVATION_VIEWS[self.view](np.asarray(flat, dtype=np.float32))


def observation_view(name: str):
    """The projection of a flattened Fetch observation (``28``) to what a policy sees."""
    return OBSERVATION_VIEWS[name]


# ------------------------------------------------------------------- protocols


@dataclass(frozen=True)
class FetchData:
    """How a Fetch task's demonstrations are made.

    Attributes:
        expert: ``"dbc-lite-v1"`` (our P-controllers of :mod:`dbc_lite.experts.fetch`,
            whole 50-step successful episodes) or ``"authors"`` (FETCHPICK's controller
            after the authors' script, episodes ending at the first success).
        reset: the object and goal sampler (``None``: gymnasium's own resets).
    """

    expert: str
    reset: FetchReset | None = None


@dataclass(frozen=True)
class FetchEvaluation:
    """How a Fetch task's evaluation episodes start and are scored.

    Attributes:
        reset: the object and goal sampler (``None``: gymnasium's own resets).
        success: ``"final"`` (at the episode's last step) or ``"any"`` (at any step).
    """

    reset: FetchReset | None
    success: str

    def __post_init__(self):
        if self.success not in ("final", "any"):
            raise ValueError(f"success must be 'final' or 'any', got {self.success!r}")


@dataclass(frozen=True)
class FetchProtocol:
    """A Fetch task's protocol: its demonstrations, observation and evaluation."""

    name: str
    data: FetchData
    observation: Observation
    evaluation: FetchEvaluation

    def replace(self, **changes) -> "FetchProtocol":
        return dataclasses.replace(self, **changes)


@dataclass(frozen=True)
class MazeProtocol:
    """MAZE's rules.

    Attributes:
        max_steps: episode length limit.
        success_distance: success (which ends the episode) within this distance.
        start_noise, goal_noise: half-widths of the uniform noise around a free cell's
            centre (``None``: PointMaze's own reset, ±0.25 around its cells).
        velocity_std: standard deviation of the initial velocity (0: at rest).
        d4rl_offset: offset of D4RL's particle body from its joint, added to ``maze.pt``'s
            positions and goals before they are mapped into PointMaze.
    """

    name: str
    max_steps: int
    success_distance: float
    start_noise: float | None
    goal_noise: float | None
    velocity_std: float
    d4rl_offset: float

    def replace(self, **changes) -> "MazeProtocol":
        return dataclasses.replace(self, **changes)


_V1_OBS = Observation("full")
_AUTHORS_OBS = Observation("authors16", MIN_STD)
PROTOCOLS: dict[str, dict[str, object]] = {
    "fetch_pick": {
        LEGACY: FetchProtocol(LEGACY, FetchData(LEGACY), _V1_OBS,
                              FetchEvaluation(None, "final")),
        AUTHORS: FetchProtocol(
            AUTHORS, FetchData(AUTHORS, FetchReset(1.0, PICK_GOAL_HEIGHT)), _AUTHORS_OBS,
            FetchEvaluation(FetchReset(1.25, PICK_GOAL_HEIGHT), "any")),
    },
    "fetch_push": {
        LEGACY: FetchProtocol(LEGACY, FetchData(LEGACY), _V1_OBS,
                              FetchEvaluation(None, "final")),
        AUTHORS: FetchProtocol(
            AUTHORS, FetchData(LEGACY, FetchReset(1.0, 0.0)), _AUTHORS_OBS,
            FetchEvaluation(FetchReset(1.25, 0.0), "any")),
    },
    "maze": {
        LEGACY: MazeProtocol(LEGACY, 600, 0.45, None, None, 0.0, 0.0),
        AUTHORS: MazeProtocol(AUTHORS, 400, 0.5, 0.1, 0.1, 0.1, 0.2),
    },
}


def reader_name(protocol: str, across_tasks: bool = False) -> str:
    """The name a page gives ``protocol`` (:data:`READER_NAMES`; a name not there is
    kept); ``across_tasks``: its name where it stands for several tasks' protocols ("the
    authors' protocols")."""
    if across_tasks and protocol in _ACROSS_TASKS:
        return _ACROSS_TASKS[protocol]
    return READER_NAMES.get(protocol, protocol)


def in_words(label: str) -> str:
    """``label`` (a stored condition such as "(d) authors") with each protocol id in it
    by its reader's name (:func:`reader_name`): "(d) the authors' protocol"."""
    return _AN_ID.sub(lambda m: reader_name(m.group(1)), label)


def get_protocol(task_id: str, name: str = LEGACY):
    """A task's named protocol (``"dbc-lite-v1"`` or ``"authors"``); ``None`` for a task
    that has one protocol only (WALKER: the authors' and ours are the same).

    Raises:
        ValueError: an unknown protocol name for the task.
    """
    table = PROTOCOLS.get(task_id)
    if table is None:
        return None
    if name not in table:
        raise ValueError(f"{task_id} has no protocol {name!r}; known: {sorted(table)}")
    return table[name]


# ------------------------------------------------------------------- MAZE resets


def maze_reset(protocol: MazeProtocol, maze_map: list[list[int]]):
    """The evaluation ``reset_fn`` of a MAZE protocol (``None``: PointMaze's own reset).

    Episode ``k`` draws its cells and noise from ``default_rng(episode_seed)``: the goal
    cell and the start cell uniformly among the free cells (they may coincide), each
    position ``centre + U(−noise, noise)²``, the velocity ``N(0, velocity_std²)``.
    """
    if protocol.start_noise is None:
        return None
    from dbc_lite.envs import maze_cell_to_xy

    free = [(r, c) for r, row in enumerate(maze_map) for c, v in enumerate(row) if v == 0]

    def reset(batch, i: int, seed: int, k: int) -> np.ndarray:
        rng = np.random.default_rng(seed)
        goal_cell, start_cell = (free[j] for j in rng.integers(len(free), size=2))
        batch.reset_slot(i, seed)
        start = maze_cell_to_xy(maze_map, *start_cell) + rng.uniform(
            -protocol.start_noise, protocol.start_noise, 2)
        goal = maze_cell_to_xy(maze_map, *goal_cell) + rng.uniform(
            -protocol.goal_noise, protocol.goal_noise, 2)
        velocity = rng.normal(0.0, protocol.velocity_std, 2)
        batch.set_position(i, start, velocity)
        return batch.set_goal(i, goal)

    return reset
