"""Statistics, formatters and the verdict rule of every table of the book (book chapter
"Introduction"; the paper reports mean ± standard deviation over seeds, Section 5.1).

Pure functions of result rows (the columns of :mod:`dbc_book.results`): the experiments'
own tables build on them, and :mod:`dbc_book.chapters` shows them in the chapters.

**The verdict rule.** Every claim of the paper that the book checks is decided by
:func:`decide`, and by nothing else:

* a claimed ordering "A > B" is compared **seed by seed**: the rows of A and B are matched
  on their seed (in one experiment, a seed fixes the demonstrations, the initialization and
  the evaluation episodes), giving one paired difference A − B per seed;
* the 95% confidence interval of the mean difference is the **paired t interval**,
  ``scipy.stats.ttest_1samp(differences, 0).confidence_interval(0.95)`` (the same as
  ``scipy.stats.ttest_rel(a, b)``'s): the mean ± the t quantile of n − 1 degrees of
  freedom times the standard error, so the same rows always give the same interval;
* the verdict is ``reproduced`` when the whole interval lies above 0, ``contradicted`` when
  it lies below 0, and ``inconclusive`` otherwise;
* a claimed tie "A ≈ B" (the paper's WALKER) is decided against an equivalence margin fixed
  before looking at our numbers (:data:`WALKER_TIE_MARGIN`): ``reproduced`` when the whole
  interval lies within ±margin, ``contradicted`` when it lies entirely outside it (above
  +margin or below −margin), ``inconclusive`` otherwise.

Why the t interval: it holds its level with few seeds, and bootstraps do not. On
simulated paired studies with a known mean (``tests/test_verdict_rule.py``, 10,000
studies a cell; ``tools/interval_coverage.py`` prints the table), the percentile
bootstrap the book used until December 2026 covered the mean in 84% of studies at 5 seeds
and 90% at 10 (normal noise), so its "95%" intervals were 84-90% intervals; BCa is no
better at these sizes. The t interval covers 94.5-96% under normal noise, under
t-distributed noise of 3 degrees of freedom and under a mixture in which one seed in ten
collapses by 2.5 standard deviations. It has limits: where a rare collapse is larger than
the spread of the other seeds, no interval from 5 or 10 seeds can see it, and coverage
falls, to 94% at 10 seeds for a collapse of three standard deviations and to about 90%
for one of five. With three seeds the t quantile is 4.3, so three seeds decide only a
large, steady difference. When every seed gives the same difference the interval is that
value (there is no spread to measure); with fewer than two seeds there is no interval and
the verdict is ``inconclusive``.

**Families.** A study that makes several comparisons (the λ grid, Table 2's orderings,
Table 1's cells, the data sizes, the training lengths) has several chances of a false
verdict. Each claims table is one such family: beside each row's own verdict,
:func:`claims_table` gives its **family-wise** verdict, the row's verdict where its
Holm-adjusted p-value (:func:`holm` over the table's rows, each row's :func:`p_value`) is
below 0.05, else ``inconclusive``.
"""

from __future__ import annotations

import re
import warnings
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats

# What a table shows in a cell it has no number for.
MISSING = "—"

from dbc_book import paper_numbers
from dbc_book.budget import reader_name

# ------------------------------------------------------------------- the verdict rule

CONFIDENCE = 0.95
FAMILY_LEVEL = 0.05  # a family-wise verdict needs a Holm-adjusted p-value below it

REPRODUCED, CONTRADICTED, INCONCLUSIVE = "reproduced", "contradicted", "inconclusive"
VERDICTS = (REPRODUCED, CONTRADICTED, INCONCLUSIVE)

# The paper's one claimed tie: DBC "performs competitively" with BC on WALKER (Section 5.3;
# 7057.42 against 7066.61, the expert at 7063.72). A difference of returns within 5% of the
# expert's return counts as a tie. Why 5%: it is well below the smallest WALKER gap the
# paper reads as a real difference (Diffusion Policy's 6429.87 against DBC's 7057.42, 8.9%
# of the expert's return) and well above the paper's own spread of BC and DBC over seeds
# (at most 36, 0.5%). Fixed from the paper's numbers alone, before ours were looked at.
WALKER_TIE_SHARE = 0.05
WALKER_TIE_MARGIN = WALKER_TIE_SHARE * paper_numbers.WALKER_EXPERT_RETURN  # 353.19


@dataclass(frozen=True)
class Decision:
    """What :func:`decide` found for one claim: the seeds it paired, the mean paired
    difference A − B, its 95% interval ``(low, high)``, the margin of a claimed tie (``None``
    for an ordering) and the verdict."""

    seeds: tuple
    mean_difference: float
    low: float
    high: float
    verdict: str
    margin: float | None = None

    @property
    def n_seeds(self) -> int:
        return len(self.seeds)


