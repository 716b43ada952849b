"""Print every table the book renders from results/, in full, for a before/after diff.

A refactoring that must not change stored numbers (or how they are shown) is checked by
running this script before and after it and comparing the two outputs byte for byte:

    python tools/dump_tables.py > /tmp/tables-before.txt   # on the untouched code
    ...refactor...
    python tools/dump_tables.py > /tmp/tables-after.txt
    cmp /tmp/tables-before.txt /tmp/tables-after.txt

It reads each results/<experiment>-book.csv directly (not through the store's
configuration check), so it also works while stored provenance is being migrated.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from dbc_book import chapters, paper_numbers, stats  # noqa: E402
from dbc_book.experiments import (ablations, baseline_checks,  # noqa: E402
                                  generalization, generative_models, maze, spiral, table1)

pd.set_option("display.max_rows", None, "display.max_columns", None,
              "display.width", 250, "display.max_colwidth", None)


def meta(name: str) -> dict:
    return json.loads((ROOT / "results" / f"{name}-book.json").read_text())


def book(name: str) -> pd.DataFrame:
    return pd.read_csv(ROOT / "results" / f"{name}-book.csv")


def show(title: str, obj) -> None:
    print(f"===== {title}")
    print(obj.to_string() if hasattr(obj, "to_string") else obj)
    print()


def main() -> None:
    maze_df = book("maze")
    s = stats.summarize(maze_df)
    s["paper (Table 1)"] = s["method"].map(paper_numbers.maze_paper_value)
    show("maze summarize", s)
    show("maze table", chapters.maze_table(maze_df))
    for m, v in zip(s["method"], s["variant"]):
        show(f"maze success_ci {m} / {v}", stats.success_ci(maze_df, m, v, 100))
    gen = book("generalization")
    for metric, digits in (("success_rate", 1), ("final_distance", 2), ("action_error", 3)):
        show(f"generalization {metric}", maze.seed_mean_table(gen, metric, digits))
    show("generalization claims", generalization.generalization_claims(gen))
    spiral_df = book("spiral")
    for metric in ("trajectory_distance", "fraction_near_points", "mean_nearest_point_distance",
                   "action_error"):
        show(f"spiral {metric}", maze.seed_mean_table(spiral_df, metric, 3))
    show("spiral claims", spiral.spiral_claims(spiral_df))
    gm = book("generative_models")
    show("table2", generative_models.table2(gm))
    show("table2 claims", generative_models.table2_claims(gm))
    show("preference", generative_models.preference_table(gm))
    lam = book("lambda")
    show("lambda table", ablations.lambda_table(lam))
    show("lambda claims", ablations.lambda_claims(lam))
    norm = book("normalization")
    show("normalization table", ablations.normalization_table(norm))
    show("normalization claims", ablations.normalization_claims(norm))
    bench = book("benchmark")
    show("table1", table1.table1(bench))
    show("table1 claims", table1.table1_claims(bench))
    show("inference", table1.inference_table(book("inference")))
    show("dp_steps", baseline_checks.dp_steps_table(bench, book("dp_steps")))
    show("ibc_search", baseline_checks.ibc_search_table(book("ibc_search")))
    for name in ("generative_models", "lambda", "normalization"):
        show(f"describe {name}", stats.describe(meta(name)))


if __name__ == "__main__":
    main()
