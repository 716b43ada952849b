"""One scripted expert's episode, as every family's collection runs it (book chapter
"Behavioral cloning on MAZE", section on the expert): the expert acts, the pair is kept,
the environment steps, until the episode's outcome says stop.
"""

from __future__ import annotations

from typing import Callable

import numpy as np


def demo_seed(seed: int, k: int) -> int:
    """Reset seed of demonstration episode ``k`` of a collection with ``seed`` (disjoint
    from the evaluation's, :func:`dbc_lite.evaluation.episode_seed`)."""
    return seed * 100_003 + k


def expert_episode(env, expert, obs: np.ndarray, max_steps: int,
                   observe: Callable[[dict], np.ndarray], outcome: Callable
                   ) -> tuple[list[np.ndarray], list[np.ndarray], bool]:
    """Run ``expert`` from the reset observation ``obs`` for at most ``max_steps``.

    ``observe`` flattens the environment's observation; ``outcome(obs, info, terminated,
    truncated) -> (success, stop)`` after each step. Returns the observations, the actions
    and the last step's success.
    """
    ep_obs, ep_act, success = [], [], False
    for _ in range(max_steps):
        action = expert.act(obs)
        ep_obs.append(obs)
        ep_act.append(action)
        o, _, terminated, truncated, info = env.step(action)
        obs = observe(o)
        success, stop = outcome(obs, info, terminated, truncated)
        if stop:
            break
    return ep_obs, ep_act, success
