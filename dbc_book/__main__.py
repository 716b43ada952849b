"""Command line: ``python -m dbc_book reproduce <experiment> --budget book`` writes
``results/<experiment>-<budget>.csv`` and ``.json`` (``--device`` picks where it trains,
``--jobs N`` runs its pieces as N parallel Ray tasks); ``python -m dbc_book
check-results`` verifies every stored result; ``python -m dbc_book repin <experiment>``
renews a smoke reference after a change of the smoke budget alone; ``python -m dbc_book
refresh-notebooks`` runs the chapters at the default settings and keeps their outputs (what
the book renders); ``python -m dbc_book benchmark evaluation`` prints evaluation speed
against the bare physics rate, ``benchmark jobs`` the wall time of a run with one job and
with ``--jobs N``.

Every error a user can act on (a bad argument, ``DBC_LITE_BUDGET``, a missing dataset, a
results folder that cannot be written, a corrupt stored file) is one line on stderr and
exit status 2, found before any training.
"""

from __future__ import annotations

import argparse
import sys


class _Parser(argparse.ArgumentParser):
    """argparse with errors of one line: ``<prog>: error: <message>``, exit status 2."""

    def error(self, message: str):
        self.exit(2, f"{self.prog}: error: {' '.join(str(message).split())} "
                     f"(see {self.prog} --help)\n")


