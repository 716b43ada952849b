"""The book's one verdict rule (dbc_book.stats.decide) on inputs whose answer is known
(each chapter's claims table decided by it: tests/test_claims_tables.py)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from dbc_book import paper_numbers, stats
from dbc_book.experiments import table1
from dbc_book.stats import (CONTRADICTED, INCONCLUSIVE, REPRODUCED, WALKER_TIE_MARGIN,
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


def test_the_interval_is_the_paired_t_interval():
    from scipy import stats

    a, b = _s([3.0, 1.0, 4.0, 1.0, 5.0, 9.0]), _s([2.0, 6.0, 5.0, 3.0, 5.0, 8.0])
    d = decide(a, b)
    ref = stats.ttest_rel(a.to_numpy(), b.to_numpy()).confidence_interval(0.95)
    assert (d.low, d.high) == pytest.approx(tuple(ref), abs=1e-9)
    # the formula: mean ± t(0.975, n − 1) · s / √n
    diff = a.to_numpy() - b.to_numpy()
    half = stats.t.ppf(0.975, 5) * diff.std(ddof=1) / np.sqrt(6)
    assert (d.low, d.high) == pytest.approx((diff.mean() - half, diff.mean() + half))
    # three seeds: t(0.975, 2) = 4.30, wider than the range of the differences
    three = decide(_s([5.0, 1.0, 3.0]), _s([0.0, 0.0, 0.0]))
    assert three.low < 1.0 and three.high > 5.0 and three.verdict == INCONCLUSIVE


# ------------------------------------------------------------- coverage, simulated

# 10,000 simulated paired studies per (noise, seeds), each with a known mean difference:
# how often does the rule's 95% interval hold it? One generator seed: the same studies on
# every machine (NumPy's generators are), and the assertions leave a margin of about 3
# standard errors (0.22 points at 10,000 studies) below the nominal 95%.
N_STUDIES = 10_000


def _studies(noise: str, n: int, rng: np.random.Generator) -> tuple[np.ndarray, float]:
    """``N_STUDIES`` studies of ``n`` per-seed differences, and their true mean: normal
    noise; t with 3 degrees of freedom (heavy tails); or a mixture in which one seed in
    ten collapses by 2.5 standard deviations (a policy that fails on one seed; the tool
    ``tools/interval_coverage.py`` shows larger collapses, which no interval from 5 or 10
    seeds can see)."""
    if noise == "normal":
        return rng.normal(size=(N_STUDIES, n)), 0.0
    if noise == "t3":
        return rng.standard_t(3, size=(N_STUDIES, n)), 0.0
    collapsed = rng.random((N_STUDIES, n)) < 0.1
    return rng.normal(size=(N_STUDIES, n)) - 2.5 * collapsed, -0.25


def coverage(interval, noise: str, n: int, seed: int = 0) -> float:
    """The share of simulated studies whose interval holds the mean: ``interval`` maps
    the ``(studies, seeds)`` differences to the arrays of the rows' lows and highs."""
    d, mean = _studies(noise, n, np.random.default_rng(seed))
    low, high = interval(d)  # one interval per row (study)
    return float(np.mean((low <= mean) & (mean <= high)))


@pytest.mark.slow
@pytest.mark.parametrize("noise", ["normal", "t3", "collapse"])
@pytest.mark.parametrize("n", [5, 10])
def test_the_interval_holds_its_level_at_5_and_10_seeds(noise, n):
    got = coverage(stats.mean_interval, noise, n)
    print(f"coverage of the rule's interval, {noise} noise, {n} seeds: {got:.1%}")
    assert got >= 0.94, (f"the rule's 95% interval held the mean in {got:.1%} of "
                         f"{N_STUDIES} simulated studies ({noise} noise, {n} seeds)")


def test_three_seeds_are_covered_too():
    # At 3 seeds t(0.975, 2) = 4.3 carries the level; the test is cheap enough for every run.
    got = coverage(stats.mean_interval, "normal", 3)
    assert got >= 0.94, f"{got:.1%} at 3 seeds"


