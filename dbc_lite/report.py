"""Statistics, formatters and the verdict rule of every table of the book (book chapter
"Introduction"; the paper reports mean ± standard deviation over seeds, Section 5.1).

Pure functions of result rows (the columns of :mod:`dbc_lite.results`): the experiments'
own tables build on them, and :mod:`dbc_lite.notebook` shows them in the chapters.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from dbc_lite import paper


def bootstrap_ci(values: np.ndarray, n_boot: int = 10_000, level: float = 0.95,
                 seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap confidence interval of the mean of ``values``."""
    values = np.asarray(values, dtype=float)
    rng = np.random.default_rng(seed)
    means = rng.choice(values, size=(n_boot, len(values))).mean(1)
    lo, hi = np.quantile(means, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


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


def reproduced(ours_a: float, ours_b: float, paper_a: float, paper_b: float) -> str:
    """The one verdict of an ordering: ``"yes"`` when our means go the paper's way,
    ``"no"`` when they go the other way, ``"tie"`` when ours are equal."""
    if ours_a == ours_b:
        return "tie"
    return "yes" if (ours_a > ours_b) == (paper_a > paper_b) else "no"


def ordering_claims(rows: list[tuple[str, float, float, float, float]]) -> pd.DataFrame:
    """``(ordering "A > B", paper A, paper B, ours A, ours B)`` -> a claims table with
    :func:`reproduced` as its verdict."""
    out = [(text, f"{pa:.2f} vs {pb:.2f}", f"{oa:.1f} vs {ob:.1f}", reproduced(oa, ob, pa, pb))
           for text, pa, pb, oa, ob in rows]
    return pd.DataFrame(out, columns=["the paper's ordering", "paper", "ours",
                                      "reproduced"])


def verdict_text(claims: pd.DataFrame, label: str = "the paper's ordering") -> str:
    """Markdown listing the claims reproduced, not reproduced and tied, in that order."""
    def listed(verdict):
        return "; ".join(claims[claims.reproduced == verdict][label]) or "none"

    return (f"**Reproduced:** {listed('yes')}.\n\n**Not reproduced:** {listed('no')}.\n\n"
            f"**Tied in ours:** {listed('tie')}.")


def describe(meta: dict) -> str:
    """One sentence saying which budget, seeds and episodes made a stored table."""
    b = meta["config"]["budget"]
    return (f"budget `{meta['budget']}`: seeds {meta['seeds']}, {b['eval_episodes']} "
            f"evaluation episodes per seed, {b['policy_steps']} policy steps, "
            f"{b['dm_steps']} model steps; {meta['wall_seconds'] / 60:.0f} min on "
            f"{meta['machine']['cpu_count']} CPU cores ({meta['machine']['torch_threads']} "
            f"torch thread(s)), {meta['date']}")
