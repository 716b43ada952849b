"""Scripted experts by family, and the collection of their demonstrations (book chapters
"Behavioral cloning on MAZE", "Generalization", "Manifold overfitting", "The benchmark").

* :mod:`dbc_lite.experts.maze`: the MAZE planner and PD controller, and the open maze's
  expert of Section 5.4;
* :mod:`dbc_lite.experts.spiral`: the four-action spiral script of Section 5.4;
* :mod:`dbc_lite.experts.fetch`: the scripted FETCHPUSH and FETCHPICK controllers;
* :mod:`dbc_lite.experts.episodes`: the episode loop and the reset seeds they share.
"""

from dbc_lite.experts.fetch import (FETCH_EXPERTS, FetchPickExpert, FetchPushExpert,
                                    collect_fetch, fetch_episode, fetch_expert_success_rate)
from dbc_lite.experts.maze import (MAZE_KD, MAZE_KP, MazeExpert, OpenMazeExpert,
                                   RowFirstExpert, bfs_path, collect, expert_success_rate,
                                   run_episode)
from dbc_lite.experts.spiral import (SPIRAL_ACTIONS, SPIRAL_PHASE_STEPS, collect_spiral,
                                     spiral_actions, spiral_expert_act)

__all__ = ["FETCH_EXPERTS", "MAZE_KD", "MAZE_KP", "SPIRAL_ACTIONS", "SPIRAL_PHASE_STEPS",
           "FetchPickExpert", "FetchPushExpert", "MazeExpert", "OpenMazeExpert", "RowFirstExpert",
           "bfs_path", "collect", "collect_fetch", "collect_spiral", "expert_success_rate",
           "fetch_episode", "fetch_expert_success_rate", "run_episode", "spiral_actions",
           "spiral_expert_act"]
