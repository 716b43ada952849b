"""Statistics, formatters and the verdict rule of every table of the book (book chapter
"Introduction"; the paper reports mean ± standard deviation over seeds, Section 5.1).

Pure functions of result rows (the columns of :mod:`dbc_lite.results`): the experiments'
own tables build on them, and :mod:`dbc_lite.notebook` shows them in the chapters.

**The verdict rule.** Every claim of the paper that the book checks is decided by
:func:`decide`, and by nothing else:

* a claimed ordering "A > B" is compared **seed by seed**: the rows of A and B are matched
  on their seed (in one experiment, a seed fixes the demonstrations, the initialization and
  the evaluation episodes), giving one paired difference A − B per seed;
* the 95% confidence interval of the mean difference comes from
  :func:`scipy.stats.bootstrap` on the per-seed differences, which is paired resampling
  (each resample draws seeds with replacement, a seed's two values together), with the
  **percentile** method, :data:`N_RESAMPLES` resamples and a fixed generator seed
  :data:`BOOTSTRAP_SEED`, so the same rows always give the same interval;
* the verdict is ``reproduced`` when the whole interval lies above 0, ``contradicted`` when
  it lies below 0, and ``inconclusive`` otherwise;
* a claimed tie "A ≈ B" (the paper's WALKER) is decided against an equivalence margin fixed
  before looking at our numbers (:data:`WALKER_TIE_MARGIN`): ``reproduced`` when the whole
  interval lies within ±margin, ``contradicted`` when it lies entirely outside it (above
  +margin or below −margin), ``inconclusive`` otherwise.

Why the percentile method: with three seeds there are only ten distinct resamples, and the
bias-corrected and accelerated interval (BCa) rests on three leave-one-out means; when every
seed gives the same difference (two policies both at 100%, say) BCa divides by zero and
returns no interval at all. The percentile interval is defined for any data, is a constant's
own value when the differences are constant, and never leaves the range of the observed
differences. Its price: with three seeds it is, to within resampling noise, the range of the
three differences, so a claim is reproduced only when every seed goes the claimed way. That
is a weak test (three coin flips all landing one way happen one time in eight when there is
no effect), and it is the honest reading of three seeds; more seeds narrow the interval with
no change to the rule. With fewer than two seeds no interval can be estimated and the
verdict is ``inconclusive``.
"""

from __future__ import annotations

import re
from dataclasses import dataclass

import numpy as np
import pandas as pd
from scipy import stats

# What a table shows in a cell it has no number for.
MISSING = "—"

from dbc_lite import paper

# ------------------------------------------------------------------- the verdict rule

CONFIDENCE = 0.95
N_RESAMPLES = 10_000
BOOTSTRAP_SEED = 0
BOOTSTRAP_METHOD = "percentile"

REPRODUCED, CONTRADICTED, INCONCLUSIVE = "reproduced", "contradicted", "inconclusive"
VERDICTS = (REPRODUCED, CONTRADICTED, INCONCLUSIVE)

# The paper's one claimed tie: DBC "performs competitively" with BC on WALKER (Section 5.3;
# 7057.42 against 7066.61, the expert at 7063.72). A difference of returns within 5% of the
# expert's return counts as a tie. Why 5%: it is well below the smallest WALKER gap the
# paper reads as a real difference (Diffusion Policy's 6429.87 against DBC's 7057.42, 8.9%
# of the expert's return) and well above the paper's own spread of BC and DBC over seeds
# (at most 36, 0.5%). Fixed from the paper's numbers alone, before ours were looked at.
WALKER_TIE_SHARE = 0.05
WALKER_TIE_MARGIN = WALKER_TIE_SHARE * paper.WALKER_EXPERT_RETURN  # 353.19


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


