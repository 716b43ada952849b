"""Figures of the book: mazes and trajectories, loss landscapes, result bars.

Every function draws into a matplotlib ``Axes`` (created when not given) and returns it,
so notebooks can compose figures. Nothing here needs a display.
"""

from __future__ import annotations

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from matplotlib.patches import Rectangle


def _axes(ax=None, figsize=(5, 5)):
    if ax is None:
        _, ax = plt.subplots(figsize=figsize)
    return ax


def draw_maze(maze_map: list[list[int]], ax=None):
    """Walls of a PointMaze layout in PointMaze's frame (x along columns, y up)."""
    ax = _axes(ax)
    n_rows, n_cols = len(maze_map), len(maze_map[0])
    for r in range(n_rows):
        for c in range(n_cols):
            if maze_map[r][c] == 1:
                x, y = c - n_cols / 2, n_rows / 2 - r - 1
                ax.add_patch(Rectangle((x, y), 1, 1, color="0.35"))
    ax.set_xlim(-n_cols / 2, n_cols / 2)
    ax.set_ylim(-n_rows / 2, n_rows / 2)
    ax.set_aspect("equal")
    ax.set_xlabel("x")
    ax.set_ylabel("y")
    return ax


def plot_trajectories(maze_map, trajectories, ax=None, color="C0", alpha=0.5, label=None,
                      goals: bool = True, max_count: int | None = None):
    """Trajectories (arrays whose first columns are x, y, then vx, vy, gx, gy) over a maze.

    Starts are circles; goals (columns 4-5) are stars.
    """
    ax = draw_maze(maze_map, ax)
    for k, traj in enumerate(trajectories[:max_count]):
        traj = np.asarray(traj)
        ax.plot(traj[:, 0], traj[:, 1], color=color, alpha=alpha, lw=1,
                label=label if k == 0 else None)
        ax.plot(traj[0, 0], traj[0, 1], "o", color=color, ms=3, alpha=alpha)
        if goals and traj.shape[1] >= 6:
            ax.plot(traj[0, 4], traj[0, 5], "*", color="gold", mec="k", ms=9)
    return ax


def plot_result_bars(summary: pd.DataFrame, label_col: str = "label", ax=None,
                     ylabel: str = "success rate (%)", paper_col: str = "paper"):
    """Bars of ``mean`` with ``std`` error bars, the paper's values as black diamonds."""
    ax = _axes(ax, figsize=(7, 4))
    x = np.arange(len(summary))
    ax.bar(x, summary["mean"], yerr=summary["std"].fillna(0), capsize=4, color="C0",
           alpha=0.8, label="dbc-lite (mean ± std over seeds)")
    if paper_col in summary and summary[paper_col].notna().any():
        ax.plot(x, summary[paper_col], "kD", label="paper")
    ax.set_xticks(x, summary[label_col], rotation=20, ha="right")
    ax.set_ylabel(ylabel)
    ax.legend(loc="lower right")
    return ax


def plot_loss_landscape(grid_x, grid_y, values, expert_action=None, ax=None, title=None):
    """A heatmap of a scalar over the 2-D action space, the expert's action marked."""
    ax = _axes(ax, figsize=(4, 4))
    mesh = ax.pcolormesh(grid_x, grid_y, values, shading="auto", cmap="viridis")
    plt.colorbar(mesh, ax=ax, fraction=0.046)
    if expert_action is not None:
        ax.plot(*expert_action, "r*", ms=14, mec="w", label="expert action")
        ax.legend(loc="upper right", fontsize=8)
    ax.set_xlabel("action x")
    ax.set_ylabel("action y")
    ax.set_aspect("equal")
    if title:
        ax.set_title(title, fontsize=10)
    return ax
