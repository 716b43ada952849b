"""Evaluation of a policy on its task: many episodes stepped together, one policy call per
step for all of them. :func:`evaluate` on MAZE (book chapters "Behavioral cloning on MAZE"
and "DBC"), :func:`evaluate_task` on the benchmark's other tasks, FETCHPICK to WALKER (book
chapter "The benchmark").

Episode ``k`` of an evaluation with seed ``seed`` is always reset the same way, whatever
the number of parallel slots, so two policies evaluated with the same seed face the
same start states and goals.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable

import gymnasium as gym
import numpy as np
from tqdm.auto import tqdm

from dbc_lite import validate
from dbc_lite.envs import PointMazeBatch, get_task, make_env, observe
from dbc_lite.validate import InputError

ActFn = Callable[[np.ndarray], np.ndarray]
# reset_fn(batch, slot, episode_seed, episode_index) -> flattened observation
ResetFn = Callable[[PointMazeBatch, int, int, int], np.ndarray]


def check_evaluation(act, task_id: str, n_episodes: int, seed: int, n_envs: int,
                     maze: bool):
    """The arguments of :func:`evaluate` (``maze``) and of
    :func:`dbc_lite.evaluation.evaluate_task`; returns the task."""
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
    """Per-episode outcomes of :func:`evaluate`: success, length, final and smallest
    distance to the goal, ``(obs, actions)`` when recorded, and the wall time of it all."""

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


def evaluate(act: ActFn, task_id: str, n_episodes: int, seed: int = 0, n_envs: int = 100,
             record: bool = False, reset_fn: ResetFn | None = None,
             maze_map: list[list[int]] | None = None, progress: bool = False,
             rules=None) -> EvalResult:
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


# ------------------------------------------------- Table 1: any gymnasium task, batched
# Book chapter "The benchmark". FETCHPICK, FETCHPUSH and WALKER have no batched physics
# of their own: a list of gymnasium environments is stepped in turn, with one batched
# policy call per step for all of them.


@dataclass
class TaskEvalResult:
    """Per-episode outcomes of :func:`evaluate_task`: success at the last step (``False``
    without a goal), undiscounted returns, lengths, the wall time; for goal tasks whether
    and first when the goal was reached (0: never) and the smallest object-goal distance;
    ``rule``, which success the metric counts (``"final"`` or ``"any"``)."""

    metric: str
    success: np.ndarray
    returns: np.ndarray
    lengths: np.ndarray
    seconds: float
    found: np.ndarray | None = None
    first_success: np.ndarray | None = None
    min_distance: np.ndarray | None = None
    rule: str = "final"

    @property
    def success_rate(self) -> float:
        """Percentage of episodes that succeeded under ``rule``."""
        scored = self.found if self.rule == "any" else self.success
        return 100.0 * float(scored.mean())

    @property
    def final_success_rate(self) -> float:
        """Percentage of episodes that ended at the goal."""
        return 100.0 * float(self.success.mean())

    @property
    def any_success_rate(self) -> float:
        """Percentage of episodes that reached the goal at some step."""
        return 100.0 * float(self.found.mean())

    @property
    def scored_lengths(self) -> np.ndarray:
        """Episode lengths under ``rule``: under ``"any"`` an episode ends at its first
        success, as the authors' evaluation ends it."""
        if self.rule == "any" and self.first_success is not None:
            return np.where(self.found, self.first_success, self.lengths)
        return self.lengths

    @property
    def mean_return(self) -> float:
        return float(self.returns.mean())

    @property
    def value(self) -> float:
        """The number Table 1 reports: success rate (%) or mean return."""
        return self.success_rate if self.metric == "success_rate" else self.mean_return

    @property
    def episodes_per_second(self) -> float:
        return len(self.returns) / self.seconds