def test_seeds_are_matched_not_positions():
    a = _s([90.0, 80.0, 70.0], [1, 2, 3])
    b = _s([69.0, 79.0, 89.0], [3, 2, 1])  # b's seed 1 is 89: A − B = +1 on every seed
    assert stats.paired_differences(a, b).to_dict() == {1: 1.0, 2: 1.0, 3: 1.0}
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
    ([10.0, -5.0, 5.0, 0.0, 2.0, -3.0], REPRODUCED),  # t interval [−4.4, +7.4], within ±50
    ([-5.0, 5.0, 0.0, 3.0, -3.0], REPRODUCED),
    ([95.0, 105.0, 100.0, 98.0, 102.0], CONTRADICTED),        # all above +50
    ([-100.0, -90.0, -95.0, -92.0, -98.0], CONTRADICTED),     # all below −50
    ([0.0, 40.0, 70.0], INCONCLUSIVE),                # straddles +50
    ([-60.0, 60.0, 0.0], INCONCLUSIVE),               # wider than the margin
])
def test_a_tie_is_decided_by_its_margin_each_way(differences, verdict):
    b = _s([7000.0] * len(differences))
    d = decide(b + np.array(differences), b, margin=50.0)
    assert d.verdict == verdict and d.margin == 50.0


def test_the_walker_margin_is_five_percent_of_the_experts_return():
    assert WALKER_TIE_MARGIN == pytest.approx(0.05 * paper_numbers.WALKER_EXPERT_RETURN)
    assert table1.PAPER_TIES == {("walker", "BC"): WALKER_TIE_MARGIN}


def test_verdict_text_lists_each_verdict_with_the_seeds():
    t = stats.claims_table([
        stats.Claim("A > B", "2 vs 1", _s([3.0, 4.0, 5.0]), _s([1.0, 1.0, 1.0])),
        stats.Claim("C > D", "2 vs 1", _s([1.0, 1.0, 1.0]), _s([3.0, 4.0, 5.0])),
        stats.Claim("E > F", "2 vs 1", _s([1.0, 3.0, 2.0]), _s([2.0, 2.0, 2.0]))])
    assert t.verdict.tolist() == [REPRODUCED, CONTRADICTED, INCONCLUSIVE]
    text = stats.verdict_text(t)
    assert "**Reproduced:** A > B." in text and "**Contradicted:** C > D." in text
    assert "**Inconclusive with 3 seeds:** E > F." in text
    # differences 2, 3, 4: 3 ± t(0.975, 2) · 1/√3
    assert t.loc[0, "95% interval"] == "[+0.5, +5.5]" and t.loc[0, "seeds"] == 3


def test_a_claims_table_is_a_family_and_its_verdicts_are_holm_adjusted():
    zero = _s([0.0] * 5)
    strong = stats.Claim("strong", "—", _s([5.0, 6.0, 5.0, 6.0, 5.5]), zero)
    marginal = stats.Claim("marginal", "—", _s([1.0, 2.0, 3.0, 0.5, 2.5]), zero)
    nulls = [stats.Claim(f"null {i}", "—", _s([1.0, -1.0, 0.5, -0.5, 0.0]), zero)
             for i in range(4)]
    t = stats.claims_table([strong, marginal, *nulls])
    p = t.attrs["p_values"]
    assert p[1] == pytest.approx(0.018, abs=0.001)  # t = 3.87 on 4 degrees of freedom
    assert t.verdict.tolist() == [REPRODUCED, REPRODUCED] + [INCONCLUSIVE] * 4
    # Holm: the strong claim's p times 6, the marginal's times 5 (0.09): not below 0.05
    assert t["family-wise"].tolist() == [REPRODUCED] + [INCONCLUSIVE] * 5
    alone = stats.claims_table([marginal])
    assert alone["family-wise"].tolist() == [REPRODUCED]  # a family of one is itself
    down = stats.claims_table([stats.Claim("down", "—", zero, strong.a)])
    assert down["family-wise"].tolist() == [CONTRADICTED]


def test_a_verdicts_p_value_agrees_with_its_interval():
    for a in ([1.0, 2.0, 3.0, 0.5, 2.5], [0.2, -0.1, 0.3, 0.1, 0.0], [2.0] * 5, [0.0] * 5):
        claim = stats.Claim("A > B", "—", _s(a), _s([0.0] * 5))
        decided = decide(claim.a, claim.b).verdict != INCONCLUSIVE
        assert (stats.p_value(claim) < 0.05) == decided, a
    # a tie contradicted: the p-value of "beyond the margin", not the TOST's
    far = stats.Claim("A ≈ B", "—", _s([100.0, 104.0, 98.0, 101.0]), _s([0.0] * 4), margin=50.0)
    assert decide(far.a, far.b, 50.0).verdict == CONTRADICTED and stats.p_value(far) < 0.05
