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


def plot_grouped_bars(df: pd.DataFrame, metric: str, groups: list[str], methods: list[str],
                      ax=None, ylabel: str | None = None):
    """Mean ± std over seeds of ``metric``, one group of bars per ``variant`` in ``groups``
    and one bar per method (chapters 4-5: each goal region, or each set of start states)."""
    ax = _axes(ax, figsize=(8, 3.8))
    rows = df[df.metric == metric]
    width = 0.8 / len(methods)
    x = np.arange(len(groups))
    for k, method in enumerate(methods):
        per_seed = rows[rows.method == method].groupby(["variant", "seed"])["value"].mean()
        stats = per_seed.groupby(level=0).agg(["mean", "std"]).reindex(groups)
        ax.bar(x + (k - (len(methods) - 1) / 2) * width, stats["mean"], width,
               yerr=stats["std"].fillna(0), capsize=3, color=f"C{k}", alpha=0.85,
               label=method)
    ax.set_xticks(x, groups)
    ax.set_ylabel(ylabel or metric.replace("_", " "))
    ax.legend(fontsize=8)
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


# ------------------------------------------------------------------ Section 5.4 figures


def draw_cell_regions(maze_map, cells, spread: float, ax=None, color="C2", label=None,
                      hatch=None):
    """Squares of half-width ``spread`` around the centres of ``cells`` ((row, col) of the
    maze map): the goal regions of chapter "Generalization" (Fig. 4a)."""
    from dbc_lite.envs import maze_cell_to_xy

    ax = _axes(ax)
    for k, cell in enumerate(cells):
        x, y = maze_cell_to_xy(maze_map, *cell)
        ax.add_patch(Rectangle((x - spread, y - spread), 2 * spread, 2 * spread, fc=color,
                               ec=color, alpha=0.3, hatch=hatch,
                               label=label if k == 0 else None))
        ax.annotate(f"{tuple(cell)}", (x, y), ha="center", va="center", fontsize=7)
    return ax


def plot_generalization(maze_map, start_cell, train_cells, unseen_cells, spread: float,
                        demonstrations, policy_runs: dict, max_count: int | None = None):
    """Fig. 4a: the demonstrations with the training goal regions, then, per policy, its
    trajectories toward the unseen goal regions (green: reached, red: failed).

    Args:
        maze_map: the open maze.
        start_cell: the start cell (its ±0.25 region is drawn).
        train_cells, unseen_cells: goal cells, (row, col).
        spread: half-width of the goal regions.
        demonstrations: expert trajectories (arrays with x, y in the first columns).
        policy_runs: method name -> ``(trajectories, success flags)``.
        max_count: trajectories drawn per policy panel and outcome (all by default).

    Returns:
        The figure.
    """
    from dbc_lite.envs import START_SPREAD

    n = 1 + len(policy_runs)
    cols = min(n, 2)  # two panels a row: four in a row leave their text too small to read
    rows = -(-n // cols)
    fig, grid = plt.subplots(rows, cols, figsize=(4.6 * cols, 4.6 * rows), squeeze=False)
    for ax in grid.flat[n:]:
        fig.delaxes(ax)
    axes = grid.flat[:n]
    plot_trajectories(maze_map, demonstrations, ax=axes[0], color="C0", alpha=0.3,
                      goals=False, label="expert")
    axes[0].set_title(f"{len(demonstrations)} demonstrations", fontsize=10)
    for ax, (method, (trajectories, success)) in zip(axes[1:], policy_runs.items()):
        ok = [t for t, s in zip(trajectories, success) if s]
        bad = [t for t, s in zip(trajectories, success) if not s]
        plot_trajectories(maze_map, ok, ax=ax, color="C2", alpha=0.6, goals=False,
                          label="reached", max_count=max_count)
        plot_trajectories(maze_map, bad, ax=ax, color="C3", alpha=0.6, goals=False,
                          label="failed", max_count=max_count)
        rate = 100 * np.mean(success) if len(success) else float("nan")
        ax.set_title(f"{method}: unseen goals, {rate:.0f}% reached", fontsize=10)
    for ax in axes:
        draw_cell_regions(maze_map, train_cells, spread, ax=ax, color="C2",
                          label="training goals")
        draw_cell_regions(maze_map, unseen_cells, spread, ax=ax, color="C1",
                          label="unseen goals", hatch="//")
        draw_cell_regions(maze_map, [start_cell], START_SPREAD, ax=ax, color="C0",
                          label="start")
    axes[0].legend(loc="lower left", fontsize=8)
    axes[-1].legend(loc="lower left", fontsize=8)
    fig.tight_layout()
    return fig


def plot_action_samples(samples: np.ndarray, points: np.ndarray, near: float = 0.1,
                        label: str = "diffusion-model samples", others: dict | None = None,
                        ax=None, title=None):
    """Fig. 4b: 2-D actions (by default the action part of the diffusion model's joint
    samples) against the expert's action points, each with a circle of radius ``near``.

    Args:
        samples: ``(N, 2)`` actions in raw units.
        points: ``(K, 2)`` the expert's action points.
        label: legend label of ``samples``.
        others: optional label -> ``(M, 2)`` further actions to overlay.
    """
    ax = _axes(ax, figsize=(4.5, 4.5))
    ax.scatter(samples[:, 0], samples[:, 1], s=4, alpha=0.25, color="C0",
               label=f"{label} ({len(samples)})")
    for k, (name, acts) in enumerate((others or {}).items()):
        ax.scatter(acts[:, 0], acts[:, 1], s=4, alpha=0.25, color=f"C{k + 1}",
                   label=f"{name} ({len(acts)})")
    for p in points:
        ax.add_patch(plt.Circle(p, near, fill=False, color="C3", lw=1))
    ax.plot(points[:, 0], points[:, 1], "r*", ms=12, mec="k", label="expert actions")
    ax.set_xlabel("action x (force)")
    ax.set_ylabel("action y (force)")
    ax.set_aspect("equal")
    # below the axes, so that it covers no point; the dots drawn larger than in the plot
    legend = ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.14), ncol=3,
                       fontsize=8, frameon=False)
    for handle in legend.legend_handles:
        if hasattr(handle, "set_sizes"):
            handle.set_sizes([16]), handle.set_alpha(0.8)
    if title:
        ax.set_title(title, fontsize=10)
    return ax


