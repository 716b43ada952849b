"""The stricter generalization test (chapter "Generalization"): the row-first expert
reaches every region, the nearest-seen-goal reference reaches the seen regions and none of
the unseen ones, the regions are far enough apart for that, and the verdicts gain the two
comparisons with that reference."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from dbc_book import results

from dbc_lite import envs, experts
from dbc_book.budget import get_budget
from dbc_book.experiments import generalization

STRICT = generalization.StrictGeneralizationConfig.from_budget(get_budget("smoke"))
ALL_CELLS = generalization.STRICT_TRAIN_GOAL_CELLS + generalization.STRICT_UNSEEN_GOAL_CELLS


def _centre(cell):
    return envs.maze_cell_to_xy(envs.OPEN_MAZE, *cell)


@pytest.mark.parametrize("cell", ALL_CELLS)
def test_row_first_expert_reaches_every_region(cell):
    result = generalization.evaluate_goal_region(STRICT.expert().act, cell, 30, seed=3,
                                            record=True)
    assert result.success_rate == 100.0
    # It bends: until it is within the tolerance of the goal's row it keeps its column.
    for obs, _ in result.trajectories:
        off_row = np.abs(obs[:, 1] - obs[:, 5]) > STRICT.row_tolerance + 0.05
        assert off_row[0] and np.abs(obs[off_row, 0] - obs[0, 0]).max() < 1e-3


def test_row_first_expert_moves_along_the_column_until_the_goals_row():
    expert = experts.RowFirstExpert(envs.OPEN_MAZE, row_tolerance=0.3)
    # At rest, goal up and to the left: the action is straight up (no x component).
    a = expert.act(np.array([0.0, -2.0, 0.0, 0.0, -2.0, 0.0], dtype=np.float32))
    np.testing.assert_allclose(a, [0.0, 1.0])
    # Within the tolerance of the goal's row: aimed at the goal itself.
    a = expert.act(np.array([0.0, -0.2, 0.0, 0.0, -2.0, 0.0], dtype=np.float32))
    np.testing.assert_allclose(a, np.clip(10.0 * np.array([-2.0, 0.2]), -1, 1))
    # Batched like the straight expert.
    assert expert.act(np.zeros((4, 6), dtype=np.float32)).shape == (4, 2)


@pytest.mark.parametrize("cell", ALL_CELLS)
def test_stopping_at_the_nearest_seen_goal_scores_only_on_seen_goals(cell):
    act = STRICT.references()[generalization.NEAREST_SEEN_GOAL]
    result = generalization.evaluate_goal_region(act, cell, 30, seed=3)
    if cell in generalization.STRICT_TRAIN_GOAL_CELLS:
        assert result.success_rate == 100.0
    else:
        assert result.success_rate == 0.0
        assert result.final_distance.min() > envs.SUCCESS_DISTANCE


def test_unseen_regions_are_beyond_reach_of_the_seen_ones():
    """Every unseen goal is further than the success distance from every seen goal: the
    paper's regions (one cell apart) are not, which is why stopping there scored."""
    spread = STRICT.goal_spread

    def gap(a, b):  # the smallest distance between two squares of half-width ``spread``
        d = np.maximum(np.abs(_centre(a) - _centre(b)) - 2 * spread, 0.0)
        return float(np.linalg.norm(d))

    for unseen in generalization.STRICT_UNSEEN_GOAL_CELLS:
        assert min(gap(unseen, s) for s in generalization.STRICT_TRAIN_GOAL_CELLS) \
            > envs.SUCCESS_DISTANCE
    assert min(gap((1, 3), s) for s in envs.OPEN_MAZE_TRAIN_GOAL_CELLS) \
        < envs.SUCCESS_DISTANCE


def test_nearest_seen_goal_moves_the_goal_into_the_nearest_seen_region():
    seen = []
    act = generalization.nearest_seen_goal_act(
        type("Probe", (), {"act": lambda self, o: seen.append(o.copy()) or o[..., :2]})(),
        generalization.STRICT_TRAIN_GOAL_CELLS, 0.4)
    obs = np.zeros((3, 6), dtype=np.float32)
    obs[:, 4:6] = [[-2.0, 0.0], [2.1, 0.1], [-2.1, 2.1]]  # (3, 1), (3, 5), inside (1, 1)
    act(obs)
    np.testing.assert_allclose(seen[0][:, 4:6], [[-2.0, 1.6], [2.1, 1.6], [-2.1, 2.1]],
                               atol=1e-6)
    np.testing.assert_allclose(obs[:, 4:6], [[-2.0, 0.0], [2.1, 0.1], [-2.1, 2.1]])


def test_strict_config_keeps_the_paper_test_and_has_its_own_seeds():
    book = generalization.StrictGeneralizationConfig.from_budget(get_budget("book"))
    assert book.seed_list() == [1, 2, 3, 4, 5]
    assert STRICT.seed_list() == list(get_budget("smoke").seeds)
    labels = [label for label, _ in STRICT.regions()]
    assert labels == ["seen (1, 1)", "seen (1, 5)", "unseen (3, 1)", "unseen (3, 5)"]
    assert list(book.eval_regions) == labels
    paper_test = generalization.GeneralizationConfig.from_budget(get_budget("book"))
    assert [label for label, _ in paper_test.regions()] == list(paper_test.eval_regions)
    assert list(paper_test.references()) == ["Expert"]
    assert results.config_hash(book) != results.config_hash(paper_test)


def _strict_df(bc_unseen, dm_unseen, nearest_unseen=0.0):
    rows = []
    for seed, (bc, dm) in enumerate(zip(bc_unseen, dm_unseen), start=1):
        for method, unseen in (("BC", bc), ("DM only", dm), ("DBC", bc),
                               ("Expert", 100.0), (generalization.NEAREST_SEEN_GOAL,
                                                   nearest_unseen)):
            for label, _ in STRICT.regions():
                success = unseen if label.startswith("unseen") else 100.0
                rows.append(["generalization_strict", "open_maze", method, label, seed,
                             "success_rate", success])
                rows.append(["generalization_strict", "open_maze", method, label, seed,
                             "final_distance", 0.3 if success == 100.0 else 1.5])
                rows.append(["generalization_strict", "open_maze", method, label, seed,
                             "action_error", 0.1])
    return pd.DataFrame(rows, columns=results.COLUMNS)


def test_strict_verdicts_compare_each_policy_with_stopping_at_the_nearest_seen_goal():
    df = _strict_df([20.0, 30.0, 10.0, 25.0, 15.0], [0.0, 0.0, 0.0, 0.0, 0.0])
    table = generalization.generalization_verdicts(df).set_index("the paper's claim")
    vs_nearest = [c for c in table.index if "nearest seen goal" in c]
    assert len(vs_nearest) == 2
    assert table.loc[vs_nearest[0], "verdict"] == "reproduced"      # π_BC > 0
    assert table.loc[vs_nearest[1], "verdict"] == "inconclusive"    # π_DM = 0 every seed
    claims = generalization.generalization_claims(df)
    said = dict(zip(claims["what we measure"], claims["ours"]))
    assert said["success of the expert stopping at the nearest seen goal, unseen goals "
                "(seen goals)"].startswith("0.0")
    assert said["π_BC: final distance to the goal, unseen goals (seen goals)"] \
        .startswith("1.50")
    # The paper's test has no such rows.
    paper_rows = df[df.method != generalization.NEAREST_SEEN_GOAL]
    assert not any("nearest" in c for c in
                   generalization.generalization_verdicts(paper_rows)["the paper's claim"])
