"""Can we tell DBC from BC? Three experiments that pair the two seed by seed (book chapters
"DBC" and "Where DBC helps", and the page "Claims"):

* ``maze_power``: BC against DBC on MAZE, the authors' ``maze.pt`` under the authors'
  MAZE protocol, trained and evaluated exactly as Table 1's MAZE cell (the registry's
  train functions at the budget's benchmark sizes, :func:`dbc_book.registry.evaluate_method`),
  with 10 seeds at the book and paper budgets: its rows for seeds 1-5 are those of the
  ``benchmark`` experiment's MAZE cell.
* ``budget_study``: the same pair at 1, 2 and 4 times the benchmark sizes' policy and
  diffusion-model steps (:func:`scaled_budget`), 5 seeds at 1x and 10 at 2x and 4x, where
  5 left the interval straddling 0: is the book budget's null result a property of the
  method or of the budget?
* ``data_size``: the same pair trained on the first 10, 25, 50 and 100 episodes of
  ``maze.pt`` (10 seeds), and on FETCHPICK under the authors' protocol with the whole
  episodes within a quarter, half and all of the benchmark's transitions (5 seeds). Each
  DBC's diffusion model is fit on the reduced data its policy sees (the registry's DBC
  fits it on the demonstrations it is given).

Why FETCHPICK and not FETCHPUSH: the authors published FETCHPICK's protocol (their
demonstration script, observation and holdout evaluation), FETCHPUSH's we chose
ourselves; and under that protocol BC on FETCHPICK is below the ceiling at the book budget
(chapter "The benchmark", the protocol study), so a gain of DBC has room to show.

**Pairing.** At each point and seed, BC and DBC see the same demonstrations, start from
the same initialization with the same minibatches (``train_policy`` seeds both from the
seed), and are evaluated on the same episodes (the evaluation is seeded by the seed);
DBC's diffusion model is fit once per point and seed. Each point's claim DBC > BC is
decided by the book's rule (:func:`dbc_book.stats.decide`). A run is a sequence of
independent pieces, one point and seed each (:func:`study_pieces`, :func:`run_study_piece`).

**Cost.** Training time grows with the steps, not the data. A stored result's provenance
records its wall time (``wall_seconds``) and each run's (``runs``: ``train_seconds``,
``eval_seconds``). The last two experiments run one point at a time (``python -m
dbc_lite reproduce data_size --budget book --point maze:10``), each point's rows
replacing theirs in the stored result.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import ClassVar

import pandas as pd

from dbc_book import loss_traces, paper_numbers

from dbc_lite import validate
from dbc_book.budget import Budget
from dbc_book.seeds import SEEDS
from dbc_lite.core.demonstrations import Demonstrations
from dbc_book.experiments.base import ExperimentConfig, Recorder
from dbc_book.experiments.differences import paired_claims, point_x
from dbc_book.experiments.table1 import TABLE1_PROTOCOL
from dbc_book.registry import (FETCH_DATA_SEED, MAZE, TASKS, TaskEntry, Training,
                               train_and_evaluate)
from dbc_lite.validate import InputError

PROTOCOL = TABLE1_PROTOCOL  # trained and evaluated as Table 1's cells
PAIR = ("BC", "DBC")
TASK_NAMES = {"maze": "MAZE", "fetch_pick": "FETCHPICK", "fetch_push": "FETCHPUSH"}
_DEMOS: dict[str, Demonstrations] = {}  # a task's demonstrations, loaded once per process


@dataclass(frozen=True)
class MazePairConfig(ExperimentConfig):
    """What the MAZE studies under the authors' protocol share (these, and the
    normalization study of :mod:`dbc_book.experiments.authors_settings`): the task, the
    seeds (``None``: the budget's; at book and paper, ``SEEDS``'s) and the version."""

    SEEDS: ClassVar[dict[str, tuple[int, ...]]] = SEEDS["study"]

    task: TaskEntry = MAZE.under(PROTOCOL)
    seeds: tuple[int, ...] | None = None
    protocol: int = 1

    def __post_init__(self):
        validate.seeds(self.seeds, "seeds")

    @classmethod
    def from_budget(cls, budget: Budget):
        return cls(budget, seeds=cls.SEEDS.get(budget.name))


@dataclass(frozen=True)
class MazePowerConfig(MazePairConfig):
    """Table 1's MAZE cell, BC and DBC, with more seeds (``None``: the budget's)."""

    SEEDS: ClassVar[dict[str, tuple[int, ...]]] = SEEDS["paired"]

    def points(self) -> list["Point"]:
        """The points of the run, in order (:func:`maze_power_points`)."""
        return maze_power_points(self)


@dataclass(frozen=True)
class BudgetStudyConfig(MazePairConfig):
    """The MAZE pair at ``factors`` times the budget's policy and diffusion-model steps,
    with ``factor_seeds``' seeds at the factors it names (the others: ``seeds``)."""

    factors: tuple[int, ...] = (1, 2, 4)
    # 10 seeds where 5 left the interval straddling 0 (the 5-seed run: at 2x and 4x). At
    # its default (smoke) it is not hashed: the stored hashes stay.
    factor_seeds: dict | None = field(default=None, metadata={"omit_default": True})

    def __post_init__(self):
        super().__post_init__()
        validate.integers("factors (multiples of the budget's steps)", self.factors, 1, distinct=True)
        for k, seeds in (self.factor_seeds or {}).items():
            if k not in self.factors:
                raise InputError(f"factor_seeds names factor {k!r}, which is not one of the "
                                 f"factors {self.factors}")
            validate.integers(f"factor_seeds[{k}]", seeds, 0, distinct=True)

    @classmethod
    def from_budget(cls, budget: Budget):
        more = SEEDS["paired"].get(budget.name)
        return cls(budget, seeds=cls.SEEDS.get(budget.name),
                   factor_seeds=None if more is None else {2: more, 4: more})

    def points(self) -> list["Point"]:
        """The points of the run, in order (:func:`budget_study_points`)."""
        return budget_study_points(self)


