"""Minari interop: write :class:`~dbc_lite.core.demonstrations.Demonstrations` as a local Minari dataset
and read a local Minari dataset back (book chapter 1, ``01_bc_maze``).

Minari (the Farama Foundation's format for offline RL datasets) is an optional extra:
``pip install -e ".[minari]"``. Nothing here downloads: :func:`load_minari` reads a
dataset that is already on disk.

The supported tasks are the PointMaze ones, ``maze`` and ``open_maze`` (see
:mod:`dbc_lite.envs`). Their gymnasium observation is a dict
``{observation: [x, y, vx, vy], achieved_goal: [x, y], desired_goal: [gx, gy]}``, which
the task flattens to ``[observation, desired_goal]`` (:func:`dbc_lite.envs.flatten_obs`).

What a round trip keeps and adds:

* Minari stores ``T + 1`` observations for an episode of ``T`` actions; ours store ``T``.
  :func:`export_minari` recomputes the missing final observation by one MuJoCo step of
  the task's physics from the episode's last state and action (a PointMaze observation
  is the whole state), and :func:`load_minari` drops each episode's final observation,
  so observations, actions and episode ends come back exactly.
* Rewards are PointMaze's sparse reward (1 within 0.45 of the goal, else 0), computed
  from the next observation. The last step of an episode is a termination when it ends
  within 0.45 of the goal (MAZE ends an episode there) and a truncation otherwise; no
  other step ends an episode.

Reading datasets made elsewhere (D4RL PointMaze, downloaded with Minari): see
:mod:`dbc_book.minari_io.load`.
"""

from dbc_book.minari_io.common import (  # noqa: F401 (the tests point Minari elsewhere with it)
    GYM_IDS, INSTALL_HINT, SUPPORTED_TASKS, _minari_datasets_path, flatten_obs_batch)
from dbc_book.minari_io.export import export_minari
from dbc_book.minari_io.load import load_minari

__all__ = ["GYM_IDS", "INSTALL_HINT", "SUPPORTED_TASKS", "export_minari",
           "flatten_obs_batch", "load_minari"]
