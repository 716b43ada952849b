"""Section 5.4 of the paper (chapters "Generalization" and "Manifold overfitting"): the
spiral script, the open-maze expert and its goal regions, π_DM trained on L_DM alone,
the metrics and the figures."""

from __future__ import annotations

import json

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402
import torch  # noqa: E402

from dbc_book import plotting, results  # noqa: E402
from dbc_lite import envs, experts
from dbc_book.experiments import generalization, spiral# noqa: E402
from dbc_book.budget import get_budget  # noqa: E402
from dbc_lite.core.demonstrations import normalized_pairs  # noqa: E402
from dbc_lite.evaluation import evaluate  # noqa: E402
from dbc_lite.guides import DiffusionGuide  # noqa: E402
from dbc_lite.core.policy import train_policy  # noqa: E402

EXPECTED_SPIRAL = [(0.5, 0.0), (0.0, 0.5), (-0.7, 0.0), (0.0, -0.7)]


@pytest.fixture(scope="module")
def spiral_demos():
    return experts.collect_spiral(spiral.spiral_starts("training", n=4), n_steps=320)


# ------------------------------------------------------------------- spiral script


def test_spiral_script_holds_each_action_for_40_steps():
    actions = experts.spiral_actions(np.arange(320))
    assert actions.shape == (320, 2)
    for k in range(8):  # two cycles
        block = actions[40 * k: 40 * (k + 1)]
        np.testing.assert_allclose(block, np.tile(EXPECTED_SPIRAL[k % 4], (40, 1)), atol=1e-7)
    # The action changes exactly every 40 steps.
    changes = np.flatnonzero(np.any(np.diff(actions, axis=0) != 0, axis=1)) + 1
    assert changes.tolist() == [40, 80, 120, 160, 200, 240, 280]
    np.testing.assert_allclose(experts.spiral_actions(41), [0.0, 0.5])


def test_collect_spiral_records_the_script_from_each_start(spiral_demos):
    starts = spiral.spiral_starts("training", n=4)
    assert spiral_demos.n_episodes == 4 and len(spiral_demos) == 4 * 320
    assert spiral_demos.obs.shape[1] == 4  # [x, y, vx, vy], no goal
    for (obs, act), start in zip(spiral_demos.episodes(), starts):
        np.testing.assert_allclose(obs[0], [*start, 0.0, 0.0], atol=1e-5)
        np.testing.assert_allclose(act, experts.spiral_actions(np.arange(320)))
    # The arena is large enough: the ball never reaches the walls (inner faces at ±4.5).
    assert np.abs(spiral_demos.obs[:, :2]).max() < 4.3


def test_rollout_from_starts_rejects_bad_starts():
    with pytest.raises(ValueError, match=r"starts must have shape \(B, 2\)"):
        envs.rollout_from_starts(experts.spiral_expert_act, np.zeros(2), 5)


# ------------------------------------------------------------- open maze, regions


@pytest.mark.parametrize("cell", envs.OPEN_MAZE_TRAIN_GOAL_CELLS)
def test_open_maze_expert_reaches_its_training_goals(cell):
    expert = experts.OpenMazeExpert(envs.OPEN_MAZE)
    result = generalization.evaluate_goal_region(expert.act, cell, 20, seed=3)
    assert result.success_rate >= 95.0


def test_open_maze_expert_demonstrations_end_at_training_goals():
    demos = generalization.generalization_demonstrations(get_budget("smoke"))
    goals = np.array([o[0, 4:6] for o, _ in demos.episodes()])
    centres = np.array([envs.maze_cell_to_xy(envs.OPEN_MAZE, *c)
                        for c in envs.OPEN_MAZE_TRAIN_GOAL_CELLS])
    nearest = np.abs(goals[:, None, :] - centres[None]).max(-1).min(1)
    assert (nearest <= generalization.GENERALIZATION_GOAL_SPREAD + 1e-6).all()
    # Both training regions are used.
    assert len({int(np.argmin(np.abs(g - centres).max(-1))) for g in goals}) == 2
    finals = np.array([o[-1, :2] - o[-1, 4:6] for o, _ in demos.episodes()])
    assert (np.linalg.norm(finals, axis=1) < 0.6).all()


def test_goal_region_reset_places_start_and_goal_in_their_regions():
    cell = (1, 5)
    result = evaluate(lambda o: np.zeros((len(o), 2)), "open_maze", 12, seed=0, record=True,
                      reset_fn=generalization.goal_region_reset(cell, 0.4))
    first = np.array([o[0] for o, _ in result.trajectories])
    start = envs.maze_cell_to_xy(envs.OPEN_MAZE, *envs.OPEN_MAZE_START_CELL)
    goal = envs.maze_cell_to_xy(envs.OPEN_MAZE, *cell)
    assert (np.abs(first[:, :2] - start) <= envs.START_SPREAD + 1e-6).all()
    assert (np.abs(first[:, 4:6] - goal) <= 0.4 + 1e-6).all()
    assert np.abs(first[:, 2:4]).max() == 0.0  # at rest
    # Same seed, other region: same start states (paired comparisons).
    other = evaluate(lambda o: np.zeros((len(o), 2)), "open_maze", 12, seed=0, record=True,
                     reset_fn=generalization.goal_region_reset((1, 1), 0.4))
    np.testing.assert_allclose(first[:, :2], [o[0, :2] for o, _ in other.trajectories])


