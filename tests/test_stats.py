"""The statistics the book prints, on inputs whose answer is known: the intervals of a
mean over seeds and the per-seed summaries (dbc_book.stats)."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from dbc_book import paper_numbers, stats
from dbc_book.experiments.base import COLUMNS
from dbc_book.stats import mean_interval, success_ci, summarize


def _rows(experiment, task, values: dict, metric="success_rate"):
    """``{(method, variant): [value per seed]}`` -> result rows, seeds 1, 2, ..."""
    return [[experiment, task, method, variant, seed, metric, v]
            for (method, variant), vs in values.items() for seed, v in enumerate(vs, 1)]


def _df(rows) -> pd.DataFrame:
    return pd.DataFrame(rows, columns=COLUMNS)


# ----------------------------------------------------------------- intervals


def test_mean_interval_of_a_constant_is_that_constant():
    assert mean_interval(np.full(5, 0.7)) == pytest.approx((0.7, 0.7))
    assert all(map(math.isnan, mean_interval([3.0])))  # one value: no interval


def test_mean_interval_is_the_t_interval():
    """Mean 2, sample standard deviation 1 over 4 values: 2 ± 3.182 / 2."""
    lo, hi = mean_interval([1.0, 2.0, 3.0, 2.0])
    half = 3.182446 * math.sqrt(2 / 3) / 2
    assert (lo, hi) == pytest.approx((2 - half, 2 + half), abs=1e-6)


def test_success_ci_is_an_interval_over_seeds_of_one_configuration():
    """Seeds at 50, 70 and 60 %: mean 60, standard deviation 10 over 3 seeds, whatever the
    number of episodes behind each; other variants and metrics are ignored."""
    df = _df(_rows("maze", "maze", {("DBC", "λ=5"): [50.0, 70.0, 60.0],
                                    ("BC", "λ=5"): [0.0, 0.0, 0.0],
                                    ("DBC", "λ=30"): [100.0, 100.0, 100.0]})
             + _rows("maze", "maze", {("DBC", "λ=5"): [600.0] * 3}, "mean_episode_length"))
    lo, hi = success_ci(df, "DBC", "λ=5")
    half = 4.302653 * 10 / math.sqrt(3)
    assert (lo, hi) == pytest.approx((60 - half, 60 + half), abs=1e-4)
    assert success_ci(df, "DBC", "λ=30") == pytest.approx((100.0, 100.0))
    assert success_ci(df, "BC", "λ=5") == pytest.approx((0.0, 0.0))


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
    assert s.loc[("maze", "BC", "ours"), "paper"] == paper_numbers.TABLE1[("BC", "maze")][0]
    assert s.loc[("maze", "DBC", "ours, λ=5"), "paper"] == paper_numbers.TABLE1[("DBC", "maze")][0]
    assert np.isnan(s.loc[("open_maze", "DBC", "seen"), "paper"])  # not in Table 1
    t = summarize(df, "train_seconds")
    assert t["mean"].tolist() == [7.0] and t["paper"].isna().all()


def test_describe_says_a_stored_tables_budget_in_a_readers_words():
    meta = {"budget": "book", "seeds": [1, 2], "wall_seconds": 600.0,
            "date": "2026-12-18T19:47:27+00:00",
            "machine": {"cpu_count": 2, "torch_threads": 1},
            "config": {"budget": {"eval_episodes": 100, "policy_steps": 10000,
                                  "dm_steps": 10000}}}
    assert stats.describe(meta) == (
        "the full budget: seeds [1, 2], 100 evaluation episodes per seed, 10,000 policy "
        "steps, 10,000 diffusion-model steps; 10 min on 2 CPU cores (1 torch thread), "
        "2026-12-18")
