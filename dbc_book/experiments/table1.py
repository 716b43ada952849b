"""Table 1 and the inference-efficiency comparison (paper Sections 5.2-5.3; book chapter
"The benchmark").

Two experiments live here:

* ``benchmark``: every method of :data:`dbc_book.registry.METHODS` on every task of
  :data:`dbc_book.registry.TASKS` (HANDROTATE is defined in :mod:`dbc_lite.envs`, but has
  no expert). Each (task, method) cell can be run alone (``python -m dbc_book reproduce
  benchmark --task walker --method dbc``); its rows then replace that cell's rows in
  ``results/benchmark-<budget>.csv`` (:func:`dbc_book.reproduction.reproduce`), so that a long
  run can be done piece by piece.
* ``inference``: evaluation episodes per second on MAZE of the four methods, measured in
  one run on one machine, with the ratios DBC/IBC and DBC/DP beside the paper's 3.1 and
  22.3 (Section 5.3).

Sizes per budget are the budget's ``benchmark`` sizes, and each task's network sizes and λ
are in its registry entry (the authors' policy sizes and λ).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from dbc_book import paper_numbers
from dbc_book.seeds import SEEDS
from dbc_lite.envs import get_task
from dbc_lite.evaluation import evaluate
from dbc_book.experiments.base import ExperimentConfig, Recorder, run_pieces
from dbc_lite.protocols import AUTHORS, LEGACY, reader_name
from dbc_book.provenance import machine_name
from dbc_book.registry import FETCH_DATA_SEED, MAZE, METHODS, TASKS, TaskEntry, evaluate_method
from dbc_book.stats import (WALKER_TIE_MARGIN, Claim, claims_table, format_mean_std, mean_std,
                             seed_values)


# Table 1's protocol and seeds: the authors' evaluation protocols, so that its numbers sit
# beside the paper's as like for like, and 5 seeds at the book and paper budgets (the smoke
# budget keeps its one seed). The first Table 1 was
# run under "dbc-lite-v1" with the budget's 3 seeds; it stays stored as the experiment
# "benchmark_v1" (:class:`BenchmarkV1Config`), so that the chapter can set the protocols'
# numbers side by side.
TABLE1_PROTOCOL = AUTHORS


def _under(protocol: str) -> tuple[TaskEntry, ...]:
    """Every task's registry entry under ``protocol`` (WALKER has one protocol only)."""
    return tuple(t.under(protocol) if t.rules is not None else t for t in TASKS.values())


@dataclass(frozen=True)
class BenchmarkConfig(ExperimentConfig):
    """Everything that determines the numbers of Table 1: the budget (its ``benchmark``
    sizes), the tasks' registry entries (their settings and protocols; their functions
    are not hashed), the methods and the seeds (``None``: the budget's). What runs, and
    what is hashed and stored."""

    tasks: tuple[TaskEntry, ...] = _under(TABLE1_PROTOCOL)
    methods: tuple[str, ...] = tuple(METHODS)
    fetch_data_seed: int = FETCH_DATA_SEED
    protocol: int = 1
    seeds: tuple[int, ...] | None = field(default=None, metadata={"omit_default": True})

    @classmethod
    def from_budget(cls, budget):
        return cls(budget, seeds=SEEDS["table1"].get(budget.name))


@dataclass(frozen=True)
class BenchmarkV1Config(BenchmarkConfig):
    """Table 1 as first run: every task under the protocol "dbc-lite-v1" (our data,
    observations and evaluation), with the budget's seeds."""

    tasks: tuple[TaskEntry, ...] = _under(LEGACY)

    @classmethod
    def from_budget(cls, budget):
        return cls(budget)


@dataclass(frozen=True)
class InferenceConfig(ExperimentConfig):
    """Everything that determines the numbers of the inference-efficiency comparison."""

    task: TaskEntry = MAZE.under(TABLE1_PROTOCOL)
    methods: tuple[str, ...] = tuple(METHODS)
    protocol: int = 1


def run_benchmark(config: BenchmarkConfig, progress: bool = True,
                  tasks: list[str] | None = None, methods: list[str] | None = None
                  ) -> tuple[pd.DataFrame, list[dict]]:
    """Table 1: every selected method on every selected task, for each seed.

    Returns:
        Rows ``experiment, task, method, variant, seed, metric, value`` (variant: the
        data source) and the wall seconds of each run.
    """
    return run_pieces("benchmark", run_benchmark_piece, config,
                      benchmark_pieces(config, tasks, methods), progress)


def benchmark_pieces(config: BenchmarkConfig, tasks: list[str] | None = None,
                     methods: list[str] | None = None) -> list[tuple[str, str, int]]:
    """The independent pieces of :func:`run_benchmark`, in its order: (task id, method,
    seed) of the selected cells."""
    return [(task.id, method, seed) for task in config.tasks
            if tasks is None or task.id in tasks
            for method in config.methods if methods is None or method in methods
            for seed in config.seeds or config.budget.seeds]


