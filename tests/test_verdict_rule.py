"""The book's one verdict rule (dbc_lite.report.decide) on inputs whose answer is known
(each chapter's claims table decided by it: tests/test_claims_tables.py)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from dbc_lite import paper, report
from dbc_lite.experiments import table1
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