def _task_envs(task_id: str, n_envs: int, evaluation):
    """``n_envs`` environments of a task, Fetch ones with the evaluation's reset hook and
    a :class:`dbc_lite.protocols.GoalCheck` (which never ends an episode here, so that
    both success rules are scored from the same full episodes)."""
    from dbc_lite.protocols import wrap_fetch

    envs = [make_env(task_id) for _ in range(n_envs)]
    if isinstance(envs[0].observation_space, gym.spaces.Dict):
        reset = evaluation.reset if evaluation is not None else None
        envs = [wrap_fetch(env, reset, end_on_success=False) for env in envs]
    return envs


def evaluate_task(act: ActFn, task_id: str, n_episodes: int, seed: int = 0,
                  n_envs: int = 25, progress: bool = False, evaluation=None,
                  view: Callable[[np.ndarray], np.ndarray] | None = None) -> TaskEvalResult:
    """Run ``n_episodes`` of ``act`` on a gymnasium task, ``n_envs`` environments at once.

    Episode ``k`` is reset with :func:`episode_seed` ``(seed, k)``, as in :func:`evaluate`.
    An episode ends when it terminates (WALKER falls) or truncates; success is
    ``info["is_success"]`` at its last step, or at any step under an ``"any"`` rule.

    Args:
        act: batched policy, ``(B, obs_dim) -> (B, action_dim)`` in raw units.
        task_id: a Table 1 task that is not a maze (``fetch_push``, ``walker``...).
        n_envs: environments stepped together (each Fetch env holds its MuJoCo model).
        evaluation: a :class:`dbc_lite.protocols.FetchEvaluation` (resets, success rule);
            ``None``: gymnasium's resets, success at the last step.
        view: what the policy sees of the flattened observation (``None``: all of it).
    """
    task = check_evaluation(act, task_id, n_episodes, seed, n_envs, maze=False)
    n_envs = min(n_envs, n_episodes)
    envs = _task_envs(task_id, n_envs, evaluation)
    view = view or (lambda x: x)
    success = np.zeros(n_episodes, dtype=bool)
    found = np.zeros(n_episodes, dtype=bool)
    first = np.zeros(n_episodes, dtype=np.int64)
    min_distance = np.full(n_episodes, np.nan)
    returns = np.zeros(n_episodes)
    lengths = np.zeros(n_episodes, dtype=np.int64)

    start = time.perf_counter()
    episode_of = list(range(n_envs))  # which episode each env runs
    obs = np.stack([view(observe(env.reset(seed=episode_seed(seed, k))[0]))
                    for k, env in zip(episode_of, envs)])
    active = list(range(n_envs))
    next_episode = n_envs
    bar = tqdm(total=n_episodes, desc=f"evaluate on {task_id}", disable=not progress)
    while active:
        actions = validate.actions(act(obs[active]), len(active), task.action_dim,
                                   [episode_of[i] for i in active],
                                   [lengths[episode_of[i]] for i in active]
                                   ).astype(np.float32, copy=False)
        still_active = []
        for j, i in enumerate(active):
            o, reward, terminated, truncated, info = envs[i].step(actions[j])
            k = episode_of[i]
            returns[k] += reward
            lengths[k] += 1
            obs[i] = view(observe(o))
            if not (terminated or truncated):
                still_active.append(i)
                continue
            success[k] = bool(info.get("is_success", False))
            found[k] = bool(info.get("found_goal", False))
            first[k] = info.get("first_success", 0)
            min_distance[k] = info.get("min_distance", np.nan)
            bar.update()
            if next_episode < n_episodes:  # the env takes the next episode
                episode_of[i] = next_episode
                obs[i] = view(observe(envs[i].reset(seed=episode_seed(seed, next_episode))[0]))
                next_episode += 1
                still_active.append(i)
        active = still_active
    bar.close()
    seconds = time.perf_counter() - start
    for env in envs:
        env.close()
    rule = evaluation.success if evaluation is not None else "final"
    return TaskEvalResult(task.metric, success, returns, lengths, seconds, found, first,
                          min_distance, rule)
