"""Evaluation on the benchmark's tasks other than MAZE, FETCHPICK to WALKER (book chapter
"The benchmark"), and the bare physics rate of a MAZE evaluation: episodes stepped together
in gymnasium environments, reset as :func:`dbc_lite.core.evaluate.episode_seed` says, so
two policies evaluated with the same seed face the same episodes.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import Callable

import gymnasium as gym
import numpy as np
from tqdm.auto import tqdm

from dbc_lite import validate
from dbc_lite.core.evaluate import ActFn, EvalResult, check_evaluation, episode_seed
from dbc_lite.envs import PointMazeBatch, make_env, observe


def bare_physics_rate(task_id: str, result: EvalResult, seed: int = 0,
                      n_envs: int = 100) -> float:
    """Env steps per second for the same episodes with no policy call (the loop's limit).

    Replays each recorded episode's actions through :class:`PointMazeBatch`.
    """
    if result.trajectories is None:
        raise ValueError("bare_physics_rate needs an EvalResult evaluated with record=True")
    actions = [a for _, a in result.trajectories]
    n = len(actions)
    n_envs = min(n_envs, n)
    batch = PointMazeBatch(task_id, n_envs)
    total_steps = 0
    start = time.perf_counter()
    for first in range(0, n, n_envs):
        group = range(first, min(first + n_envs, n))
        for i, k in enumerate(group):
            batch.reset_slot(i, episode_seed(seed, k))
        longest = max(len(actions[k]) for k in group)
        for t in range(longest):
            slots = np.array([i for i, k in enumerate(group) if t < len(actions[k])])
            batch.step(slots, np.stack([actions[first + i][t] for i in slots]))
            total_steps += len(slots)
    seconds = time.perf_counter() - start
    batch.close()
    return total_steps / seconds


# ------------------------------------------------- Table 1: any gymnasium task, batched
# Book chapter "The benchmark". FETCHPICK, FETCHPUSH and WALKER have no batched physics
# of their own: a list of gymnasium environments is stepped in turn, with one batched
# policy call per step for all of them.


@dataclass
class TaskEvalResult:
    """Per-episode outcomes of :func:`evaluate_task`.

    Attributes:
        metric: the task's metric, ``"success_rate"`` or ``"return"``.
        success: success at each episode's last step (``False`` for tasks without one).
        returns: each episode's undiscounted return.
        lengths: steps taken in each episode (the step limit, or WALKER's fall).
        seconds: wall time of the whole evaluation, policy calls included.
        found: whether the goal was reached at any step (goal tasks).
        first_success: the first step at which it was (0 when never).
        min_distance: the smallest distance from the object to the goal (goal tasks).
        rule: which success the metric counts, ``"final"`` or ``"any"``.
    """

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

    Episode ``k`` is reset with :func:`episode_seed` ``(seed, k)``, so two policies
    evaluated with the same seed face the same episodes. An episode ends when its
    environment terminates (WALKER falls) or truncates (the task's step limit); success
    is ``info["is_success"]`` at its last step (the Fetch tasks' definition) or, under an
    evaluation whose rule is ``"any"``, at any step.

    Args:
        act: batched policy, ``(B, obs_dim) -> (B, action_dim)`` in raw units.
        task_id: a Table 1 task that is not a maze (``fetch_push``, ``walker``...).
        n_episodes: number of episodes.
        seed: evaluation seed.
        n_envs: environments stepped together (each Fetch env holds its own MuJoCo
            model: about 50 of them fit comfortably in a laptop's memory).
        evaluation: a :class:`dbc_lite.protocols.FetchEvaluation` (its resets and success
            rule); ``None``: gymnasium's resets, success at the last step.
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
