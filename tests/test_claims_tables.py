"""Each chapter's claims table on rows where its verdict is known each way: which
orderings of the paper it states, which numbers it sets beside them, and the verdict the
book's rule gives (the rule itself: tests/test_verdict_rule.py)."""

from __future__ import annotations

import pandas as pd
import pytest

from dbc_book import paper_numbers
from dbc_book.experiments import (ablations, generalization, generative_models, maze,
                                  spiral, table1)
from dbc_book.experiments.base import COLUMNS
from dbc_book.stats import CONTRADICTED, INCONCLUSIVE, REPRODUCED



def _df(experiment, task, values: dict, metric="success_rate") -> pd.DataFrame:
    """``{(method, variant): [value per seed]}`` -> result rows, seeds 1, 2, ..."""
    return pd.DataFrame([[experiment, task, m, v, seed, metric, x]
                         for (m, v), xs in values.items() for seed, x in enumerate(xs, 1)],
                        columns=COLUMNS)


def _verdicts(claims: pd.DataFrame) -> dict[str, str]:
    return dict(zip(claims["the paper's claim"], claims["verdict"]))


UP, DOWN, FLAT = [2.0, 3.0, 4.0], [-4.0, -3.0, -2.0], [-1.0, 0.0, 1.0]


def _plus(base, shift):
    return [b + s for b, s in zip(base, shift)]


def test_maze_claims_each_way():
    bc = [90.0, 80.0, 85.0]
    df = _df("maze", "maze", {("BC", "ours data"): bc, ("DBC", "ours data, λ=5"): _plus(bc, UP),
                              ("DBC", "ours data, λ=30"): _plus(bc, DOWN),
                              ("BC", "authors data"): bc,
                              ("DBC", "authors data, λ=5"): _plus(bc, FLAT)})
    assert _verdicts(maze.maze_claims(df)) == {
        "DBC (λ=5) > BC, our expert's data": REPRODUCED,
        "DBC (λ=30) > BC, our expert's data": CONTRADICTED,
        "DBC (λ=5) > BC, the authors' data": INCONCLUSIVE}


def test_table1_claims_each_way_and_the_walker_tie():
    base = [60.0, 70.0, 65.0]
    df = pd.concat([
        _df("benchmark", "fetch_push", {("BC", "e"): base, ("DBC", "e"): _plus(base, UP),
                                        ("Implicit BC", "e"): _plus(base, [4.0, 5.0, 6.0]),
                                        ("Diffusion Policy", "e"): _plus(_plus(base, UP), FLAT)}),
        _df("benchmark", "walker", {("BC", "w"): [6000.0, 6100.0, 5900.0],
                                    ("DBC", "w"): [6010.0, 6050.0, 5990.0],
                                    ("Diffusion Policy", "w"): [6000.0, 6100.0, 5900.0]},
            "return")])
    claims = table1.table1_claims(df)
    got = dict(zip(zip(claims.task, claims["the paper's claim"]), claims.verdict))
    assert got == {("fetch_push", "DBC > BC"): REPRODUCED,
                   ("fetch_push", "DBC > Implicit BC"): CONTRADICTED,
                   ("fetch_push", "DBC > Diffusion Policy"): INCONCLUSIVE,
                   ("walker", "DBC ≈ BC"): REPRODUCED,           # within ±353
                   ("walker", "DBC > Diffusion Policy"): INCONCLUSIVE}
    walker_bc = claims[(claims.task == "walker") & (claims["the paper's claim"] == "DBC ≈ BC")]
    assert "margin ±353" in walker_bc["95% interval"].item()
    far = df.copy()
    far.loc[(far.task == "walker") & (far.method == "DBC"), "value"] += 1000.0
    claims = table1.table1_claims(far)
    assert claims[claims["the paper's claim"] == "DBC ≈ BC"].verdict.item() == CONTRADICTED


def test_table1_claims_refuse_cells_without_the_same_seeds():
    df = _df("benchmark", "fetch_push", {("BC", "e"): [1.0, 2.0, 3.0], ("DBC", "e"): [1.0, 2.0]})
    with pytest.raises(ValueError, match="do not share their seeds"):
        table1.table1_claims(df)


def _fig4a_df(bc_unseen, dm_unseen, bc_seen=100.0) -> pd.DataFrame:
    rows = []
    for method, unseen in (("BC", bc_unseen), ("DM only", dm_unseen)):
        for seed in (1, 2, 3):
            for label, _ in generalization.generalization_regions():
                rate = unseen[seed - 1] if label.startswith("unseen") else bc_seen
                rows.append(["generalization", "open_maze", method, label, seed,
                             "success_rate", rate])
    return pd.DataFrame(rows, columns=COLUMNS)


def test_generalization_verdicts_each_way():
    v = _verdicts(generalization.generalization_verdicts(
        _fig4a_df([20.0, 30.0, 10.0], [62.0, 68.0, 55.0])))
    assert list(v.values()) == [REPRODUCED, REPRODUCED]   # BC fails, π_DM does better
    v = _verdicts(generalization.generalization_verdicts(
        _fig4a_df([100.0] * 3, [60.0, 50.0, 70.0])))
    assert list(v.values()) == [INCONCLUSIVE, CONTRADICTED]