def paired_differences(a: pd.Series, b: pd.Series) -> pd.Series:
    """A − B per seed, for two Series of per-seed values indexed by seed.

    Raises:
        ValueError: when the two sides do not hold the same seeds (a difference can only
            pair runs that share their seed), when a seed appears twice on one side, or
            when a value is missing or not finite.
    """
    for side, values in (("A", a), ("B", b)):
        if values.index.has_duplicates:
            raise ValueError(f"side {side} has several values for one seed "
                             f"({sorted(values.index[values.index.duplicated()].unique())}): "
                             f"average them per seed first")
        if not np.isfinite(np.asarray(values, dtype=float)).all():
            raise ValueError(f"side {side} has a missing or non-finite value: {values.to_dict()}")
    if set(a.index) != set(b.index):
        raise ValueError(f"the two sides do not share their seeds: A has {sorted(a.index)}, "
                         f"B has {sorted(b.index)}; a paired difference needs the same seeds "
                         f"on both sides")
    if a.empty:
        raise ValueError("no seeds to compare: both sides are empty")
    seeds = sorted(a.index)
    return (a.loc[seeds].astype(float) - b.loc[seeds].astype(float)).rename("difference")


def mean_interval(values):
    """The 95% t interval of the mean of ``values`` (:func:`scipy.stats.ttest_1samp`'s
    ``confidence_interval``): the mean ± t(n − 1) × its standard error; the value itself
    when all values are equal (no spread to measure), and ``(nan, nan)`` with fewer than
    two. A 2-D array gives the intervals of its rows, as two arrays.
    """
    d = np.asarray(values, dtype=float)
    if d.shape[-1] < 2:
        nan = np.full(d.shape[:-1], np.nan)
        return (float("nan"), float("nan")) if d.ndim == 1 else (nan, nan)
    with warnings.catch_warnings():
        # scipy warns of precision loss on equal values; their interval is set below
        warnings.simplefilter("ignore", RuntimeWarning)
        low, high = stats.ttest_1samp(d, 0.0, axis=-1).confidence_interval(CONFIDENCE)
    flat = np.ptp(d, axis=-1) == 0
    low, high = np.where(flat, d[..., 0], low), np.where(flat, d[..., 0], high)
    return (float(low), float(high)) if d.ndim == 1 else (low, high)


def paired_interval(a: pd.Series, b: pd.Series) -> tuple[float, float]:
    """The 95% interval of the mean of A − B over seeds: the paired t interval
    (:func:`mean_interval` of the per-seed differences of :func:`paired_differences`).
    ``(nan, nan)`` with fewer than two seeds."""
    return mean_interval(paired_differences(a, b).to_numpy())


def verdict_of(low: float, high: float, margin: float | None = None) -> str:
    """The verdict of an interval of A − B: for an ordering A > B (``margin`` None),
    reproduced above 0, contradicted below 0; for a tie A ≈ B, reproduced inside
    ±``margin``, contradicted entirely outside it; inconclusive otherwise (and for an
    undefined interval)."""
    if np.isnan(low) or np.isnan(high):
        return INCONCLUSIVE
    if margin is None:
        if low > 0:
            return REPRODUCED
        if high < 0:
            return CONTRADICTED
        return INCONCLUSIVE
    if margin <= 0:
        raise ValueError(f"an equivalence margin must be positive, got {margin}")
    if -margin < low and high < margin:
        return REPRODUCED
    if low > margin or high < -margin:
        return CONTRADICTED
    return INCONCLUSIVE


def decide(a: pd.Series, b: pd.Series, margin: float | None = None) -> Decision:
    """The book's one verdict rule for a claim about A and B (module docstring): the
    ordering A > B when ``margin`` is None, else the tie A ≈ B within ±``margin``.

    Args:
        a, b: per-seed values of the two sides (one number per seed, indexed by seed), from
            the same experiment so that a seed means the same demonstrations and evaluation
            episodes on both sides (:func:`seed_values` builds them from result rows).
        margin: the equivalence margin of a claimed tie, in the metric's units.
    """
    d = paired_differences(a, b)
    low, high = paired_interval(a, b)
    return Decision(tuple(d.index), float(d.mean()), low, high, verdict_of(low, high, margin),
                    margin)


def seed_values(df: pd.DataFrame, metric: str = "success_rate", *, missing_ok: bool = False,
                **where) -> pd.Series:
    """One value per seed of ``metric`` in the rows matching ``where`` (column=value, or
    column=list of values: several rows of one seed, such as the unseen goal regions, are
    averaged), indexed by seed. The rows must come from one experiment.

    ``missing_ok``: no matching row gives an empty series (a table's dash) instead of an
    error.

    Raises:
        ValueError: when no row matches (unless ``missing_ok``), or the rows come from
            several experiments.
    """
    rows = df[df.metric == metric]
    for column, value in where.items():
        rows = rows[rows[column].isin(value) if isinstance(value, (list, tuple, set))
                    else rows[column] == value]
    if rows.empty and not missing_ok:
        raise ValueError(f"no rows of {metric!r} match {where}")
    if "experiment" in rows and rows.experiment.nunique() > 1:
        raise ValueError(f"rows of {where} come from several experiments "
                         f"({sorted(rows.experiment.unique())}): a paired difference needs "
                         f"one experiment's seeds")
    return rows.groupby("seed")["value"].mean()


