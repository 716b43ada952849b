"""How often does a 95% interval of a mean over seeds hold the true mean? The table behind
the verdict rule's choice (dbc_book.stats): the paired t interval the rule uses, the
percentile bootstrap it used until December 2026 (10,000 resamples, as it ran), and BCa,
on the simulated paired studies of tests/test_verdict_rule.py (normal noise, t with 3
degrees of freedom, one seed in ten collapsing by 2.5 standard deviations), plus
collapses of 3 and 5 standard deviations, at 3, 5 and 10 seeds.

    OMP_NUM_THREADS=1 .venv/bin/python tools/interval_coverage.py [--studies 2000]

The bootstraps run in chunks of studies (scipy.stats.bootstrap along an axis); 2,000
studies take a few minutes on one core.
"""

from __future__ import annotations

import argparse
import sys
import warnings
from pathlib import Path

import numpy as np
from scipy import stats

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT))

import test_verdict_rule as sim  # noqa: E402  (the test's studies, one definition)
from dbc_book.stats import mean_interval  # noqa: E402


def bootstrap(method: str, chunk: int = 100):
    """The interval of scipy's bootstrap by ``method``, per row, 10,000 resamples."""
    def interval(d: np.ndarray):
        lows, highs = [], []
        for i in range(0, len(d), chunk):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # BCa's degenerate resamples
                res = stats.bootstrap((d[i:i + chunk],), np.mean, axis=-1, vectorized=True,
                                      n_resamples=10_000, method=method,
                                      rng=np.random.default_rng(0))
            lows.append(res.confidence_interval.low)
            highs.append(res.confidence_interval.high)
        return np.concatenate(lows), np.concatenate(highs)
    return interval


def collapse(size: float):
    """Studies in which one seed in ten collapses by ``size`` standard deviations."""
    def make(noise, n, rng):
        hit = rng.random((sim.N_STUDIES, n)) < 0.1
        return rng.normal(size=(sim.N_STUDIES, n)) - size * hit, -0.1 * size
    return make


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--studies", type=int, default=2000)
    args = parser.parse_args()
    sim.N_STUDIES = args.studies
    intervals = {"t (the rule)": mean_interval, "percentile bootstrap (before)":
                 bootstrap("percentile"), "BCa bootstrap": bootstrap("BCa")}
    noises = {"normal": None, "t3": None, "collapse 2.5 sd": None,
              "collapse 3 sd": collapse(3.0), "collapse 5 sd": collapse(5.0)}
    original = sim._studies
    print(f"coverage of the 95% interval of a mean, {args.studies} studies per cell\n")
    print("| interval | noise | 3 seeds | 5 seeds | 10 seeds |\n|---|---|---|---|---|")
    for name, interval in intervals.items():
        for noise, make in noises.items():
            sim._studies = make or original
            kind = "collapse" if noise.startswith("collapse") else noise
            cells = [f"{sim.coverage(interval, kind, n):.1%}" for n in (3, 5, 10)]
            print(f"| {name} | {noise} | " + " | ".join(cells) + " |", flush=True)
    sim._studies = original


if __name__ == "__main__":
    main()