def test_spiral_verdicts_each_way():
    def df(bc, dm):
        return pd.DataFrame(
            [["spiral", "spiral", m, start, seed, "trajectory_distance", x]
             for m, xs in (("BC", bc), ("DM only", dm)) for start in ("training starts",
                                                                       "new starts")
             for seed, x in enumerate(xs, 1)], columns=COLUMNS)
    assert spiral.spiral_verdicts(df([0.1, 0.2, 0.3], [1.0, 0.9, 1.1])).verdict.tolist() \
        == [REPRODUCED, REPRODUCED]
    assert spiral.spiral_verdicts(df([1.0, 0.9, 1.1], [0.1, 0.2, 0.3])).verdict.tolist() \
        == [CONTRADICTED, CONTRADICTED]


def _rows(experiment, task, values: dict, metric="success_rate"):
    """``{(method, variant): [value per seed]}`` -> result rows, seeds 1, 2, ..."""
    return [[experiment, task, method, variant, seed, metric, v]
            for (method, variant), vs in values.items() for seed, v in enumerate(vs, 1)]


def _frame(rows) -> pd.DataFrame:
    return pd.DataFrame(rows, columns=COLUMNS)


def _claims_by_ordering(claims: pd.DataFrame) -> dict[str, str]:
    return dict(zip(claims["the paper's claim"], claims["verdict"]))



def _table2_df(ours: dict[tuple[str, str], float]) -> pd.DataFrame:
    """Two seeds per (guide, variant), at mean ± 1."""
    return _frame(_rows("generative_models", "maze",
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
    return _frame(_rows("lambda", "maze", {("BC" if lam == 0 else "DBC", f"λ={lam:g}"):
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
    df = _frame(_rows("normalization", "maze", values)
             + _rows("normalization", "maze", {k: [0.1, 0.2] for k in values}, "final_bc_loss"))
    claims = ablations.normalization_claims(df)
    assert claims["verdict"].tolist() == [verdict]
    assert claims["paper"].tolist() == [f"{paper_numbers.TABLE1[('DBC', 'maze')][0]:.2f} vs "
                                        f"{paper_numbers.UNNORMALIZED_MAZE:.2f}"]
    assert claims["ours"].tolist() == [f"{normalized:.1f} ± 2.8 vs {unnormalized:.1f} ± 2.8"]
    assert claims["mean difference"].tolist() == [f"{normalized - unnormalized:+.1f}"]


def _regions_df(unseen: dict[str, tuple[list, list]], seen: dict[str, float]):
    """Success per (method, seed) on each unseen region (three values per seed) and on
    both seen regions (one value); action errors 0.1 (unseen) and 0.05 (seen)."""
    rows = []
    regions = generalization.generalization_regions()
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
    return _frame(rows)


@pytest.mark.parametrize("bc_unseen, expected", [
    (([0.0, 30.0, 0.0], [30.0, 30.0, 30.0]), "20.0 ± 14.1 (95.0 ± 0.0)"),  # BC fails there
    (([90.0, 90.0, 90.0], [96.0, 96.0, 96.0]), "93.0 ± 4.2 (95.0 ± 0.0)"),  # it does not
])
def test_generalization_claims_report_unseen_and_seen_success_per_method(bc_unseen, expected):
    unseen = {"Expert": ([100.0] * 3, [100.0] * 3), "BC": bc_unseen,
              "DM only": ([40.0] * 3, [60.0] * 3), "DBC": ([70.0] * 3, [70.0] * 3)}
    seen = {"Expert": 100.0, "BC": 95.0, "DM only": 80.0, "DBC": 97.0}
    claims = generalization.generalization_claims(_regions_df(unseen, seen))
    ours = dict(zip(claims["what we measure"], claims["ours"]))
    said = dict(zip(claims["what we measure"], claims["paper's claim"]))
    key = "π_BC success, unseen goals (seen goals)"
    assert ours[key] == expected
    assert said[key] == paper_numbers.SECTION54_CLAIMS["generalization"]["bc_unseen"]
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
    df = _frame([["spiral", "spiral", m, v, seed, metric, x]
              for (m, v, metric), xs in values.items() for seed, x in enumerate(xs, 1)])
    claims = spiral.spiral_claims(df)
    said = paper_numbers.SECTION54_CLAIMS["spiral"]
    ours = dict(zip(claims["paper's claim"], claims["ours"]))
    assert ours[said["bc_follows"]] == "0.10 ± 0.00; 0.30 ± 0.14"
    assert ours[said["dm_deviates"]] == "0.80 ± 0.00; 1.20 ± 0.14"
    assert ours[said["dm_samples"]] == "0.30 ± 0.14; 0.50 ± 0.00"
    assert claims["ours"].iloc[2] == "0.20 ± 0.00; 0.40 ± 0.14"  # DBC
    assert claims["ours"].iloc[4] == "0.90 ± 0.00 (0.10 ± 0.00)"  # π_DM's (π_BC's) share