def test_generalization_regions_and_configs():
    labels = [label for label, _ in generalization.generalization_regions()]
    assert labels == ["unseen (1, 1)", "seen (1, 2)", "unseen (1, 3)", "seen (1, 4)",
                      "unseen (1, 5)"]
    for name in ("generalization", "spiral"):
        config_type = results.get_experiment(name).config
        configs = {b: config_type.from_budget(get_budget(b)) for b in ("smoke", "book", "paper")}
        json.dumps({b: results.config_dict(c) for b, c in configs.items()})
        assert len({results.config_hash(c) for c in configs.values()}) == 3
        assert [r.method for r in configs["book"].runs] == ["BC", "DM only", "DBC"]


# ------------------------------------------------------------------ π_DM, metrics


def test_pi_dm_lowers_l_dm_toward_expert_like_pairs(spiral_demos):
    torch.manual_seed(0)
    states, actions, _, _ = normalized_pairs(spiral_demos)
    guide = DiffusionGuide(4, 2, width=64, depth=2)
    guide.fit(states, actions, steps=300, lr=1e-3, seed=0, progress=False)
    policy, history = train_policy(spiral_demos, steps=150, lr=1e-3, guide=guide, lam=1.0,
                                   bc=False, width=64, depth=2, seed=0, progress=False)
    dm = np.array(history["dm_loss"])
    assert np.isfinite(dm).all()
    assert dm[-30:].mean() < 0.7 * dm[:30].mean()
    # L_BC is not optimized (bc=False), yet the actions move toward the expert's: the
    # diffusion model scores the trained policy's pairs as more expert-like.
    untrained, _ = train_policy(spiral_demos, steps=1, lr=1e-9, guide=guide, lam=1.0,
                                bc=False, width=64, depth=2, seed=0, progress=False)

    def score(p):  # the same noise draws for both policies
        g = torch.Generator().manual_seed(0)
        return guide.score(states, p(states), n_draws=4, generator=g).mean().item()

    with torch.no_grad():
        assert score(policy) < score(untrained)


def test_action_manifold_stats_and_trajectory_distance():
    points = experts.SPIRAL_ACTIONS
    stats = spiral.action_manifold_stats(np.vstack([points, points + [0.3, 0.0]]))
    assert stats["fraction_near_points"] == 0.5
    assert stats["mean_nearest_point_distance"] == pytest.approx(0.15, abs=1e-6)
    a = np.zeros((2, 5, 4))
    b = a.copy()
    b[..., 1] = 2.0
    assert spiral.trajectory_distance(a, b) == pytest.approx(2.0)


# ------------------------------------------------------------------------ figures


def test_generalization_and_spiral_figures_draw_without_a_display(spiral_demos):
    assert matplotlib.get_backend().lower() == "agg"
    rng = np.random.default_rng(0)
    trajs = [np.c_[rng.normal(size=(5, 4)), np.zeros((5, 2))] for _ in range(3)]
    fig = plotting.plot_generalization(
        envs.OPEN_MAZE, envs.OPEN_MAZE_START_CELL, envs.OPEN_MAZE_TRAIN_GOAL_CELLS,
        envs.OPEN_MAZE_UNSEEN_GOAL_CELLS, 0.4, trajs,
        {"BC": (trajs, np.array([True, False, True])), "DBC": (trajs, np.ones(3, bool))})
    assert len(fig.axes) == 3 and all(ax.get_xlabel() == "x" for ax in fig.axes)
    ax = plotting.plot_action_samples(rng.normal(size=(50, 2)), experts.SPIRAL_ACTIONS,
                                      others={"BC": rng.normal(size=(10, 2))})
    assert ax.get_xlabel() and ax.get_ylabel()
    states = np.stack([o for o, _ in spiral_demos.episodes()])
    fig2 = plotting.plot_spiral_trajectories(states, {"BC": states, "DM only": states + 0.1})
    assert len(fig2.axes) == 2 and fig2.axes[0].get_ylabel() == "y"
    plt.close("all")


def test_generalization_figure_draws_each_outcome_in_its_colour():
    """Fig. 4a: each policy panel draws every one of its trajectories once, reached ones
    in green (C2) and failed ones in red (C3), and its title gives the share reached."""
    from matplotlib.colors import to_rgba

    rng = np.random.default_rng(1)
    trajs = [np.c_[rng.normal(size=(6, 4)), np.zeros((6, 2))] for _ in range(5)]
    success = np.array([True, False, False, True, False])
    fig = plotting.plot_generalization(
        envs.OPEN_MAZE, envs.OPEN_MAZE_START_CELL, envs.OPEN_MAZE_TRAIN_GOAL_CELLS,
        envs.OPEN_MAZE_UNSEEN_GOAL_CELLS, 0.4, trajs[:2], {"BC": (trajs, success)})
    demo_ax, bc_ax = fig.axes
    paths = [line for line in bc_ax.lines if line.get_linestyle() == "-"]
    assert len(paths) == len(trajs), "each trajectory is drawn once"
    colour = {tuple(np.round(line.get_xydata(), 6).ravel()): line.get_color() for line in paths}
    for traj, reached in zip(trajs, success):
        drawn = colour[tuple(np.round(traj[:, :2], 6).ravel())]
        assert to_rgba(drawn) == to_rgba("C2" if reached else "C3"), (reached, drawn)
    assert "40% reached" in bc_ax.get_title()
    assert len([line for line in demo_ax.lines if line.get_linestyle() == "-"]) == 2
    plt.close("all")
