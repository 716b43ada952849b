"""Command line: ``python -m dbc_lite reproduce <experiment> --budget book`` writes
``results/<experiment>-<budget>.csv`` and ``.json``; ``python -m dbc_lite check-results``
verifies every stored result; ``python -m dbc_lite benchmark evaluation`` prints
evaluation speed against the bare physics rate.
"""

from __future__ import annotations

import argparse
import sys


def _parser() -> argparse.ArgumentParser:
    from dbc_lite.budget import BUDGETS

    parser = argparse.ArgumentParser(prog="python -m dbc_lite")
    sub = parser.add_subparsers(dest="command", required=True)
    rep = sub.add_parser("reproduce", help="run an experiment and store its results")
    rep.add_argument("experiment")
    rep.add_argument("--budget", default=None, choices=sorted(BUDGETS),
                     help="default: $DBC_LITE_BUDGET or 'book'")
    rep.add_argument("--results-dir", default=None)
    rep.add_argument("--quiet", action="store_true", help="no progress bars")
    rep.add_argument("--task", action="append", default=None,
                     help="benchmark only: restrict to this task (repeatable)")
    rep.add_argument("--method", action="append", default=None,
                     help="benchmark only: restrict to this method, e.g. bc, ibc, dp, dbc "
                          "(repeatable)")
    check = sub.add_parser("check-results",
                           help="verify every stored result against the code and itself")
    check.add_argument("--results-dir", default=None)
    student = sub.add_parser("student-edition",
                             help="copy the notebooks without their solution cells")
    student.add_argument("source", nargs="?", default="notebooks")
    student.add_argument("dest", nargs="?", default="_build/student")
    bench = sub.add_parser("benchmark", help="print speed figures")
    bench.add_argument("what", choices=["evaluation", "batched-training"])
    bench.add_argument("--episodes", type=int, default=200)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)

    if args.command == "reproduce":
        from dbc_lite import results

        try:
            csv_path, json_path = results.reproduce(
                args.experiment, args.budget, args.results_dir, progress=not args.quiet,
                tasks=args.task, methods=args.method)
        except results.StoredResultError as e:
            print(f"error: {e}", file=sys.stderr)
            return 1
        except ValueError as e:
            parser.error(str(e))
        print(f"wrote {csv_path} and {json_path}")
    elif args.command == "check-results":
        from dbc_lite import results

        problems = results.check_results(args.results_dir)
        for line in problems:
            print(line, file=sys.stderr)
        if problems:
            return 1
        print(f"every stored result in {args.results_dir or results.results_dir()} verifies")
    elif args.command == "student-edition":
        from dbc_lite.student import write_student_edition

        try:
            written = write_student_edition(args.source, args.dest)
        except (FileNotFoundError, ValueError) as e:
            parser.error(str(e))
        print(f"wrote {len(written)} student notebooks to {args.dest}")
    elif args.command == "benchmark" and args.what == "batched-training":
        from dbc_lite.benchmarks import batched_training_benchmark

        batched_training_benchmark()
    elif args.command == "benchmark":
        from dbc_lite.benchmarks import evaluation_benchmark

        evaluation_benchmark(args.episodes)
    return 0


if __name__ == "__main__":
    sys.exit(main())