def paired_interval(a: pd.Series, b: pd.Series) -> tuple[float, float]:
    """The 95% interval of the mean of A − B over seeds: :func:`scipy.stats.bootstrap` on
    the per-seed differences of :func:`paired_differences` (each resample draws seeds with
    replacement, a seed's two values together: paired resampling), percentile method,
    :data:`N_RESAMPLES` resamples, generator seed :data:`BOOTSTRAP_SEED`. ``(nan, nan)``
    with fewer than two seeds."""
    d = paired_differences(a, b).to_numpy()
    if len(d) < 2:
        return float("nan"), float("nan")
    res = stats.bootstrap((d,), np.mean, vectorized=True, n_resamples=N_RESAMPLES,
                          confidence_level=CONFIDENCE, method=BOOTSTRAP_METHOD,
                          rng=np.random.default_rng(BOOTSTRAP_SEED))
    low, high = res.confidence_interval
    return float(low), float(high)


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
                 "95% interval", "verdict"]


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
    :func:`decide`; ``table.attrs["p_values"]`` holds each row's :func:`p_value`, for the
    family-wise view of the page "Claims" (:func:`holm`)."""
    table = pd.DataFrame([claim_row(c) for c in claims], columns=CLAIM_COLUMNS)
    table.attrs["p_values"] = [p_value(c) for c in claims]
    return table


def p_value(claim: Claim) -> float:
    """The p-value of a claim from its paired differences over seeds (the page "Claims",
    family-wise view): for an ordering A > B, the two-sided one-sample t-test of the
    differences against 0 (:func:`scipy.stats.ttest_1samp`); for a tie A ≈ B, the larger
    of the two one-sided tests against ±margin (TOST). 1.0 where the differences do not
    vary (every seed the same difference: a t-test has nothing to measure) or there are
    fewer than two seeds."""
    d = paired_differences(claim.a, claim.b).to_numpy()
    if len(d) < 2 or np.ptp(d) == 0:
        return 1.0
    if claim.margin is None:
        return float(stats.ttest_1samp(d, 0.0).pvalue)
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


def bootstrap_ci(values: np.ndarray, n_boot: int = 10_000, level: float = 0.95,
                 seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap confidence interval of the mean of ``values``
    (:func:`scipy.stats.bootstrap`, generator seed ``seed``)."""
    values = np.asarray(values, dtype=float)
    if values.size < 2:  # one value: its own interval (scipy needs two)
        return float(values[0]), float(values[0])
    res = stats.bootstrap((values,), np.mean, vectorized=True, n_resamples=n_boot,
                          confidence_level=level, method="percentile",
                          rng=np.random.default_rng(seed))
    return float(res.confidence_interval.low), float(res.confidence_interval.high)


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
    out["paper"] = [paper.TABLE1.get((m, t), (np.nan,))[0] if metric == "success_rate"
                    else np.nan for m, t in zip(out.method, out.task)]
    return out


def success_ci(df: pd.DataFrame, method: str, variant: str, episodes: int,
               seed: int = 0) -> tuple[float, float]:
    """95% bootstrap interval of the success rate over all evaluation episodes of a
    configuration (seeds pooled), rebuilt from each seed's rate and episode count."""
    rates = df[(df.metric == "success_rate") & (df.method == method) &
               (df.variant == variant)]["value"].to_numpy()
    outcomes = np.concatenate([np.r_[np.ones(round(r * episodes / 100)),
                                     np.zeros(episodes - round(r * episodes / 100))]
                               for r in rates])
    lo, hi = bootstrap_ci(outcomes, seed=seed)
    return 100 * lo, 100 * hi


def describe(meta: dict) -> str:
    """One sentence saying which budget, seeds and episodes made a stored table."""
    b = meta["config"]["budget"]
    return (f"budget `{meta['budget']}`: seeds {meta['seeds']}, {b['eval_episodes']} "
            f"evaluation episodes per seed, {b['policy_steps']} policy steps, "
            f"{b['dm_steps']} model steps; {meta['wall_seconds'] / 60:.0f} min on "
            f"{meta['machine']['cpu_count']} CPU cores ({meta['machine']['torch_threads']} "
            f"torch thread(s)), {meta['date']}")
