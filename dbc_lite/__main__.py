"""Command line: ``python -m dbc_lite reproduce <experiment> --budget book`` writes
``results/<experiment>-<budget>.csv`` and ``.json``; ``python -m dbc_lite benchmark
evaluation`` prints evaluation speed against the bare physics rate.
"""

from __future__ import annotations

import argparse
import sys


def main(argv: list[str] | None = None) -> int:
    from dbc_lite.budget import BUDGETS

    parser = argparse.ArgumentParser(prog="python -m dbc_lite")
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser("reproduce", help="run an experiment and store its results")
    rep.add_argument("experiment")
    rep.add_argument("--budget", default=None, choices=sorted(BUDGETS),
                     help="default: $DBC_LITE_BUDGET or 'book'")
    rep.add_argument("--results-dir", default=None)
    rep.add_argument("--quiet", action="store_true", help="no progress bars")
    bench = sub.add_parser("benchmark", help="print speed figures")
    bench.add_argument("what", choices=["evaluation"])
    bench.add_argument("--episodes", type=int, default=200)
    args = parser.parse_args(argv)

    if args.command == "reproduce":
        from dbc_lite import experiments

        try:
            experiments.get_experiment(args.experiment)
        except ValueError as e:
            parser.error(str(e))
        csv_path, json_path = experiments.reproduce(
            args.experiment, args.budget, args.results_dir, progress=not args.quiet)
        print(f"wrote {csv_path} and {json_path}")
    elif args.command == "benchmark":
        from dbc_lite.benchmarks import evaluation_benchmark

        evaluation_benchmark(args.episodes)
    return 0


if __name__ == "__main__":
    sys.exit(main())