@dataclass(frozen=True)
class DataSizeConfig(ExperimentConfig):
    """The pair on the first ``maze_episodes`` episodes of ``maze.pt``, and on the whole
    episodes within ``fetch_shares`` of the benchmark's Fetch transitions."""

    maze: TaskEntry = MAZE.under(PROTOCOL)
    maze_episodes: tuple[int, ...] = (10, 25, 50, 100)
    maze_seeds: tuple[int, ...] | None = None
    fetch: TaskEntry = TASKS["fetch_pick"].under(PROTOCOL)
    fetch_shares: tuple[float, ...] = (0.25, 0.5, 1.0)
    fetch_seeds: tuple[int, ...] | None = None
    fetch_data_seed: int = FETCH_DATA_SEED
    protocol: int = 1

    def __post_init__(self):
        validate.seeds(self.maze_seeds, "maze_seeds")
        validate.seeds(self.fetch_seeds, "fetch_seeds")
        validate.integers("maze_episodes", self.maze_episodes, 1, distinct=True)
        if not self.fetch_shares or len(set(self.fetch_shares)) != len(self.fetch_shares) or \
                any(not 0 < s <= 1 for s in self.fetch_shares):
            raise InputError(f"fetch_shares must be distinct shares of the transitions in "
                             f"(0, 1], at least one, got {self.fetch_shares!r}")

    @property
    def seeds(self) -> tuple[int, ...]:
        """Every seed the study runs (MAZE's and FETCHPICK's), for the provenance."""
        return tuple(sorted(set(self.maze_seeds or self.budget.seeds)
                            | set(self.fetch_seeds or self.budget.seeds)))

    def points(self) -> list["Point"]:
        """The points of the run, in order (:func:`data_size_study_points`)."""
        return data_size_study_points(self)

    @classmethod
    def from_budget(cls, budget: Budget):
        return cls(budget, maze_seeds=SEEDS["paired"].get(budget.name),
                   fetch_seeds=SEEDS["study"].get(budget.name))


# ------------------------------------------------------------------- the points


@dataclass(frozen=True)
class Point:
    """One point of a study: its name (``--point``), the task entry, the rows' variant,
    the seeds, the budget it trains at, and which demonstrations: all, the first
    ``episodes``, or the whole episodes within ``share`` of the transitions."""

    name: str
    task: TaskEntry
    variant: str
    seeds: tuple[int, ...]
    budget: Budget
    episodes: int | None = None
    share: float | None = None
    extra: dict = field(default_factory=dict)  # metrics recorded beside the evaluation's

    @property
    def sized(self) -> bool:
        """Whether the point trains on part of the demonstrations (its rows then record
        their episodes and pairs)."""
        return self.episodes is not None or self.share is not None


