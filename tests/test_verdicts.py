"""The statistics and verdicts the book prints, on inputs whose answer is known: the
bootstrap intervals, the per-seed summaries, the loss landscape of chapter 2, and the
claims tables that say whether the paper's orderings are reproduced."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest
import torch
from torch import nn

from dbc_lite import paper
from dbc_lite.core.demonstrations import Normalizer
from dbc_lite.core.diffusion import DDPM
from dbc_lite.experiments import ablations, generative_models, section54
from dbc_lite.experiments.base import COLUMNS
from dbc_lite.guides import DiffusionGuide, score_action_grid
from dbc_lite.report import (CONTRADICTED, INCONCLUSIVE, REPRODUCED, bootstrap_ci, success_ci,
                             summarize)


def _rows(experiment, task, values: dict, metric="success_rate"):
    """``{(method, variant): [value per seed]}`` -> result rows, seeds 1, 2, ..."""
    return [[experiment, task, method, variant, seed, metric, v]
            for (method, variant), vs in values.items() for seed, v in enumerate(vs, 1)]


def _df(rows) -> pd.DataFrame:
    return pd.DataFrame(rows, columns=COLUMNS)


def _claims_by_ordering(claims: pd.DataFrame) -> dict[str, str]:
    return dict(zip(claims["the paper's claim"], claims["verdict"]))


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


# ----------------------------------------------------------- loss landscape


class _PointMassEps(nn.Module):
    """The exact ε-predictor when every expert pair is x*: ε̂ = (x_n − sqrt(ᾱ) x*)/sqrt(1−ᾱ),
    so that L_diff(x_0) = ᾱ/(1−ᾱ) ||x_0 − x*||² / dim whatever the noise."""

    def __init__(self, x_star: torch.Tensor, alpha_bars: torch.Tensor):
        super().__init__()
        self.x_star, self.alpha_bars = x_star, alpha_bars

    def forward(self, x, n):
        ab = self.alpha_bars[n].unsqueeze(-1)
        return (x - ab.sqrt() * self.x_star) / (1 - ab).sqrt()


def test_score_action_grid_is_the_squared_distance_to_the_experts_action():
    rng = np.random.default_rng(0)
    obs_norm = Normalizer(rng.normal([1.0, -2.0], [0.5, 2.0], size=(500, 2)))
    act_norm = Normalizer(rng.normal([0.2, -0.1], [0.4, 0.3], size=(500, 2)))
    obs, expert_action = np.array([1.2, -1.0], np.float32), torch.tensor([0.3, -0.5])
    x_star = torch.cat([obs_norm.normalize(torch.as_tensor(obs)), act_norm.normalize(expert_action)])
    guide = DiffusionGuide(2, 2)
    guide.ddpm = DDPM(4, n_steps=100, width=8, depth=1)
    guide.ddpm.eps_net = _PointMassEps(x_star, guide.ddpm.alpha_bars)

    gx, gy, values = score_action_grid(guide, obs_norm, act_norm, obs, resolution=21, n_draws=4)
    axis = np.linspace(-1, 1, 21, dtype=np.float32)
    np.testing.assert_array_equal(gx[0], axis)
    np.testing.assert_array_equal(gy[:, 0], axis)
    grid = torch.as_tensor(np.stack([gx.ravel(), gy.ravel()], 1))
    dist2 = (act_norm.normalize(grid) - x_star[2:]).pow(2).sum(1).numpy().reshape(gx.shape)
    # One constant for the whole grid: the draws (steps n) are shared by all its points.
    scale = values.sum() / dist2.sum()
    assert scale > 0
    np.testing.assert_allclose(values, scale * dist2, rtol=1e-4, atol=1e-7)
    i, j = np.unravel_index(values.argmin(), values.shape)
    assert (gx[i, j], gy[i, j]) == pytest.approx((0.3, -0.5), abs=1e-6)
    # Another state: every action scores worse, by the same amount.
    _, _, elsewhere = score_action_grid(guide, obs_norm, act_norm, obs + 1.0, resolution=21,
                                        n_draws=4)
    gap = elsewhere - values
    assert gap.min() > 0
    np.testing.assert_allclose(gap, gap.mean(), rtol=1e-3)


# ------------------------------------------------------------------- claims


def _table2_df(ours: dict[tuple[str, str], float]) -> pd.DataFrame:
    """Two seeds per (guide, variant), at mean ± 1."""
    return _df(_rows("generative_models", "maze",
                     {key: [v - 1.0, v + 1.0] for key, v in ours.items()}))


def test_table2_claims_each_way():
    # The paper: every guide with BC > without; EBM, VAE, DM with BC > BC alone and GAN
    # with BC < BC alone; DM > every other guide, with and without BC. Each side's two
    # seeds are at mean ∓ 1, so every paired difference is constant and its sign decides.
    ours = {("BC", "BC alone"): 80.0,
            ("EBM", "with BC (λ=0.03)"): 60.0, ("EBM", "without BC (λ=0.03)"): 70.0,
            ("VAE", "with BC (λ=3)"): 85.0, ("VAE", "without BC (λ=3)"): 40.0,
            ("GAN", "with BC (λ=20)"): 80.0, ("GAN", "without BC (λ=20)"): 50.0,
            ("DM", "with BC (λ=5)"): 90.0, ("DM", "without BC (λ=5)"): 55.0}
    verdicts = _claims_by_ordering(generative_models.table2_claims(_table2_df(ours)))
    assert verdicts["EBM: with BC > without BC"] == CONTRADICTED   # 60 < 70
    assert verdicts["VAE: with BC > without BC"] == REPRODUCED     # 85 > 40
    assert verdicts["EBM with BC > BC alone"] == CONTRADICTED      # 60 < 80
    assert verdicts["VAE with BC > BC alone"] == REPRODUCED        # 85 > 80
    assert verdicts["BC alone > GAN with BC"] == INCONCLUSIVE      # 80 = 80
    assert verdicts["DM with BC > BC alone"] == REPRODUCED         # 90 > 80
    for g in ("EBM", "VAE", "GAN"):                                # 90 > 60, 85, 80
        assert verdicts[f"DM with BC > {g} with BC (DM is the best guide)"] == REPRODUCED
    assert verdicts["DM without BC > EBM without BC (DM is the best guide)"] == CONTRADICTED
    assert verdicts["DM without BC > VAE without BC (DM is the best guide)"] == REPRODUCED
    assert verdicts["DM without BC > GAN without BC (DM is the best guide)"] == REPRODUCED
    assert len(verdicts) == 14
    # An ordering the paper has the other way round (GAN with BC < BC alone) is
    # reproduced when ours goes that way too.
    ours[("GAN", "with BC (λ=20)")] = 70.0
    verdicts = _claims_by_ordering(generative_models.table2_claims(_table2_df(ours)))
    assert verdicts["BC alone > GAN with BC"] == REPRODUCED


def _lambda_df(means: dict[float, float], spread: float) -> pd.DataFrame:
    return _df(_rows("lambda", "maze", {("BC" if lam == 0 else "DBC", f"λ={lam:g}"):
                                        [m - spread, m + spread] for lam, m in means.items()}))


def test_lambda_claims_reproduced():
    df = _lambda_df({0: 80.0, 1: 85.0, 2: 86.0, 5: 88.0, 10: 86.0, 20: 85.0}, spread=4.0)
    claims = ablations.lambda_claims(df)
    verdicts = _claims_by_ordering(claims)
    assert all(verdicts[f"DBC (λ={lam}) > BC"] == REPRODUCED for lam in (1, 2, 5, 10, 20))
    # "λ = 5 is the best λ": one ordering per other λ, each reproduced.
    assert all(verdicts[f"λ=5 > λ={lam} (λ=5 is the best λ)"] == REPRODUCED
               for lam in (1, 2, 10, 20))
    assert len(verdicts) == 9
    row = claims[claims["the paper's claim"] == "λ=5 > λ=10 (λ=5 is the best λ)"].iloc[0]
    assert row["ours"] == "88.0 ± 5.7 vs 86.0 ± 5.7" and row["seeds"] == 2
    assert row["mean difference"] == "+2.0"


def test_lambda_claims_not_reproduced():
    df = _lambda_df({0: 90.0, 1: 60.0, 2: 70.0, 5: 75.0, 10: 95.0, 20: 80.0}, spread=1.0)
    verdicts = _claims_by_ordering(ablations.lambda_claims(df))
    assert verdicts["DBC (λ=1) > BC"] == CONTRADICTED and verdicts["DBC (λ=10) > BC"] == REPRODUCED
    # λ = 10, not 5, is our best: "λ = 5 is the best λ" is contradicted against it.
    assert verdicts["λ=5 > λ=10 (λ=5 is the best λ)"] == CONTRADICTED
    assert verdicts["λ=5 > λ=20 (λ=5 is the best λ)"] == CONTRADICTED
    assert verdicts["λ=5 > λ=1 (λ=5 is the best λ)"] == REPRODUCED


@pytest.mark.parametrize("normalized, unnormalized, verdict",
                         [(85.0, 75.0, REPRODUCED), (70.0, 80.0, CONTRADICTED),
                          (78.0, 78.0, INCONCLUSIVE)])
def test_normalization_claims_each_way(normalized, unnormalized, verdict):
    # The paper: DBC 86.99 with L_DM > 80.20 with L_agent alone.
    values = {("DBC", "L_DM (Eq. 5), λ=5"): [normalized - 2, normalized + 2],
              ("DBC, unnormalized", "L_agent alone, λ=5"): [unnormalized - 2, unnormalized + 2]}
    df = _df(_rows("normalization", "maze", values)
             + _rows("normalization", "maze", {k: [0.1, 0.2] for k in values}, "final_bc_loss"))
    claims = ablations.normalization_claims(df)
    assert claims["verdict"].tolist() == [verdict]
    assert claims["paper"].tolist() == [f"{paper.TABLE1[('DBC', 'maze')][0]:.2f} vs "
                                        f"{paper.UNNORMALIZED_MAZE:.2f}"]
    assert claims["ours"].tolist() == [f"{normalized:.1f} ± 2.8 vs {unnormalized:.1f} ± 2.8"]
    assert claims["mean difference"].tolist() == [f"{normalized - unnormalized:+.1f}"]


def _generalization_df(unseen: dict[str, tuple[list, list]], seen: dict[str, float]):
    """Success per (method, seed) on each unseen region (three values per seed) and on
    both seen regions (one value); action errors 0.1 (unseen) and 0.05 (seen)."""
    rows = []
    regions = section54.generalization_regions()
    for method in ("Expert", "BC", "DM only", "DBC"):
        for seed in (1, 2):
            per_region = iter(unseen[method][seed - 1])
            for label, _ in regions:
                is_unseen = label.startswith("unseen")
                rate = next(per_region) if is_unseen else seen[method]
                rows.append(["generalization", "open_maze", method, label, seed,
                             "success_rate", rate])
                rows.append(["generalization", "open_maze", method, label, seed,
                             "action_error", 0.1 if is_unseen else 0.05])
    return _df(rows)


@pytest.mark.parametrize("bc_unseen, expected", [
    (([0.0, 30.0, 0.0], [30.0, 30.0, 30.0]), "20.0 ± 14.1 (95.0 ± 0.0)"),  # BC fails there
    (([90.0, 90.0, 90.0], [96.0, 96.0, 96.0]), "93.0 ± 4.2 (95.0 ± 0.0)"),  # it does not
])
def test_generalization_claims_report_unseen_and_seen_success_per_method(bc_unseen, expected):
    unseen = {"Expert": ([100.0] * 3, [100.0] * 3), "BC": bc_unseen,
              "DM only": ([40.0] * 3, [60.0] * 3), "DBC": ([70.0] * 3, [70.0] * 3)}
    seen = {"Expert": 100.0, "BC": 95.0, "DM only": 80.0, "DBC": 97.0}
    claims = section54.generalization_claims(_generalization_df(unseen, seen))
    ours = dict(zip(claims["what we measure"], claims["ours"]))
    said = dict(zip(claims["what we measure"], claims["paper's claim"]))
    key = "π_BC success, unseen goals (seen goals)"
    assert ours[key] == expected
    assert said[key] == paper.SECTION54_CLAIMS["generalization"]["bc_unseen"]
    assert ours["π_DM success, unseen goals (seen goals)"] == "50.0 ± 14.1 (80.0 ± 0.0)"
    assert ours["DBC success, unseen goals (seen goals)"] == "70.0 ± 0.0 (97.0 ± 0.0)"
    errors = [v for k, v in ours.items() if "action error" in k]
    assert errors == ["0.100 ± 0.000 (0.050 ± 0.000)"] * 3


def test_spiral_claims_report_each_measure_of_its_row():
    values = {}
    for method, (train, new) in {"BC": (0.1, 0.3), "DM only": (0.8, 1.2),
                                 "DBC": (0.2, 0.4)}.items():
        values[(method, "training starts", "trajectory_distance")] = [train, train]
        values[(method, "new starts", "trajectory_distance")] = [new - 0.1, new + 0.1]
    values[("diffusion model", "action samples", "fraction_near_points")] = [0.2, 0.4]
    values[("diffusion model", "action samples", "mean_nearest_point_distance")] = [0.5, 0.5]
    values[("DM only", "actions on expert states", "fraction_near_points")] = [0.9, 0.9]
    values[("BC", "actions on expert states", "fraction_near_points")] = [0.1, 0.1]
    df = _df([["spiral", "spiral", m, v, seed, metric, x]
              for (m, v, metric), xs in values.items() for seed, x in enumerate(xs, 1)])
    claims = section54.spiral_claims(df)
    said = paper.SECTION54_CLAIMS["spiral"]
    ours = dict(zip(claims["paper's claim"], claims["ours"]))
    assert ours[said["bc_follows"]] == "0.10 ± 0.00; 0.30 ± 0.14"
    assert ours[said["dm_deviates"]] == "0.80 ± 0.00; 1.20 ± 0.14"
    assert ours[said["dm_samples"]] == "0.30 ± 0.14; 0.50 ± 0.00"
    assert claims["ours"].iloc[2] == "0.20 ± 0.00; 0.40 ± 0.14"  # DBC
    assert claims["ours"].iloc[4] == "0.90 ± 0.00 (0.10 ± 0.00)"  # π_DM's (π_BC's) share
