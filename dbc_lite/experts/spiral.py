"""The scripted spiral expert of "Manifold overfitting" (paper Section 5.4, Fig. 4b-c;
book chapter "Manifold overfitting")."""

from __future__ import annotations

import numpy as np

from dbc_lite.core.demonstrations import Demonstrations
from dbc_lite.envs import rollout_from_starts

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

    One episode per ``(B, 2)`` start in :data:`dbc_lite.envs.SPIRAL_MAZE`, observing
    ``[x, y, vx, vy]`` (no goal); ``script``: ``(states (B, 4), t) -> actions (B, 2)``,
    the spiral by default (the chapter's exercises swap in others).
    """
    states, actions = rollout_from_starts(script, starts, n_steps)
    obs = states[:, :-1].reshape(-1, 4)  # the state each action was taken in
    ends = n_steps * np.arange(1, len(starts) + 1)
    return Demonstrations(obs, actions.reshape(-1, 2), ends)
