"""The book's one verdict rule (dbc_lite.report.decide) on inputs whose answer is known,
and each claims function of the chapters on rows where its verdict is known each way."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from dbc_lite import paper, report
from dbc_lite.experiments import ablations, generative_models, maze, section54, table1
from dbc_lite.experiments.base import COLUMNS
from dbc_lite.report import (CONTRADICTED, INCONCLUSIVE, REPRODUCED, WALKER_TIE_MARGIN,
                             decide)


def _s(values, seeds=None) -> pd.Series:
    return pd.Series(values, index=seeds or range(1, len(values) + 1), dtype=float)


# ------------------------------------------------------------------------- the rule


def test_constant_differences_give_a_degenerate_interval_at_that_value():
    d = decide(_s([95.0, 96.0, 90.0]), _s([93.0, 94.0, 88.0]))  # +2 on every seed
    assert (d.low, d.high) == pytest.approx((2.0, 2.0))
    assert d.mean_difference == pytest.approx(2.0)
    assert d.verdict == REPRODUCED and d.n_seeds == 3 and d.seeds == (1, 2, 3)
    zero = decide(_s([100.0] * 3), _s([100.0] * 3))  # a tie at the ceiling
    assert (zero.low, zero.high) == (0.0, 0.0) and zero.verdict == INCONCLUSIVE


def test_differences_of_one_sign_far_from_zero_are_reproduced_and_mirrored_contradicted():
    rng = np.random.default_rng(1)
    a = _s(50 + rng.normal(0, 1, 10))
    b = _s(a.to_numpy() - 20 - rng.uniform(0, 5, 10))  # A − B between 20 and 25
    up = decide(a, b)
    assert up.verdict == REPRODUCED
    assert 20 <= up.low < up.mean_difference < up.high <= 25
    down = decide(b, a)
    assert down.verdict == CONTRADICTED
    assert (down.low, down.high) == pytest.approx((-up.high, -up.low), abs=0.5)


def test_differences_symmetric_around_zero_are_inconclusive():
    d = decide(_s([10.0, -10.0, 5.0, -5.0, 0.0]), _s([0.0] * 5))
    assert d.low < 0 < d.high and d.mean_difference == pytest.approx(0.0)
    assert d.verdict == INCONCLUSIVE


def test_the_interval_is_scipys_percentile_bootstrap_and_is_seeded():
    from scipy import stats

    a, b = _s([3.0, 1.0, 4.0, 1.0, 5.0, 9.0]), _s([2.0, 6.0, 5.0, 3.0, 5.0, 8.0])
    ref = stats.bootstrap((a.to_numpy() - b.to_numpy(),), np.mean, n_resamples=10_000,
                          method="percentile", rng=np.random.default_rng(0))
    d = decide(a, b)
    assert (d.low, d.high) == pytest.approx(tuple(ref.confidence_interval), abs=1e-9)
    assert decide(a, b) == d  # the same rows, the same interval
    # with three seeds the interval is the range of the three differences
    three = decide(_s([5.0, 1.0, 3.0]), _s([0.0, 0.0, 0.0]))
    assert (three.low, three.high) == (1.0, 5.0)


def test_seeds_are_matched_not_positions():
    a = _s([90.0, 80.0, 70.0], [1, 2, 3])
    b = _s([69.0, 79.0, 89.0], [3, 2, 1])  # b's seed 1 is 89: A − B = +1 on every seed
    assert report.paired_differences(a, b).to_dict() == {1: 1.0, 2: 1.0, 3: 1.0}
    d = decide(a, b)
    assert (d.low, d.high) == pytest.approx((1.0, 1.0)) and d.verdict == REPRODUCED


def test_sides_without_the_same_seeds_are_refused():
    with pytest.raises(ValueError, match="do not share their seeds"):
        decide(_s([1.0, 2.0, 3.0]), _s([1.0, 2.0], [1, 2]))
    with pytest.raises(ValueError, match="do not share their seeds"):
        decide(_s([1.0, 2.0], [1, 2]), _s([1.0, 2.0], [1, 3]))
    with pytest.raises(ValueError, match="several values for one seed"):
        decide(_s([1.0, 2.0], [1, 1]), _s([1.0, 2.0], [1, 2]))
    with pytest.raises(ValueError, match="non-finite"):
        decide(_s([1.0, np.nan]), _s([1.0, 2.0]))


def test_one_seed_gives_no_interval_and_no_verdict():
    d = decide(_s([99.0]), _s([1.0]))
    assert np.isnan(d.low) and np.isnan(d.high) and d.verdict == INCONCLUSIVE


@pytest.mark.parametrize("differences, verdict", [
    ([10.0, -20.0, 30.0, 0.0], REPRODUCED),           # all within ±50
    ([-49.0, 49.0, 0.0], REPRODUCED),
    ([80.0, 120.0, 100.0], CONTRADICTED),             # all above +50
    ([-100.0, -70.0, -60.0], CONTRADICTED),           # all below −50
    ([0.0, 40.0, 70.0], INCONCLUSIVE),                # straddles +50
    ([-60.0, 60.0, 0.0], INCONCLUSIVE),               # wider than the margin
])
def test_a_tie_is_decided_by_its_margin_each_way(differences, verdict):
    b = _s([7000.0] * len(differences))
    d = decide(b + np.array(differences), b, margin=50.0)
    assert d.verdict == verdict and d.margin == 50.0


def test_the_walker_margin_is_five_percent_of_the_experts_return():
    assert WALKER_TIE_MARGIN == pytest.approx(0.05 * paper.WALKER_EXPERT_RETURN)
    assert table1.PAPER_TIES == {("walker", "BC"): WALKER_TIE_MARGIN}


def test_verdict_text_lists_each_verdict_with_the_seeds():
    t = report.claims_table([
        report.Claim("A > B", "2 vs 1", _s([3.0, 4.0, 5.0]), _s([1.0, 1.0, 1.0])),
        report.Claim("C > D", "2 vs 1", _s([1.0, 1.0, 1.0]), _s([3.0, 4.0, 5.0])),
        report.Claim("E > F", "2 vs 1", _s([1.0, 3.0, 2.0]), _s([2.0, 2.0, 2.0]))])
    assert t.verdict.tolist() == [REPRODUCED, CONTRADICTED, INCONCLUSIVE]
    text = report.verdict_text(t)
    assert "**Reproduced:** A > B." in text and "**Contradicted:** C > D." in text
    assert "**Inconclusive with 3 seeds:** E > F." in text
    assert t.loc[0, "95% interval"] == "[+2.0, +4.0]" and t.loc[0, "seeds"] == 3


# --------------------------------------------------------------- claims functions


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


def test_table2_claims_each_way():
    bc = [80.0, 82.0, 78.0]
    values = {("BC", "BC alone"): bc}
    for g, with_bc, without in (("EBM", UP, [-30.0] * 3), ("VAE", DOWN, [-30.0] * 3),
                                ("GAN", FLAT, [5.0, 6.0, 7.0]), ("DM", [9.0, 10.0, 11.0],
                                                                 [-29.0, -30.0, -31.0])):
        values[(g, "with BC (λ=1)")] = _plus(bc, with_bc)
        values[(g, "without BC (λ=1)")] = _plus(bc, without)
    v = _verdicts(generative_models.table2_claims(_df("generative_models", "maze", values)))
    assert v["EBM: with BC > without BC"] == REPRODUCED
    assert v["GAN: with BC > without BC"] == CONTRADICTED   # 80 against 86
    assert v["EBM with BC > BC alone"] == REPRODUCED
    assert v["VAE with BC > BC alone"] == CONTRADICTED
    assert v["BC alone > GAN with BC"] == INCONCLUSIVE      # the paper's GAN is below BC
    assert v["DM with BC > VAE with BC (DM is the best guide)"] == REPRODUCED
    assert v["DM without BC > GAN without BC (DM is the best guide)"] == CONTRADICTED
    assert v["DM without BC > EBM without BC (DM is the best guide)"] == INCONCLUSIVE
    assert len(v) == 14


def test_lambda_and_normalization_claims_each_way():
    bc = [90.0, 92.0, 94.0]
    lam = {("BC", "λ=0"): bc, ("DBC", "λ=1"): _plus(bc, DOWN), ("DBC", "λ=5"): _plus(bc, UP),
           ("DBC", "λ=20"): _plus(bc, [2.0, 4.0, 3.0])}
    v = _verdicts(ablations.lambda_claims(_df("lambda", "maze", lam)))
    assert v == {"DBC (λ=1) > BC": CONTRADICTED, "DBC (λ=5) > BC": REPRODUCED,
                 "DBC (λ=20) > BC": REPRODUCED,
                 "λ=5 > λ=1 (λ=5 is the best λ)": REPRODUCED,
                 "λ=5 > λ=20 (λ=5 is the best λ)": INCONCLUSIVE}
    for shift, verdict in ((UP, REPRODUCED), (DOWN, CONTRADICTED), (FLAT, INCONCLUSIVE)):
        norm = _df("normalization", "maze", {("DBC", "L_DM (Eq. 5), λ=5"): _plus(bc, shift),
                                             ("DBC, unnormalized", "L_agent alone, λ=5"): bc})
        assert ablations.normalization_claims(norm).verdict.tolist() == [verdict]


def _generalization_df(bc_unseen, dm_unseen, bc_seen=100.0) -> pd.DataFrame:
    rows = []
    for method, unseen in (("BC", bc_unseen), ("DM only", dm_unseen)):
        for seed in (1, 2, 3):
            for label, _ in section54.generalization_regions():
                rate = unseen[seed - 1] if label.startswith("unseen") else bc_seen
                rows.append(["generalization", "open_maze", method, label, seed,
                             "success_rate", rate])
    return pd.DataFrame(rows, columns=COLUMNS)


def test_generalization_verdicts_each_way():
    v = _verdicts(section54.generalization_verdicts(
        _generalization_df([20.0, 30.0, 10.0], [60.0, 50.0, 70.0])))
    assert list(v.values()) == [REPRODUCED, REPRODUCED]   # BC fails, π_DM does better
    v = _verdicts(section54.generalization_verdicts(
        _generalization_df([100.0] * 3, [60.0, 50.0, 70.0])))
    assert list(v.values()) == [INCONCLUSIVE, CONTRADICTED]


def test_spiral_verdicts_each_way():
    def df(bc, dm):
        return pd.DataFrame(
            [["spiral", "spiral", m, start, seed, "trajectory_distance", x]
             for m, xs in (("BC", bc), ("DM only", dm)) for start in ("training starts",
                                                                       "new starts")
             for seed, x in enumerate(xs, 1)], columns=COLUMNS)
    assert section54.spiral_verdicts(df([0.1, 0.2, 0.3], [1.0, 0.9, 1.1])).verdict.tolist() \
        == [REPRODUCED, REPRODUCED]
    assert section54.spiral_verdicts(df([1.0, 0.9, 1.1], [0.1, 0.2, 0.3])).verdict.tolist() \
        == [CONTRADICTED, CONTRADICTED]