def scaled_budget(budget: Budget, task_id: str, factor: int) -> Budget:
    """``budget`` with the policy and diffusion-model steps of ``task_id``'s BC and DBC
    times ``factor``: the benchmark sizes' ``steps`` and ``dm_steps``, or, at a budget that
    follows the authors per task (``paper``), that task's epochs. Learning rates, batch
    size and evaluation stay; the learning rate decays to 0 over the longer run.

    Raises:
        InputError: ``factor`` is not an integer >= 1.
    """
    validate.integers("factor", (factor,), 1)
    size, own = budget.benchmark, budget.benchmark.for_task(task_id)
    if own is not None:
        own = dataclasses.replace(own, policy_epochs=own.policy_epochs * factor,
                                  dm_epochs=own.dm_epochs * factor)
        return dataclasses.replace(budget, benchmark=dataclasses.replace(
            size, tasks={**size.tasks, task_id: own}))
    return dataclasses.replace(budget, benchmark=dataclasses.replace(
        size, steps=size.steps * factor, dm_steps=size.dm_steps * factor))


def maze_power_points(config: MazePowerConfig) -> list[Point]:
    """The 10-seed comparison's one point: Table 1's MAZE cell, all of ``maze.pt``."""
    return [Point("all", config.task, _variant(config.task),
                  config.seeds or config.budget.seeds, config.budget)]


def budget_study_points(config: BudgetStudyConfig) -> list[Point]:
    """The budget study's points, one per step multiple, in the order they run."""
    points = []
    for k in config.factors:
        budget = scaled_budget(config.budget, config.task.id, k)
        t = Training.of(config.task, budget)  # what the registry's BC and DBC will run
        seeds = (config.factor_seeds or {}).get(k) or config.seeds or config.budget.seeds
        points.append(Point(f"{k}x", config.task, f"{k}x steps", seeds, budget,
                            extra={"policy_steps": t.steps, "dm_steps": t.dm_steps}))
    return points


def data_size_study_points(config: DataSizeConfig) -> list[Point]:
    """The data-size study's points, MAZE's sizes then FETCHPICK's, in the order they run
    (chapter "Where DBC helps" lists their data)."""
    b = config.budget
    return ([Point(f"maze:{n}", config.maze, f"{n} episodes", config.maze_seeds or b.seeds, b,
                   episodes=n) for n in config.maze_episodes]
            + [Point(f"{config.fetch.id}:{s:.0%}", config.fetch, f"{s:.0%} of the transitions",
                     config.fetch_seeds or b.seeds, b, share=s) for s in config.fetch_shares])


def point_keys(config) -> dict[str, tuple[str, str]]:
    """A study's points (``--point``): name -> (task, variant) of their rows."""
    return {p.name: (p.task.id, p.variant) for p in config.points()}


def _demonstrations(task: TaskEntry, budget: Budget, progress: bool) -> Demonstrations:
    """The task's demonstrations under its protocol, loaded (or collected) once per
    process: the Fetch experts' 10k transitions take a while, and every point reuses them."""
    key = repr((task.settings(), budget.benchmark.fetch_transitions))
    if key not in _DEMOS:
        _DEMOS[key] = task.load_demonstrations(budget, progress)
    return _DEMOS[key]


def point_demonstrations(point: Point, progress: bool = False) -> Demonstrations:
    """The demonstrations of a point: the task's, or the first of their whole episodes."""
    demos = _demonstrations(point.task, point.budget, progress)
    if point.episodes is not None:
        return demos.first(point.episodes)
    if point.share is not None:
        within = int((demos.episode_ends <= point.share * len(demos)).sum())
        return demos.first(max(1, within))
    return demos


# ------------------------------------------------------------------- the runs


def _variant(task: TaskEntry) -> str:
    """The rows' variant of Table 1 (:func:`dbc_book.experiments.table1.run_benchmark`)."""
    return task.data if task.protocol is None else f"{task.data}, {task.rules.name}"


def train_pair(rec: Recorder, point: Point, seed: int, demos: Demonstrations,
               progress: bool = False) -> None:
    """BC and DBC of one point and seed, as Table 1 trains and evaluates them, recorded
    into ``rec`` (with the point's demonstrations' size and its ``extra`` metrics)."""
    task, budget = point.task, point.budget
    extra = dict(point.extra)
    if point.sized:
        extra.update(demo_episodes=demos.n_episodes, demo_pairs=len(demos))
    for method in PAIR:
        model, metrics = train_and_evaluate(method, task, demos, budget, seed, progress)
        train_seconds = metrics["train_seconds"]
        rec.keep(model, task.id, method, point.variant, seed)
        # BC fits no diffusion model: its rows carry no DDPM steps.
        own = {k: v for k, v in extra.items() if method == "DBC" or k != "dm_steps"}
        rec.add(task.id, method, point.variant, seed, {**metrics, **own},
                skip=("eval_seconds",))
        rec.run(task=task.id, method=method, variant=point.variant, seed=seed,
                demo_episodes=demos.n_episodes, train_seconds=train_seconds,
                eval_seconds=metrics["eval_seconds"])
        rec.say(f"{task.id:>10} {method:>4} {point.variant:<24} seed {seed}: success "
                f"{metrics['success_rate']:5.1f}%  train {train_seconds:6.1f}s")