def _positive_int(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {value}")
    return value


def _parser() -> argparse.ArgumentParser:
    from dbc_book.budget import BUDGETS

    parser = _Parser(prog="python -m dbc_book")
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
    rep.add_argument("--point", action="append", default=None,
                     help="budget_study and data_size only: run this point, e.g. 2x or "
                          "maze:10 (repeatable)")
    rep.add_argument("--save-models", default=None, metavar="DIR",
                     help="save the run's trained models into DIR (one .pt file each; "
                          "load them with Policy.load, DiffusionGuide.load...)")
    rep.add_argument("--device", default=None,
                     help="cpu, cuda or cuda:<index>; default: $DBC_LITE_DEVICE, else "
                          "cuda at the paper budget where there is a GPU, else cpu")
    rep.add_argument("--jobs", type=_positive_int, default=1, metavar="N",
                     help="run the experiment's independent pieces (seeds, cells) as N "
                          "parallel Ray tasks on a local Ray (needs the extra: "
                          'pip install -e ".[cluster]"); the same rows as one job')
    rep.add_argument("--ray-address", default=None, metavar="ADDRESS",
                     help="run the pieces on the existing Ray cluster at ADDRESS "
                          "(e.g. auto, or ray://host:10001) instead of a local Ray")
    repin = sub.add_parser(
        "repin", help="after a change of the smoke budget alone: check that the code still "
                      "makes each stored smoke reference at its old sizes, then store the "
                      "new one; the book and paper results pinned to the old stay valid")
    repin.add_argument("experiments", nargs="+", metavar="experiment",
                       help="the experiments, or 'all'")
    repin.add_argument("--results-dir", default=None)
    repin.add_argument("--quiet", action="store_true", help="no progress bars")
    check = sub.add_parser("check-results",
                           help="verify every stored result against the code and itself")
    check.add_argument("--results-dir", default=None)
    student = sub.add_parser("student-edition",
                             help="copy the notebooks without their solution cells")
    student.add_argument("source", nargs="?", default="notebooks")
    student.add_argument("dest", nargs="?", default="_build/student")
    fresh = sub.add_parser(
        "refresh-notebooks", help="execute the chapters at the default settings and commit "
                                  "their outputs: what the book renders")
    fresh.add_argument("notebooks", nargs="*", metavar="notebook",
                       help="default: every notebook in notebooks/")
    fresh.add_argument("--jobs", type=_positive_int, default=1, metavar="N",
                       help="notebooks run at once, one torch thread each (default: 1)")
    fresh.add_argument("--twins-only", action="store_true",
                       help="only write the text twins again (after a Markdown edit, "
                            "which leaves the outputs current); runs nothing")
    bench = sub.add_parser("benchmark", help="print speed figures")
    bench.add_argument("what", choices=["evaluation", "batched-training", "training-step", "jobs"])
    bench.add_argument("--episodes", type=_positive_int, default=200)
    bench.add_argument("--experiment", default="maze",
                       help="jobs only: the experiment timed (default: maze)")
    bench.add_argument("--budget", default="smoke", choices=sorted(BUDGETS),
                       help="jobs only: its budget (default: smoke)")
    bench.add_argument("--jobs", type=_positive_int, default=2, metavar="N",
                       help="jobs only: the parallel jobs timed against one (default: 2)")
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = _parser()
    args = parser.parse_args(argv)
    try:
        return _run(args)
    except (ValueError, OSError) as e:
        # Bad input, a missing dataset, a folder that cannot be written, a corrupt stored
        # file, a full disk: one line naming the problem (a bug still shows a traceback).
        parser.exit(2, f"{parser.prog}: error: {' '.join(str(e).split())}\n")
    except KeyboardInterrupt:
        parser.exit(130, f"{parser.prog}: interrupted; the stored results are as they were "
                         "before this run (a pair is replaced only once both of its files "
                         "are written)\n")


def _run(args) -> int:
    if args.command == "reproduce":
        from dbc_book import reproduction

        csv_path, json_path = reproduction.reproduce(
            args.experiment, args.budget, args.results_dir, progress=not args.quiet,
            tasks=args.task, methods=args.method, save_models=args.save_models,
            device=args.device, jobs=args.jobs, ray_address=args.ray_address,
            points=args.point)
        print(f"wrote {csv_path} and {json_path}")
        if args.save_models:
            print(f"trained models in {args.save_models}")
    elif args.command == "repin":
        from dbc_book import reproduction
        from dbc_book.experiments import EXPERIMENTS, get_experiment

        names = list(EXPERIMENTS) if args.experiments == ["all"] else args.experiments
        for name in names:  # unknown names before any run
            get_experiment(name)
        for name in names:
            if args.experiments == ["all"] and reproduction.at_todays_smoke_budget(
                    name, args.results_dir):
                print(f"{name}: its reference is at today's smoke budget already")
                continue
            csv_path, json_path = reproduction.repin(name, args.results_dir,
                                                     progress=not args.quiet)
            print(f"wrote {csv_path} and {json_path}")
    elif args.command == "check-results":
        from dbc_book import reproduction, results

        problems = reproduction.check_results(args.results_dir)
        for line in problems:
            print(line, file=sys.stderr)
        if problems:
            return 1
        print(f"every stored result in {args.results_dir or results.results_dir()} verifies")
    elif args.command == "student-edition":
        from dbc_book.student import write_student_edition

        written = write_student_edition(args.source, args.dest)
        print(f"wrote {len(written)} student notebooks to {args.dest}")
    elif args.command == "refresh-notebooks":
        from pathlib import Path

        from dbc_book import notebook_outputs

        paths = [Path(p) for p in args.notebooks] or sorted(
            notebook_outputs.NOTEBOOKS.glob("*.ipynb"))
        if args.twins_only:
            for path in paths:
                print(f"wrote {notebook_outputs.write_twin(path)}")
            return 0
        for name, seconds in notebook_outputs.refresh_many(paths, args.jobs).items():
            print(f"{name}: executed at the default settings in {seconds / 60:.1f} min")
    elif args.command == "benchmark" and args.what == "jobs":
        from dbc_book.benchmarks import jobs_benchmark

        jobs_benchmark(args.experiment, args.budget, args.jobs)
    elif args.command == "benchmark" and args.what == "training-step":
        from dbc_book.benchmarks import training_step_benchmark

        training_step_benchmark()
    elif args.command == "benchmark" and args.what == "batched-training":
        from dbc_book.benchmarks import batched_training_benchmark

        batched_training_benchmark()
    elif args.command == "benchmark":
        from dbc_book.benchmarks import evaluation_benchmark

        evaluation_benchmark(args.episodes)
    return 0


if __name__ == "__main__":
    sys.exit(main())