def plot_spiral_trajectories(expert_states: np.ndarray, policy_states: dict,
                             max_count: int = 4):
    """Fig. 4c: the spiral script's trajectories (black) against each policy's from the
    same start states, one panel per policy.

    Args:
        expert_states: ``(B, T, >=2)`` expert states (x, y first).
        policy_states: method name -> ``(B, T, >=2)`` states from the same starts.
        max_count: trajectories per panel.

    Returns:
        The figure.
    """
    n = len(policy_states)
    fig, axes = plt.subplots(1, n, figsize=(3.8 * n, 3.9), squeeze=False, sharex=True,
                             sharey=True)
    for ax, (method, states) in zip(axes[0], policy_states.items()):
        for k in range(min(max_count, len(states))):
            ax.plot(expert_states[k, :, 0], expert_states[k, :, 1], color="k", lw=1.2,
                    label="expert (script)" if k == 0 else None)
            ax.plot(states[k, :, 0], states[k, :, 1], color=f"C{k}", lw=1, ls="--",
                    label=method if k == 0 else None)
            ax.plot(*expert_states[k, 0, :2], "o", color=f"C{k}", ms=4)
        ax.set_title(method, fontsize=10)
        ax.set_xlabel("x")
        ax.set_aspect("equal")
    axes[0][0].set_ylabel("y")
    # one legend for all panels, below them: each panel's own covered its trajectories
    expert = plt.Line2D([], [], color="k", lw=1.2, label="expert (script)")
    policy = plt.Line2D([], [], color="C0", lw=1, ls="--", label="policy, same start")
    start = plt.Line2D([], [], color="C0", marker="o", ls="", ms=4, label="start")
    fig.legend(handles=[expert, policy, start], loc="lower center", ncol=3, fontsize=10,
               frameon=False)
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    return fig


def plot_table2(table2: pd.DataFrame, ax=None):
    """Success rate per guide with and without BC (bars, std over seeds) and the paper's
    Table 2 (diamonds); chapter "Which generative model?".

    Args:
        table2: :func:`dbc_book.experiments.generative_models.table2`.
    """
    ax = _axes(ax, figsize=(7, 4))
    guides = list(dict.fromkeys(table2.guide))
    x = np.arange(len(guides))
    for i, (kind, color) in enumerate((("with BC", "C0"), ("without BC", "C1"))):
        sub = table2[table2.L_BC == kind].set_index("guide").reindex(guides)
        pos = x + (i - 0.5) * 0.38
        ax.bar(pos, sub["mean"], 0.36, yerr=sub["std"].fillna(0), capsize=3, color=color,
               alpha=0.8, label=f"ours, {kind}")
        ax.plot(pos, sub["paper_mean"], "kD", ms=6, label="paper" if i == 0 else None)
    ax.set_xticks(x, guides)
    ax.set_xlabel("generative model used as the guide")
    ax.set_ylabel("MAZE success rate (%)")
    ax.set_ylim(0, 105)
    ax.legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=8)  # clear of the bars
    return ax


