"""DBC − BC at each point of a paired study (book chapters "DBC" and "Where DBC helps"):
the curve of paired differences that the chapters plot, and the claims table, both decided
by the book's rule (:func:`dbc_book.stats.decide`). A point is a (task, variant) of the
rows: a training length, a number of demonstrations, one of the authors' settings.
"""

from __future__ import annotations

import pandas as pd

from dbc_book.stats import Claim, claims_table, decide, seed_values


# What orders a task's points: training length, then data. Points are stored one at a
# time, in whatever order they were run, so the rows' order is not the study's.
_SIZE_METRICS = ("policy_steps", "demo_pairs")


def _points_of(df: pd.DataFrame) -> list[tuple[str, str]]:
    """The (task, variant) points of a study's rows: tasks in the rows' order, each task's
    points from the smallest to the largest (steps, then demonstrations)."""
    points = list(dict.fromkeys(zip(df.task, df.variant)))
    tasks = list(dict.fromkeys(t for t, _ in points))
    recorded = [m for m in _SIZE_METRICS if (df.metric == m).any()]
    return sorted(points, key=lambda p: (tasks.index(p[0]),
                                         tuple(point_x(df, *p, m) for m in recorded)))


def point_x(df: pd.DataFrame, task: str, variant: str, x: str) -> float:
    """The value of metric ``x`` (``policy_steps``, ``demo_pairs``...) on a point's DBC
    rows; NaN where it is not recorded."""
    rows = df[(df.task == task) & (df.variant == variant) & (df.method == "DBC")
              & (df.metric == x)]
    return float(rows.value.iloc[0]) if not rows.empty else float("nan")


def difference_curve(df: pd.DataFrame, x: str | None = None,
                     metric: str = "success_rate") -> pd.DataFrame:
    """DBC − BC per point of a study, by the book's rule (:func:`dbc_book.stats.decide`):
    one row per (task, variant) in the rows' order with ``x`` (the value of metric ``x``
    on its DBC rows, such as ``policy_steps`` or ``demo_episodes``), the seeds, the mean
    paired difference, its 95% interval and the verdict (chapters "DBC" and "Where DBC
    helps" plot it)."""
    out = []
    for task, variant in _points_of(df):
        where = {"task": task, "variant": variant}
        d = decide(seed_values(df, metric, method="DBC", **where),
                   seed_values(df, metric, method="BC", **where))
        out.append({"task": task, "variant": variant,
                    "x": point_x(df, task, variant, x) if x else float("nan"),
                    "seeds": d.n_seeds, "difference": d.mean_difference, "low": d.low,
                    "high": d.high, "verdict": d.verdict})
    return pd.DataFrame(out)


def paired_claims(df: pd.DataFrame, text, theirs) -> pd.DataFrame:
    """DBC > BC at each point of a study by the rule: ``text(task, variant)`` states the
    claim, ``theirs(task, variant)`` the paper's numbers; one row per point."""
    claims, where = [], []
    for task, variant in _points_of(df):
        rows = {"task": task, "variant": variant}
        claims.append(Claim(text(task, variant), theirs(task, variant),
                            seed_values(df, method="DBC", **rows),
                            seed_values(df, method="BC", **rows)))
        where.append((task, variant))
    table = claims_table(claims)
    table.insert(0, "point", [v for _, v in where])
    table.insert(0, "task", [t for t, _ in where])
    return table