def study_pieces(config, points: list[str] | None = None) -> list[tuple[str, int]]:
    """The independent pieces of a run of ``config`` (restricted to the named ``points``):
    (point name, seed), in the run's order; each needs nothing from the others."""
    return [(p.name, seed) for p in config.points() if points is None or p.name in points
            for seed in p.seeds]


def run_study_piece(config, piece: tuple[str, int], rec: Recorder) -> None:
    """One piece of :func:`study_pieces` (the pair of one point and seed) into ``rec``."""
    name, seed = piece
    point = next(p for p in config.points() if p.name == name)
    train_pair(rec, point, seed, point_demonstrations(point, rec.progress), rec.progress)


def _run(name: str, config, progress: bool, points: list[str] | None = None
         ) -> tuple[pd.DataFrame, list[dict]]:
    rec = Recorder(name, progress)
    # Every point's demonstrations first: a size the data cannot give fails before any
    # training.
    for point in config.points():
        if points is None or point.name in points:
            point_demonstrations(point, progress)
    for piece in study_pieces(config, points):
        with loss_traces.piece(piece):  # what it trains, for the smoke reference check
            run_study_piece(config, piece, rec)
    return rec.result()


def run_maze_power(config: MazePowerConfig, progress: bool = True
                   ) -> tuple[pd.DataFrame, list[dict]]:
    """BC and DBC on MAZE (Table 1's cell) for each seed of the configuration."""
    return _run("maze_power", config, progress)


def run_budget_study(config: BudgetStudyConfig, progress: bool = True,
                     points: list[str] | None = None) -> tuple[pd.DataFrame, list[dict]]:
    """BC and DBC at each step multiple (``points``: their names; ``None``: all)."""
    return _run("budget_study", config, progress, points)


def run_data_size(config: DataSizeConfig, progress: bool = True,
                  points: list[str] | None = None) -> tuple[pd.DataFrame, list[dict]]:
    """BC and DBC at each data size (``points``: their names; ``None``: all)."""
    return _run("data_size", config, progress, points)


# ------------------------------------------------------------------- the claims


def _table1(task: str) -> str:
    return f"{paper_numbers.TABLE1[('DBC', task)][0]:.2f} vs {paper_numbers.TABLE1[('BC', task)][0]:.2f}"


# The points with all of the data (maze.pt's 100 episodes, the benchmark's transitions).
ALL_DATA = ("100 episodes", "100% of the transitions")
MAZE_POWER_CLAIM = "DBC > BC, the authors' data, the authors' protocol"


def maze_power_claims(df: pd.DataFrame) -> pd.DataFrame:
    """Table 1's MAZE claim DBC > BC on the 10 seeds of ``maze_power``, by the rule."""
    return paired_claims(df, lambda t, v: MAZE_POWER_CLAIM, lambda t, v: _table1(t))


def budget_claims(df: pd.DataFrame) -> pd.DataFrame:
    """DBC > BC at each training length of ``budget_study``, by the rule (the paper
    trains at its own budget only: no paper column)."""
    def text(task, variant):
        steps = (point_x(df, task, variant, "policy_steps"), point_x(df, task, variant, "dm_steps"))
        return (f"DBC > BC at {variant.split()[0]} the steps ({steps[0]:,.0f} policy, "
                f"{steps[1]:,.0f} diffusion-model)")
    return paired_claims(df, text, lambda t, v: "—")


def data_size_claims(df: pd.DataFrame) -> pd.DataFrame:
    """DBC > BC at each data size of ``data_size``, by the rule; the paper's Table 1
    beside the points with all of the data (it has no smaller ones)."""
    def text(task, variant):
        return (f"DBC > BC, {TASK_NAMES.get(task, task)}, {variant} "
                f"({point_x(df, task, variant, 'demo_pairs'):,.0f} pairs)")

    return paired_claims(df, text, lambda t, v: _table1(t) if v in ALL_DATA else "—")