@dataclass(frozen=True)
class Claim:
    """One claim of the paper to decide by :func:`decide`: ``text`` ("DBC > BC", or
    "DBC ≈ BC" for a tie), the paper's numbers as text, and our per-seed values of the two
    sides (``margin`` set for a tie; ``digits`` to print them with)."""

    text: str
    paper: str
    a: pd.Series
    b: pd.Series
    margin: float | None = None
    digits: int = 1


CLAIM_COLUMNS = ["the paper's claim", "paper", "ours", "seeds", "mean difference",
                 "95% interval", "verdict", "family-wise"]


def format_interval(low: float, high: float, digits: int = 1,
                    margin: float | None = None) -> str:
    """``"[low, high]"`` of a paired difference (signed), with the margin of a tie."""
    if np.isnan(low) or np.isnan(high):
        return "— (fewer than 2 seeds)"
    text = f"[{low:+.{digits}f}, {high:+.{digits}f}]"
    return text + (f" (margin ±{margin:.{digits}f})" if margin is not None else "")


def claim_row(claim: Claim) -> dict:
    """One row of a claims table: the claim, the paper's numbers, ours (mean ± std over
    seeds of each side), the number of seeds, the mean paired difference, its interval and
    the verdict of :func:`decide`."""
    dec = decide(claim.a, claim.b, claim.margin)
    d = claim.digits
    return {"the paper's claim": claim.text, "paper": claim.paper,
            "ours": f"{mean_std(claim.a, d)} vs {mean_std(claim.b, d)}",
            "seeds": dec.n_seeds, "mean difference": f"{dec.mean_difference:+.{d}f}",
            "95% interval": format_interval(dec.low, dec.high, d, dec.margin),
            "verdict": dec.verdict}


def claims_table(claims: list[Claim]) -> pd.DataFrame:
    """A claims table (:data:`CLAIM_COLUMNS`), one row per claim, each decided by
    :func:`decide`; the table's rows are one family (module docstring), and its
    ``family-wise`` column is each row's verdict where its Holm-adjusted
    :func:`p_value` is below :data:`FAMILY_LEVEL`, else inconclusive.
    ``table.attrs["p_values"]`` holds each row's :func:`p_value` (the page "Claims" adjusts
    them over its own family, every part of every claim)."""
    table = pd.DataFrame([claim_row(c) for c in claims],
                         columns=[c for c in CLAIM_COLUMNS if c != "family-wise"])
    p_values = [p_value(c) for c in claims]
    table["family-wise"] = family_wise(table["verdict"], p_values)
    table.attrs["p_values"] = p_values
    return table


def family_wise(verdicts, p_values) -> list[str]:
    """The family-wise verdicts of a family of claims: each claim's own verdict where its
    Holm-adjusted p-value (:func:`holm`) is below :data:`FAMILY_LEVEL`, else
    inconclusive."""
    adjusted = holm(p_values) if len(p_values) else []
    return [v if q < FAMILY_LEVEL else INCONCLUSIVE for v, q in zip(verdicts, adjusted)]


def p_value(claim: Claim) -> float:
    """The p-value of a claim's own verdict (:func:`decide`), from its paired differences
    over seeds, for the family-wise verdicts (:func:`family_wise`, the page "Claims"):

    * an ordering A > B: the two-sided one-sample t-test of the differences against 0
      (:func:`scipy.stats.ttest_1samp`), below 0.05 exactly when the t interval leaves 0
      out;
    * a tie A ≈ B: where the verdict is contradicted, the one-sided test that the mean lies
      beyond the margin on its side; otherwise the larger of the two one-sided tests
      against ±margin (TOST).

    Where every seed gives the same difference, 0 for a decided verdict and 1 for an
    inconclusive one; 1.0 with fewer than two seeds."""
    d = paired_differences(claim.a, claim.b).to_numpy()
    if len(d) < 2:
        return 1.0
    verdict = decide(claim.a, claim.b, claim.margin).verdict
    if np.ptp(d) == 0:  # no spread: the interval is the value, and certain
        return 1.0 if verdict == INCONCLUSIVE else 0.0
    if claim.margin is None:
        return float(stats.ttest_1samp(d, 0.0).pvalue)
    if verdict == CONTRADICTED:
        side = "greater" if d.mean() > 0 else "less"
        m = claim.margin if d.mean() > 0 else -claim.margin
        return float(stats.ttest_1samp(d, m, alternative=side).pvalue)
    lower = stats.ttest_1samp(d, -claim.margin, alternative="greater").pvalue
    upper = stats.ttest_1samp(d, claim.margin, alternative="less").pvalue
    return float(max(lower, upper))


