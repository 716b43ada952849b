"""Vectorized evaluation on MAZE: many episodes stepped together, one policy call per step
for all of them (book chapters "Behavioral cloning on MAZE" and "DBC"). The benchmark's
other tasks: :mod:`dbc_lite.task_evaluation`.

Episode ``k`` of an evaluation with seed ``seed`` is always reset the same way, whatever
the number of parallel slots, so two policies evaluated with the same seed face the
same start states and goals.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import numpy as np
from tqdm.auto import tqdm

from dbc_lite import validate
from dbc_lite.envs import PointMazeBatch, get_task
from dbc_lite.validate import InputError

ActFn = Callable[[np.ndarray], np.ndarray]
# reset_fn(batch, slot, episode_seed, episode_index) -> flattened observation
ResetFn = Callable[[PointMazeBatch, int, int, int], np.ndarray]


def check_evaluation(act, task_id: str, n_episodes: int, seed: int, n_envs: int,
                     maze: bool):
    """The arguments of :func:`evaluate` (``maze``) and of
    :func:`dbc_lite.task_evaluation.evaluate_task`; returns the task."""
    if not callable(act):
        raise InputError(f"act must be a function (B, obs_dim) -> (B, action_dim), such as "
                         f"policy.act; got {type(act).__name__}")
    task = get_task(task_id)
    if maze != (task.maze_map is not None):
        raise InputError(f"task_id {task_id!r} is " + (
            "not a maze task: use evaluate_task()" if maze else "a maze task: use evaluate()"))
    validate.integer("n_episodes", n_episodes, 1)
    validate.integer("n_envs", n_envs, 1)
    validate.integer("seed", seed, None)
    return task


def episode_seed(seed: int, k: int) -> int:
    """Reset seed of evaluation episode ``k``; disjoint from the expert's collection seeds."""
    return (seed + 10_000) * 100_003 + k


@dataclass
class EvalResult:
    """Per-episode outcomes of an evaluation.

    Attributes:
        success: whether each episode reached its goal.
        lengths: steps taken in each episode.
        final_distance: distance to the goal at each episode's end.
        seconds: wall time of the whole evaluation, policy calls included.
        trajectories: per episode, ``(obs, actions)`` arrays, when recorded.
        min_distance: the smallest distance to the goal in each episode.
    """

    success: np.ndarray
    lengths: np.ndarray
    final_distance: np.ndarray
    seconds: float
    trajectories: list[tuple[np.ndarray, np.ndarray]] | None = field(default=None, repr=False)
    min_distance: np.ndarray | None = None

    @property
    def success_rate(self) -> float:
        """Percentage of episodes that reached the goal (as the paper reports it)."""
        return 100.0 * float(self.success.mean())

    @property
    def episodes_per_second(self) -> float:
        return len(self.success) / self.seconds

    @property
    def steps_per_second(self) -> float:
        return float(self.lengths.sum()) / self.seconds


class _Outcomes:
    """Per-episode outcomes of :func:`evaluate`, filled in as episodes end, and each
    episode's observations and actions when recorded."""

    def __init__(self, n_episodes: int, record: bool):
        self.success = np.zeros(n_episodes, dtype=bool)
        self.lengths = np.zeros(n_episodes, dtype=np.int64)
        self.final_distance = np.zeros(n_episodes)
        self.min_distance = np.full(n_episodes, np.inf)
        self.logs = [([], []) for _ in range(n_episodes)] if record else None

    def step(self, episodes, obs: np.ndarray, actions: np.ndarray) -> None:
        """The state each episode acted in, and its action."""
        distance = np.linalg.norm(obs[:, :2] - obs[:, 4:6], axis=1)
        np.minimum.at(self.min_distance, episodes, distance)
        if self.logs is not None:
            for k, o, a in zip(episodes, obs, actions):
                self.logs[k][0].append(o.copy())
                self.logs[k][1].append(np.asarray(a, dtype=np.float32))

    def end(self, k: int, reached: bool, length: int, last_obs: np.ndarray) -> None:
        self.success[k], self.lengths[k] = reached, length
        self.final_distance[k] = float(np.linalg.norm(last_obs[:2] - last_obs[4:6]))
        self.min_distance[k] = min(self.min_distance[k], self.final_distance[k])
        if self.logs is not None:
            self.logs[k][0].append(last_obs.copy())  # the last state, for plotting

    def result(self, seconds: float) -> "EvalResult":
        trajectories = ([(np.array(o), np.array(a)) for o, a in self.logs]
                        if self.logs is not None else None)
        return EvalResult(self.success, self.lengths, self.final_distance, seconds,
                          trajectories, self.min_distance)


def evaluate(
    act: ActFn,
    task_id: str,
    n_episodes: int,
    seed: int = 0,
    n_envs: int = 100,
    record: bool = False,
    reset_fn: ResetFn | None = None,
    maze_map: list[list[int]] | None = None,
    progress: bool = False,
    rules=None,
) -> EvalResult:
    """Run ``n_episodes`` episodes of ``act`` and report success, lengths and speed; bad
    arguments or actions (not ``(B, action_dim)``, not finite) raise ``InputError``.

    Args:
        act: batched policy, ``(B, obs_dim) -> (B, action_dim)`` in raw units.
        task_id: a maze task.
        n_episodes: number of episodes.
        seed: evaluation seed (see :func:`episode_seed`).
        n_envs: episodes stepped at once.
        record: keep each episode's observations and actions.
        reset_fn: custom episode start (goal regions of chapter "Generalization").
        maze_map: a custom maze layout.
        rules: a :class:`dbc_lite.protocols.MazeProtocol` (its step limit, success
            distance and resets); ``None``: the task's own.
    """
    task = check_evaluation(act, task_id, n_episodes, seed, n_envs, maze=True)
    n_envs = min(n_envs, n_episodes)
    max_steps = rules.max_steps if rules is not None else task.max_steps
    batch = PointMazeBatch(task_id, n_envs, maze_map=maze_map,
                           **({"success_distance": rules.success_distance} if rules else {}))
    if rules is not None and reset_fn is None:
        from dbc_lite.protocols import maze_reset

        reset_fn = maze_reset(rules, maze_map or task.maze_map)
    reset = reset_fn or (lambda b, i, s, k: b.reset_slot(i, s))
    out = _Outcomes(n_episodes, record)

    start = time.perf_counter()
    episode_of = np.arange(n_envs)  # which episode each slot runs
    obs = np.stack([reset(batch, i, episode_seed(seed, i), i) for i in range(n_envs)])
    steps = np.zeros(n_envs, dtype=np.int64)
    next_episode = n_envs
    active = np.ones(n_envs, dtype=bool)
    bar = tqdm(total=n_episodes, desc=f"evaluate on {task_id}", disable=not progress)
    while active.any():
        slots = np.flatnonzero(active)
        actions = validate.actions(act(obs[slots]), len(slots), task.action_dim,
                                   episode_of[slots], steps[slots])
        new_obs, reached = batch.step(slots, actions)
        out.step(episode_of[slots], obs[slots], actions)
        obs[slots] = new_obs
        steps[slots] += 1
        finished = reached | (steps[slots] >= max_steps)
        for j in np.flatnonzero(finished):
            i = slots[j]
            out.end(episode_of[i], reached[j], steps[i], new_obs[j])
            bar.update()
            if next_episode < n_episodes:
                episode_of[i], steps[i] = next_episode, 0
                obs[i] = reset(batch, i, episode_seed(seed, next_episode), next_episode)
                next_episode += 1
            else:
                active[i] = False
    bar.close()
    seconds = time.perf_counter() - start
    batch.close()
    return out.result(seconds)