def run_benchmark_piece(config: BenchmarkConfig, piece: tuple[str, str, int],
                        rec: Recorder) -> None:
    """One method and seed on one task of Table 1: train, evaluate, record."""
    (task_id, method, seed), budget, progress = piece, config.budget, rec.progress
    task = next(t for t in config.tasks if t.id == task_id)
    demos = rec.shared(("demonstrations", task_id),
                       lambda: task.load_demonstrations(budget, progress))
    # The rows' variant: the data source, and the protocol where it is not the v1.
    variant = task.data if task.protocol is None else f"{task.data}, {task.rules.name}"
    t0 = time.perf_counter()
    model = METHODS[method].train(task, demos, budget, seed, progress)
    train_seconds = time.perf_counter() - t0
    rec.keep(model, task.id, method, task.data, seed)
    metrics = evaluate_method(model, task, task.episodes(budget), seed)
    metrics["train_seconds"] = train_seconds
    rec.add(task.id, method, variant, seed, metrics, skip=("eval_seconds",))
    rec.run(task=task.id, method=method, seed=seed, train_seconds=train_seconds,
            eval_seconds=metrics["eval_seconds"],
            protocol=task.rules.name if task.rules is not None else LEGACY)
    metric = get_task(task.id).metric
    rec.say(f"{task.id:>10} {method:>16} seed {seed}: {metric} "
            f"{metrics[metric]:8.2f}  train {train_seconds:6.1f}s  "
            f"eval {metrics['eval_seconds']:5.1f}s")


def table1(df: pd.DataFrame, digits: int = 1) -> pd.DataFrame:
    """``mean ± std`` over seeds per method (rows) and task (columns), ours beside the
    paper's Table 1. Tasks or methods not in ``df`` are left out."""
    cells = {}
    for (task_id, method), sub in df.groupby(["task", "method"], sort=False):
        values = sub[sub.metric == get_task(task_id).metric]["value"]
        d = 0 if task_id == "walker" else digits
        cells[(method, (task_id, "ours"))] = mean_std(values, d)
        cells[(method, (task_id, "paper"))] = format_mean_std(*paper_numbers.TABLE1[(method, task_id)], d)
    table = pd.Series(cells).unstack()
    tasks = [t for t in TASKS if t in set(df.task)]
    table = table.reindex(index=[m for m in METHODS if m in set(df.method)],
                          columns=pd.MultiIndex.from_product([tasks, ["ours", "paper"]]))
    return table


def protocols_table(first: pd.DataFrame, rerun: pd.DataFrame,
                    methods: tuple[str, ...] = ("BC", "DBC")) -> pd.DataFrame:
    """Each task's ``methods`` under our first protocol ("dbc-lite-v1", ``first``: the
    stored ``benchmark_v1``) and under the authors' (``rerun``: ``benchmark``), mean ± std
    over each run's seeds, beside the paper's. The runs differ in protocol and seeds, so
    the columns are set side by side, not paired; a cell not run yet is left empty. The
    columns name the protocols as every page does (:func:`dbc_lite.protocols.reader_name`,
    over all tasks)."""
    runs = {f"{reader_name(protocol, across_tasks=True)} ({df.seed.nunique()} seeds)": df
            for protocol, df in ((LEGACY, first), (TABLE1_PROTOCOL, rerun))}
    rows = []
    for task_id in TASKS:
        d, metric = (0 if task_id == "walker" else 1), get_task(task_id).metric
        for method in methods:
            row = {"task": task_id, "method": method}
            for column, df in runs.items():
                cell = df[(df.task == task_id) & (df.method == method)]
                row[column] = (mean_std(seed_values(cell, metric), d)
                               if (cell.metric == metric).any() else None)
            row["paper"] = format_mean_std(*paper_numbers.TABLE1[(method, task_id)], 2 * d)
            rows.append(row)
    return pd.DataFrame(rows)


# The paper's claimed ties, with their equivalence margins: DBC "performs competitively"
# with BC on WALKER (Section 5.3); every other Table 1 cell is an ordering.
PAPER_TIES: dict[tuple[str, str], float] = {("walker", "BC"): WALKER_TIE_MARGIN}