def plot_lambda_curve(lambda_table: pd.DataFrame, ax=None):
    """Success rate against λ (mean ± std over seeds) with the paper's Table 3 points
    (λ = 0 is BC, Table 1); chapter "Ablations".

    Args:
        lambda_table: :func:`dbc_book.experiments.ablations.lambda_table`.
    """
    ax = _axes(ax, figsize=(6, 4))
    lam = lambda_table["λ"].to_numpy()
    x = np.where(lam > 0, lam, 0.5)  # λ = 0 drawn at 0.5 on the log axis
    ax.errorbar(x, lambda_table["mean"], yerr=lambda_table["std"].fillna(0), fmt="o-",
                capsize=4, label="ours (mean ± std over seeds)")
    ax.plot(x, lambda_table["paper_mean"], "kD", label="paper (Tables 1 and 3)")
    ax.set_xscale("log")
    ax.set_xticks(x, ["0 (BC)" if v == 0 else f"{v:g}" for v in lam])
    ax.minorticks_off()
    ax.set_xlabel("λ, the weight of $L_{DM}$")
    ax.set_ylabel("MAZE success rate (%)")
    ax.legend(loc="lower right")
    return ax


def task_name(task_id: str) -> str:
    """A task as the paper writes it: ``fetch_pick`` -> ``FETCHPICK``."""
    return task_id.replace("_", "").upper()


def plot_table1(df: pd.DataFrame, paper_table: dict, methods: list[str], tasks: list[str],
                metric_of: dict[str, str]):
    """Table 1 as one panel per task: our mean ± std over seeds per method (bars) and the
    paper's value (diamonds); chapter "The benchmark". Methods not run on a task have no
    bar, only the paper's diamond.

    Args:
        df: benchmark rows (:func:`dbc_book.experiments.table1.run_benchmark`).
        paper_table: ``{(method, task): (mean, std)}`` (:data:`dbc_book.paper_numbers.TABLE1`).
        methods: the methods in display order.
        tasks: the tasks, one panel each.
        metric_of: each task's metric (``success_rate`` or ``return``).
    """
    fig, axes = plt.subplots(1, len(tasks), figsize=(3.2 * len(tasks), 3.8), squeeze=False)
    x = np.arange(len(methods))
    for ax, task_id in zip(axes[0], tasks):
        sub = df[(df.task == task_id) & (df.metric == metric_of[task_id])]
        stats = sub.groupby("method")["value"].agg(["mean", "std"]).reindex(methods)
        ax.bar(x, stats["mean"], yerr=stats["std"].fillna(0), capsize=3, alpha=0.8,
               color=[f"C{i}" for i in range(len(methods))])
        ax.plot(x, [paper_table[(m, task_id)][0] for m in methods], "kD", ms=5,
                label="paper")
        ax.set_xticks(x, [m.replace(" ", "\n") for m in methods], fontsize=10)
        ax.set_title(task_name(task_id))
        if metric_of[task_id] == "success_rate":
            ax.set_ylim(0, 105)
            ax.set_ylabel("success rate (%)")
        else:
            ax.set_ylabel("return")
    axes[0][-1].legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=10)
    fig.tight_layout()
    return fig


def plot_protocols(first: pd.DataFrame, rerun: pd.DataFrame, paper_table: dict,
                   tasks: list[str], methods: tuple[str, ...] = ("BC", "DBC"),
                   labels: tuple[str, str] | None = None):
    """BC and DBC under two protocols of Table 1, one panel per task: per method, the mean
    ± std over seeds of each run (bars; none where a cell has not run) and the paper's
    value (diamonds); chapter "The benchmark". Success rate on every task of ``tasks``;
    ``labels``: the two runs' names, by default the protocols' over all tasks
    (:func:`dbc_lite.protocols.reader_name`)."""
    from dbc_lite.protocols import AUTHORS, LEGACY, reader_name

    labels = labels or tuple(reader_name(p, across_tasks=True) for p in (LEGACY, AUTHORS))
    fig, axes = plt.subplots(1, len(tasks), figsize=(3.2 * len(tasks), 3.4), squeeze=False,
                             sharey=True)
    x, width = np.arange(len(methods)), 0.38
    for ax, task_id in zip(axes[0], tasks):
        for k, (label, df) in enumerate(zip(labels, (first, rerun))):
            sub = df[(df.task == task_id) & (df.metric == "success_rate")]
            per_seed = sub.groupby(["method", "seed"])["value"].mean()
            stats = per_seed.groupby(level=0).agg(["mean", "std"]).reindex(list(methods))
            ax.bar(x + (k - 0.5) * width, stats["mean"], width, yerr=stats["std"].fillna(0),
                   capsize=3, color=f"C{k}", alpha=0.85,
                   label=f"{label} ({df.seed.nunique()} seeds)")
        ax.plot(x, [paper_table[(m, task_id)][0] for m in methods], "kD", ms=5,
                label="paper")
        ax.set_xticks(x, methods, fontsize=10)
        ax.set_title(task_name(task_id))
        ax.set_ylim(0, 105)
    axes[0][0].set_ylabel("success rate (%)")
    axes[0][-1].legend(loc="upper left", bbox_to_anchor=(1.0, 1.0), fontsize=10)
    fig.tight_layout()
    return fig


