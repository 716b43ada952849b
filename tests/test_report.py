"""The statistics the book prints, on inputs whose answer is known: the bootstrap
intervals and the per-seed summaries (dbc_lite.report)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from dbc_lite import paper
from dbc_lite.experiments.base import COLUMNS
from dbc_lite.report import bootstrap_ci, success_ci, summarize


def _rows(experiment, task, values: dict, metric="success_rate"):
    """``{(method, variant): [value per seed]}`` -> result rows, seeds 1, 2, ..."""
    return [[experiment, task, method, variant, seed, metric, v]
            for (method, variant), vs in values.items() for seed, v in enumerate(vs, 1)]


def _df(rows) -> pd.DataFrame:
    return pd.DataFrame(rows, columns=COLUMNS)


# ----------------------------------------------------------------- intervals


def test_bootstrap_ci_of_a_constant_is_that_constant():
    assert bootstrap_ci(np.full(50, 0.7)) == pytest.approx((0.7, 0.7))


@pytest.mark.parametrize("level, z", [(0.95, 1.959964), (0.5, 0.674490)])
def test_bootstrap_ci_of_a_proportion_matches_the_normal_interval(level, z):
    """300 successes in 1000 trials: mean 0.3, standard error sqrt(0.21 / 1000)."""
    values = np.r_[np.ones(300), np.zeros(700)]
    lo, hi = bootstrap_ci(values, n_boot=20_000, level=level)
    half = z * math.sqrt(0.3 * 0.7 / 1000)
    assert lo == pytest.approx(0.3 - half, abs=0.003)
    assert hi == pytest.approx(0.3 + half, abs=0.003)
    assert bootstrap_ci(values, n_boot=20_000, level=level) == (lo, hi)  # seeded


def test_success_ci_pools_the_episodes_of_one_configuration():
    """50 % and 70 % of 100 episodes each: 120 of 200 pooled; other rows are ignored."""
    df = _df(_rows("maze", "maze", {("DBC", "λ=5"): [50.0, 70.0], ("BC", "λ=5"): [0.0, 0.0],
                                    ("DBC", "λ=30"): [100.0, 100.0]})
             + _rows("maze", "maze", {("DBC", "λ=5"): [600.0, 600.0]}, "mean_episode_length"))
    lo, hi = success_ci(df, "DBC", "λ=5", episodes=100)
    half = 100 * 1.959964 * math.sqrt(0.6 * 0.4 / 200)
    assert lo == pytest.approx(60 - half, abs=0.8)
    assert hi == pytest.approx(60 + half, abs=0.8)
    assert success_ci(df, "DBC", "λ=30", episodes=100) == pytest.approx((100.0, 100.0))
    assert success_ci(df, "BC", "λ=5", episodes=100) == pytest.approx((0.0, 0.0))


def test_summarize_gives_mean_std_seeds_and_the_papers_value():
    df = _df(_rows("maze", "maze", {("BC", "ours"): [70.0, 80.0, 90.0],
                                    ("DBC", "ours, λ=5"): [90.0, 94.0]})
             + _rows("g", "open_maze", {("DBC", "seen"): [40.0, 60.0]})
             + _rows("maze", "maze", {("BC", "ours"): [5.0, 7.0, 9.0]}, "train_seconds"))
    s = summarize(df).set_index(["task", "method", "variant"])
    assert list(s["seeds"]) == [3, 2, 2]
    assert s.loc[("maze", "BC", "ours"), "mean"] == pytest.approx(80.0)
    assert s.loc[("maze", "BC", "ours"), "std"] == pytest.approx(10.0)
    assert s.loc[("maze", "DBC", "ours, λ=5"), "std"] == pytest.approx(math.sqrt(8.0))
    assert s.loc[("maze", "BC", "ours"), "paper"] == paper.TABLE1[("BC", "maze")][0]
    assert s.loc[("maze", "DBC", "ours, λ=5"), "paper"] == paper.TABLE1[("DBC", "maze")][0]
    assert np.isnan(s.loc[("open_maze", "DBC", "seen"), "paper"])  # not in Table 1
    t = summarize(df, "train_seconds")
    assert t["mean"].tolist() == [7.0] and t["paper"].isna().all()
