"""The MAZE experiment (dbc_book.experiments.maze): how run_maze trains its rows
(chapters "Behavioral cloning on MAZE" to "DBC")."""

from __future__ import annotations

from dataclasses import replace

import torch

from dbc_lite.core import policy as policy_module
from dbc_book.budget import get_budget
from dbc_book.experiments import maze


def test_run_maze_trains_dbc_rows_with_the_guide(monkeypatch, maze_demos_20):
    """Each DBC row of the MAZE experiment is trained on L_BC + λ L_DM with its own λ and
    the seed's fitted diffusion model: its recorded L_DM is positive and its weights
    differ from the BC policy's of the same seed; BC's L_DM is 0."""
    trained = []

    def spy_train_policy(demos, steps, lr, **kwargs):
        p, history = policy_module.train_policy(demos, steps, lr, **kwargs)
        trained.append((kwargs["lam"], kwargs["guide"], p.state_dict(), history))
        return p, history

    # run_maze trains its rows through train_runs, which calls maze.train_policy.
    monkeypatch.setattr(maze, "train_policy", spy_train_policy)
    # The scripted expert's episodes stand in for both data sources (no dataset needed).
    monkeypatch.setattr(maze, "maze_demonstrations",
                        lambda b, source, p=False, seed=maze.MAZE_DATA_SEED: maze_demos_20)
    tiny = replace(get_budget("smoke"), eval_episodes=2, dm_steps=5, policy_steps=20,
                   batch_size=32)
    df, runs = maze.run_maze(maze.MazeConfig.from_budget(tiny), progress=False)
    assert len(trained) == 6 and len(runs) == 6  # 2 sources x (BC, λ=5, λ=30)
    for first in (0, 3):
        (lam_bc, guide_bc, w_bc, h_bc), *dbc = trained[first:first + 3]
        assert lam_bc == 0.0 and guide_bc is None and h_bc["dm_loss"] == [0.0] * 20
        assert [lam for lam, *_ in dbc] == [5.0, 30.0]
        for lam, guide, weights, history in dbc:
            assert guide is not None and guide.ddpm is not None
            assert max(history["dm_loss"]) > 0, f"λ={lam}: L_DM was 0 at every step"
            assert any(not torch.equal(weights[k], w_bc[k]) for k in w_bc), (
                f"λ={lam}: the DBC policy's weights equal BC's")
    rates = df[df.metric == "success_rate"]
    assert list(rates.method) == ["BC", "DBC", "DBC"] * 2