def plot_paired_differences(curve: pd.DataFrame, ax=None, xlabel: str = "",
                            title: str | None = None, log_x: bool = True):
    """DBC − BC against a study's axis (training steps, demonstrations): the mean paired
    difference over seeds with its 95% interval from the book's rule, a dashed line at
    zero, and each point's verdict and seeds under it; chapters "DBC" and "Where DBC
    helps". A point with one seed has no interval (only its mean is drawn).

    Args:
        curve: :func:`dbc_book.experiments.differences.difference_curve` (columns ``x``,
            ``difference``, ``low``, ``high``, ``seeds``, ``verdict``), one task.
    """
    ax = _axes(ax, figsize=(6, 3.8))
    x = curve["x"].to_numpy(dtype=float)
    mean = curve["difference"].to_numpy(dtype=float)
    low = np.where(np.isnan(curve["low"]), mean, curve["low"])
    high = np.where(np.isnan(curve["high"]), mean, curve["high"])
    ax.errorbar(x, mean, yerr=[mean - low, high - mean], fmt="o-", capsize=5,
                label="DBC − BC, mean over seeds, 95% interval")
    ax.axhline(0.0, color="k", ls="--", lw=1)
    for xi, hi, verdict, seeds in zip(x, high, curve["verdict"], curve["seeds"]):
        ax.annotate(f"{verdict}\n{seeds} seed{'s' if seeds != 1 else ''}", (xi, hi),
                    textcoords="offset points", xytext=(0, 6), ha="center", va="bottom",
                    fontsize=7, bbox={"fc": "white", "ec": "none", "alpha": 0.85,
                                      "pad": 1.0})  # legible over the line at zero
    if log_x:
        ax.set_xscale("log")
        ax.set_xlim(x.min() / 1.4, x.max() * 1.4)
    ax.set_xticks(x, [f"{v:,.0f}" for v in x])
    ax.minorticks_off()
    top, bottom = np.nanmax(np.r_[high, 0.0]), np.nanmin(np.r_[low, 0.0])
    pad = max(top - bottom, 2.0)
    ax.set_ylim(bottom - 0.15 * pad, top + 0.45 * pad)  # room for the verdicts above
    ax.set_xlabel(xlabel)
    ax.set_ylabel("DBC − BC, success rate (points)")
    if title:
        ax.set_title(title)
    ax.legend(loc="upper left", fontsize=8)
    return ax


def plot_setting_differences(table: pd.DataFrame, paper_gain: float, ax=None):
    """DBC − BC under each of several settings, one row each, top to bottom: the mean
    paired difference over seeds with its 95% interval, the setting and the rule's
    verdict written above it (narrow enough for a phone), a line at zero, and the paper's
    reported gain marked (the landing page's figure).

    Args:
        table: columns ``setting``, ``seeds``, ``difference``, ``low``, ``high``,
            ``verdict`` (:func:`dbc_book.landing_page.maze_settings`).
        paper_gain: the paper's DBC − BC, drawn as a dashed line.
    """
    ax = _axes(ax, figsize=(5.6, 0.9 + 0.75 * max(len(table), 1)))
    y = np.arange(len(table))[::-1].astype(float)
    mean = table["difference"].to_numpy(dtype=float)
    low, high = table["low"].to_numpy(dtype=float), table["high"].to_numpy(dtype=float)
    ax.errorbar(mean, y, xerr=[mean - low, high - mean], fmt="o", color="C0", capsize=4)
    ax.axvline(0.0, color="k", lw=1)
    ax.axvline(paper_gain, color="C3", ls="--", lw=1.5)
    left = min(np.nanmin(low), 0.0) - 1.0
    ax.annotate(f"the paper: {paper_gain:+.1f}", (paper_gain, y.max() + 0.75), color="C3",
                textcoords="offset points", xytext=(-4, 0), ha="right", va="center",
                fontsize=10)
    for yi, setting, verdict, seeds in zip(y, table["setting"], table["verdict"],
                                           table["seeds"]):
        ax.annotate(f"{setting}: {verdict} ({seeds} seeds)", (left, yi + 0.32),
                    textcoords="offset points", xytext=(4, 0), ha="left", va="center",
                    fontsize=10, bbox={"fc": "white", "ec": "none", "alpha": 0.85,
                                       "pad": 0.5})  # legible over the lines
    ax.set_yticks([])
    ax.set_xlim(left, max(np.nanmax(high), paper_gain) + 1.0)
    ax.set_ylim(-0.5, y.max() + 1.0)
    ax.set_xlabel("DBC − BC, success rate (points):\nmean over seeds, 95% interval")
    return ax