def holm(p_values) -> np.ndarray:
    """Holm-adjusted p-values (Holm 1979, step-down): the i-th smallest of m p-values is
    multiplied by m - i + 1, then made non-decreasing and capped at 1. A family of claims
    whose adjusted p-values are below 0.05 has a chance of at most 5% of holding even one
    false discovery."""
    p = np.asarray(p_values, dtype=float)
    order = np.argsort(p)
    m = len(p)
    adjusted = np.empty(m)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (m - rank) * p[i]))
        adjusted[i] = running
    return adjusted


def verdict_text(claims: pd.DataFrame, label: str = "the paper's claim",
                 prefix: str | None = None) -> str:
    """Markdown listing the claims of a claims table reproduced, contradicted and
    inconclusive by the rule, with the number of seeds behind the inconclusive ones;
    ``prefix``: a column (such as ``task``) written before each claim."""
    names = claims[label] if prefix is None else claims[prefix] + ": " + claims[label]

    def listed(verdict):
        return "; ".join(names[claims.verdict == verdict]) or "none"

    seeds = sorted(set(claims.seeds))
    with_seeds = f" with {' or '.join(map(str, seeds))} seeds" if seeds else ""
    return (f"**Reproduced:** {listed(REPRODUCED)}.\n\n"
            f"**Contradicted:** {listed(CONTRADICTED)}.\n\n"
            f"**Inconclusive{with_seeds}:** {listed(INCONCLUSIVE)}.")


# ------------------------------------------------------------- statistics, formatters


_INTERVAL = re.compile(r"\[([^\]<>]*?), ([^\]<>]*?)\]")  # "[low, high]", in text or HTML


def interval_on_one_line(text: str) -> str:
    """``text`` with the space inside every ``[low, high]`` non-breaking, so that a table
    cell never wraps an interval (the chapters' tables and the page "Claims")."""
    return _INTERVAL.sub("[\\1,\u00a0\\2]", text)


def format_mean_std(mean: float, std: float, digits: int = 1) -> str:
    """``"mean ± std"``, the form of every table of the book; with a missing std (one
    seed) the mean alone, since "± 0" would claim a spread that was never measured."""
    if np.isnan(std):
        return f"{mean:.{digits}f}"
    return f"{mean:.{digits}f} ± {std:.{digits}f}"


def mean_std(values: pd.Series, digits: int = 1) -> str:
    """Seed-level values -> ``"mean ± std"`` over seeds."""
    return format_mean_std(values.mean(), values.std(), digits)


def seed_stats(df: pd.DataFrame, metric: str, by: list[str]) -> pd.DataFrame:
    """Mean, std and number of seeds of ``metric`` per group of ``by``, in order of
    appearance."""
    sub = df[df.metric == metric]
    return (sub.groupby(by, sort=False)["value"]
            .agg(mean="mean", std="std", seeds="count").reset_index())


def summarize(df: pd.DataFrame, metric: str = "success_rate") -> pd.DataFrame:
    """Mean ± std over seeds per (task, method, variant), with the paper's Table 1 value."""
    out = seed_stats(df, metric, ["task", "method", "variant"])
    out["paper"] = [paper_numbers.TABLE1.get((m, t), (np.nan,))[0] if metric == "success_rate"
                    else np.nan for m, t in zip(out.method, out.task)]
    return out


def success_ci(df: pd.DataFrame, method: str, variant: str) -> tuple[float, float]:
    """The 95% t interval (:func:`mean_interval`) of a configuration's mean success rate
    over its seeds: each seed's rate is one value, so the interval measures the spread
    between seeds (training, initialization, episodes), not only between episodes."""
    rates = df[(df.metric == "success_rate") & (df.method == method) &
               (df.variant == variant)].groupby("seed")["value"].mean()
    return mean_interval(rates.to_numpy())


def describe(meta: dict) -> str:
    """One sentence saying which budget (by its reader's name), seeds and episodes made a
    stored table."""
    b, threads = meta["config"]["budget"], meta["machine"]["torch_threads"]
    return (f"{reader_name(meta['budget'])}: seeds {meta['seeds']}, {b['eval_episodes']} "
            f"evaluation episodes per seed, {b['policy_steps']:,} policy steps, "
            f"{b['dm_steps']:,} diffusion-model steps; {meta['wall_seconds'] / 60:.0f} min on "
            f"{meta['machine']['cpu_count']} CPU cores ({threads} torch "
            f"thread{'s' * (threads != 1)}), {str(meta['date'])[:10]}")