def table1_claims(df: pd.DataFrame) -> pd.DataFrame:
    """The paper's Table 1 claims that involve DBC, each decided by the book's verdict rule
    (:func:`dbc_book.stats.decide`: paired differences over seeds, their 95% t
    interval).

    One row per task in ``df`` and per other method: "DBC > X" as the paper's means have it
    ("X > DBC" where the paper has X ahead), or "DBC ≈ X" for the ties of
    :data:`PAPER_TIES`; the paper's means, ours (mean ± std over seeds), the number of seeds,
    the mean paired difference, its interval and the verdict.
    """
    rows = []
    for task_id in [t for t in TASKS if t in set(df.task)]:
        metric = get_task(task_id).metric
        here = df[df.task == task_id]
        if "DBC" not in set(here.method):
            continue
        d = 0 if task_id == "walker" else 1
        dbc = seed_values(here, metric, method="DBC")
        for other in [m for m in METHODS if m != "DBC" and m in set(here.method)]:
            pa, pb = paper_numbers.TABLE1[("DBC", task_id)][0], paper_numbers.TABLE1[(other, task_id)][0]
            theirs = seed_values(here, metric, method=other)
            margin = PAPER_TIES.get((task_id, other))
            if margin is not None:
                claim = Claim(f"DBC ≈ {other}", f"{pa:.2f} vs {pb:.2f}", dbc, theirs,
                              margin, d)
            elif pa > pb:
                claim = Claim(f"DBC > {other}", f"{pa:.2f} vs {pb:.2f}", dbc, theirs,
                              digits=d)
            else:
                claim = Claim(f"{other} > DBC", f"{pb:.2f} vs {pa:.2f}", theirs, dbc,
                              digits=d)
            rows.append((task_id, claim))
    table = claims_table([c for _, c in rows])
    table.insert(0, "task", [t for t, _ in rows])
    return table


# --------------------------------------------------------------- inference speed


def run_inference(config: InferenceConfig, progress: bool = True
                  ) -> tuple[pd.DataFrame, list[dict]]:
    """Evaluation episodes per second on MAZE of BC, DBC, Implicit BC and Diffusion Policy
    (Section 5.3), all in one run on this machine, on the same episodes.

    Each method is trained once (seed 1) at the budget's benchmark sizes and evaluated on
    ``eval_episodes`` MAZE episodes stepped together, twice (the faster pass is timed).
    Episodes end on success, so a better
    policy also finishes sooner: ``steps_per_second`` is reported beside
    ``episodes_per_second``. The ratios DBC / Implicit BC and DBC / Diffusion Policy are
    rows of their own (method ``"DBC / Implicit BC"``, metric ``episodes_per_second_ratio``).
    """

    return run_pieces("inference", run_inference_piece, config, INFERENCE_PIECES, progress)


# One piece: the experiment measures the methods' speeds against one another on one
# machine, which runs beside each other would distort, and its ratio rows need them all.
INFERENCE_PIECES = ("every method, one after another",)


def run_inference_piece(config: InferenceConfig, piece: str, rec: Recorder) -> None:
    """The whole of :func:`run_inference` (its one piece)."""
    budget, task, progress = config.budget, config.task, rec.progress
    demos = task.load_demonstrations(budget, progress)
    n_episodes, seed, speed = task.episodes(budget), budget.seeds[0], {}
    for method in config.methods:
        t0 = time.perf_counter()
        model = METHODS[method].train(task, demos, budget, seed, progress)
        train_seconds = time.perf_counter() - t0
        rec.keep(model, task.id, method, "", seed)
        # The same episodes twice; the faster pass counts (the first also pays for
        # building the environments, and a shared machine adds noise).
        rules = None if task.protocol is None else task.rules
        result, again = (evaluate(model.act, task.id, n_episodes, seed=seed, rules=rules)
                         for _ in range(2))
        seconds = min(result.seconds, again.seconds)
        speed[method] = n_episodes / seconds
        metrics = {"episodes_per_second": speed[method],
                   "steps_per_second": float(result.lengths.sum()) / seconds,
                   "success_rate": result.success_rate,
                   "mean_episode_length": float(result.lengths.mean())}
        rec.add(task.id, method, "", seed, metrics)
        rec.run(method=method, seed=seed, train_seconds=train_seconds, eval_seconds=seconds,
                machine=machine_name())
        rec.say(f"{method:>16}: {metrics['episodes_per_second']:8.2f} episodes/s "
                f"{metrics['steps_per_second']:9.0f} steps/s  success "
                f"{result.success_rate:5.1f}%")
    for other in ("Implicit BC", "Diffusion Policy"):
        rec.add(task.id, f"DBC / {other}", "", seed,
                {"episodes_per_second_ratio": speed["DBC"] / speed[other]})


def inference_table(df: pd.DataFrame) -> pd.DataFrame:
    """Episodes per second (ours, and the paper's on one RTX 3080 Ti), the ratios
    DBC / Implicit BC and DBC / Diffusion Policy (the paper: 3.1 and 22.3), and our env
    steps per second (the cost per step, whatever the episodes' lengths)."""
    ours = df[df.metric.isin(["episodes_per_second", "episodes_per_second_ratio"])]
    ours = ours.groupby("method", sort=False)["value"].mean()
    steps = df[df.metric == "steps_per_second"].groupby("method")["value"].mean()
    theirs = dict(paper_numbers.INFERENCE_EPISODES_PER_SECOND)
    for other in ("Implicit BC", "Diffusion Policy"):
        theirs[f"DBC / {other}"] = theirs["DBC"] / theirs[other]
    return pd.DataFrame({"episodes/s (ours)": ours.round(2),
                         "episodes/s (paper, RTX 3080 Ti)": [
                             round(theirs[m], 2) if m in theirs else np.nan for m in ours.index],
                         "steps/s (ours)": [round(float(steps[m])) if m in steps else np.nan
                                            for m in ours.index]})
