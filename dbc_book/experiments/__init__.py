"""The experiments of the book, one module per group of chapters, each experiment with a
frozen configuration dataclass built from the budget, which is both what runs and what is
hashed and stored (:mod:`dbc_book.results`):

* :mod:`~dbc_book.experiments.maze`: BC and DBC on MAZE (chapters 1-3);
* :mod:`~dbc_book.experiments.generalization` and :mod:`~dbc_book.experiments.spiral`:
  generalization and manifold overfitting (Section 5.4; chapters 4-5);
* :mod:`~dbc_book.experiments.generative_models`: Table 2 (chapter 6);
* :mod:`~dbc_book.experiments.ablations`: Table 3 and Section 5.6.2 (chapter 7);
* :mod:`~dbc_book.experiments.table1` and :mod:`~dbc_book.experiments.baseline_checks`:
  Table 1, inference speed, and two checks of its baselines (chapter 8);
* :mod:`~dbc_book.experiments.protocol_study`: BC under the authors' evaluation protocols,
  one deviation at a time (chapter 8);
* :mod:`~dbc_book.experiments.paired_studies`: DBC against BC with 10 seeds, against
  training length and against the number of demonstrations (chapters 3 and 9);
* :mod:`~dbc_book.experiments.authors_settings`: DBC against BC with the authors' λ, DDPM
  and training length (chapter 3).

:data:`EXPERIMENTS` is the registry of experiments by name, imported here in code.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Callable

from dbc_book import registry
from dbc_book.experiments import (ablations, authors_settings, baseline_checks,
                                  generalization, generative_models, maze, paired_studies,
                                  protocol_study, spiral, table1)
from dbc_book.experiments.base import seed_pieces, seed_rows


@dataclass(frozen=True)
class Experiment:
    """One experiment: its name (of ``results/<name>-<budget>.*``), its configuration type
    (``config.from_budget(budget)``), and ``run(config, progress) -> (rows, runs)``.

    ``pieces(config)`` lists the run's independent pieces in its order and
    ``run_piece(config, piece, rec)`` runs one into a recorder; ``run`` is those pieces
    one after another (:func:`dbc_book.experiments.base.run_pieces`), and
    :mod:`dbc_book.fanout` runs them as parallel tasks. ``rows_as``: the first column of
    the rows, where it is not ``name``.

    ``cells``: the experiment can be run for some tasks and methods
    (``run(config, progress, tasks, methods)``, ``pieces(config, tasks, methods)``), each
    run's rows replacing theirs in the stored result; ``select`` checks such a
    restriction. ``datasets(config, tasks)``: the authors' datasets a run reads (checked
    or downloaded before it starts).

    ``points(config) -> {name: (task, variant)}``: the experiment can be run one point at a
    time (``run(config, progress, points)``, ``pieces(config, points)``, ``reproduce ...
    --point NAME``), each point's rows (those of its task and variant) replacing theirs in
    the stored result.

    ``rows_of_piece(config, piece) -> {column: value}``: where each piece is one seed whose
    rows do not depend on the run's other seeds, the values of the columns that pick its
    rows (and runs) out of a stored result, so that a run with more seeds takes the seeds
    a stored result of the same configuration already has (:mod:`dbc_book.resume`).
    """

    name: str
    config: type
    run: Callable
    pieces: Callable
    run_piece: Callable
    cells: bool = False
    datasets: Callable = None
    rows_as: str | None = None

    points: Callable = None
    rows_of_piece: Callable = None

    @property
    def cell_columns(self) -> tuple[str, str]:
        """The columns of the rows that name the part of a run they belong to: (task,
        method) for an experiment of cells, (task, variant) for one of points."""
        return ("task", "variant") if self.points is not None else ("task", "method")

    def select_points(self, config, names: list[str] | None) -> list[str]:
        """Check a ``--point`` restriction; ``None`` means every point, in order.

        Raises:
            ValueError: an experiment without points, or an unknown point, naming the
                known ones.
        """
        if self.points is None:
            raise ValueError(f"the experiment {self.name!r} has no points (--point)")
        known = list(self.points(config))
        for name in names or ():
            if name not in known:
                raise ValueError(f"unknown point {name!r} of {self.name!r}; choose from "
                                 f"{known}")
        return [p for p in known if names is None or p in names]

    def official_datasets(self, config, tasks: list[str] | None = None) -> list[str]:
        """The authors' datasets a run of ``config`` (restricted to ``tasks``) reads: its
        own ``datasets``, or those of the registry's task entries in its configuration."""
        if self.datasets is not None:
            return list(self.datasets(config, tasks))
        names = []
        for f in dataclasses.fields(config):
            value = getattr(config, f.name)
            for entry in value if isinstance(value, tuple) else (value,):
                if isinstance(entry, registry.TaskEntry) and entry.official_dataset and (
                        tasks is None or entry.id in tasks):
                    names.append(entry.official_dataset)
        return list(dict.fromkeys(names))

    def protocol_names(self, config) -> list[str]:
        """The protocols (:mod:`dbc_lite.protocols`) a run of ``config`` evaluates under: its
        task entries' (WALKER has none), or, for the experiments on MAZE alone, the
        configuration's ``MAZE_RULES``; ``[]`` where neither applies (Section 5.4)."""
        names = []
        for f in dataclasses.fields(config):
            value = getattr(config, f.name)
            for entry in value if isinstance(value, tuple) else (value,):
                if isinstance(entry, registry.TaskEntry) and entry.rules is not None:
                    names.append(entry.rules.name)
        names.extend([config.MAZE_RULES] if getattr(config, "MAZE_RULES", None) else [])
        return list(dict.fromkeys(names))

    def dbc_settings(self, config) -> list[str]:
        """What DBC trains with in a run of ``config``, in words, per task entry of its
        configuration: the λ in force and whose it is
        (:func:`dbc_book.registry.lam_in_force`), and the DDPM architecture; ``[]`` for
        the experiments on MAZE alone, whose rows name their λ (chapters 1-7), and for a
        task entry marked ``{"dbc_settings": False}`` (a λ grid: its rows name each λ)."""
        out = []
        for f in dataclasses.fields(config):
            if not f.metadata.get("dbc_settings", True):
                continue
            value = getattr(config, f.name)
            for entry in value if isinstance(value, tuple) else (value,):
                if isinstance(entry, registry.TaskEntry):
                    lam, whose = registry.lam_in_force(entry, config.budget)
                    whose = {"book": "the book's", "authors": "the authors'"}[whose]
                    out.append(f"{entry.id}: DBC's λ = {lam:g} ({whose}), "
                               f"{registry.dm_architecture_name(entry.dm_architecture)}")
        return list(dict.fromkeys(out))

    @staticmethod
    def select(tasks, methods):
        return registry.resolve(tasks, methods)

    def split(self, config, cells: tuple[list[str], list[str]] | None = None,
              points: list[str] | None = None) -> list:
        """The pieces of a run of ``config`` (restricted to ``cells``, the tasks and
        methods of an experiment of cells, or to ``points``), in the order the run takes
        them."""
        if cells:
            return list(self.pieces(config, *cells))
        return list(self.pieces(config, points) if points else self.pieces(config))


EXPERIMENTS: dict[str, Experiment] = {e.name: e for e in (
    # chapters "Behavioral cloning on MAZE" to "DBC"
    Experiment("maze", maze.MazeConfig, maze.run_maze, maze.maze_pieces, maze.run_maze_piece,
               datasets=lambda config, tasks: ("maze",)),  # the authors' maze.pt
    # Section 5.4, Fig. 4: chapters "Generalization" and "Manifold overfitting"
    Experiment("generalization", generalization.GeneralizationConfig,
               generalization.run_generalization, generalization.generalization_pieces,
               generalization.run_generalization_piece),
    # the stricter generalization test of the same chapter (unseen goal regions, 5 seeds)
    Experiment("generalization_strict", generalization.StrictGeneralizationConfig,
               generalization.run_generalization_strict,
               generalization.generalization_pieces, generalization.run_generalization_piece),
    Experiment("spiral", spiral.SpiralConfig, spiral.run_spiral, seed_pieces,
               spiral.run_spiral_piece),
    # Table 2, Table 3, Section 5.6.2: chapters "Which generative model?" and "Ablations"
    Experiment("generative_models", generative_models.GenerativeModelsConfig,
               generative_models.run_generative_models, maze.stacked_bc_pieces,
               generative_models.run_generative_models_piece),
    Experiment("lambda", ablations.LambdaConfig, ablations.run_lambda,
               maze.stacked_bc_pieces, ablations.run_lambda_piece),
    Experiment("normalization", ablations.NormalizationConfig, ablations.run_normalization,
               seed_pieces, ablations.run_normalization_piece, rows_of_piece=seed_rows),
    # Table 1 and inference efficiency: chapter "The benchmark"
    Experiment("benchmark", table1.BenchmarkConfig, table1.run_benchmark,
               table1.benchmark_pieces, table1.run_benchmark_piece, cells=True),
    # Table 1 as first run, under our protocol "dbc-lite-v1" (3 seeds): the same chapter
    Experiment("benchmark_v1", table1.BenchmarkV1Config, table1.run_benchmark,
               table1.benchmark_pieces, table1.run_benchmark_piece, cells=True,
               rows_as="benchmark"),
    Experiment("inference", table1.InferenceConfig, table1.run_inference,
               lambda config: table1.INFERENCE_PIECES, table1.run_inference_piece),
    # Table 1's baselines at longer training or a wider search: the same chapter
    Experiment("dp_steps", baseline_checks.DpStepsConfig, baseline_checks.run_dp_steps,
               baseline_checks.dp_steps_pieces, baseline_checks.run_dp_steps_piece),
    Experiment("ibc_search", baseline_checks.IbcSearchConfig,
               baseline_checks.run_ibc_search, seed_pieces,
               baseline_checks.run_ibc_search_piece),
    # BC under the authors' protocols, one deviation at a time: the same chapter
    Experiment("protocol_study", protocol_study.ProtocolStudyConfig,
               protocol_study.run_protocol_study, protocol_study.protocol_study_pieces,
               protocol_study.run_protocol_study_piece),
    Experiment("dm_depth", protocol_study.DmDepthConfig, protocol_study.run_dm_depth,
               protocol_study.dm_depth_pieces, protocol_study.run_dm_depth_piece),
    # DBC against BC: 10 seeds on MAZE (chapter "DBC", the page "Claims"), training length
    # (chapter "DBC") and the number of demonstrations (chapter "Where DBC helps")
    Experiment("maze_power", paired_studies.MazePowerConfig, paired_studies.run_maze_power,
               paired_studies.study_pieces, paired_studies.run_study_piece),
    Experiment("budget_study", paired_studies.BudgetStudyConfig,
               paired_studies.run_budget_study, paired_studies.study_pieces,
               paired_studies.run_study_piece, points=paired_studies.point_keys),
    Experiment("data_size", paired_studies.DataSizeConfig, paired_studies.run_data_size,
               paired_studies.study_pieces, paired_studies.run_study_piece,
               points=paired_studies.point_keys),
    # DBC against BC with the authors' λ, DDPM and training length (chapter "DBC")
    Experiment("authors_settings", authors_settings.AuthorsSettingsConfig,
               authors_settings.run_authors_settings, authors_settings.pieces,
               authors_settings.run_piece, points=authors_settings.point_keys,
               datasets=lambda config, tasks: ("maze", "maze_ddpm"),
               rows_of_piece=authors_settings.rows_of_piece),
    # Table 3 under the authors' MAZE protocol, with their λ = 30 (chapter "Ablations")
    Experiment("lambda_authors_protocol", authors_settings.LambdaAuthorsConfig,
               authors_settings.run_lambda_authors, authors_settings.study_seed_pieces,
               authors_settings.run_lambda_piece, rows_of_piece=seed_rows),
    # Table 2 under the authors' MAZE protocol (chapter "Which generative model?")
    Experiment("generative_models_authors_protocol",
               generative_models.GenerativeModelsAuthorsConfig,
               generative_models.run_generative_models_authors, maze.stacked_bc_pieces,
               generative_models.run_generative_models_piece),
    # Section 5.6.2 under the authors' MAZE protocol (chapter "Ablations")
    Experiment("normalization_authors_protocol", authors_settings.NormalizationAuthorsConfig,
               authors_settings.run_normalization_authors, authors_settings.study_seed_pieces,
               authors_settings.run_normalization_piece, rows_of_piece=seed_rows),
)}


def get_experiment(name: str) -> Experiment:
    """The registry entry of an experiment.

    Raises:
        ValueError: an unknown name, listing the known ones.
    """
    if name not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {name!r}; known: {sorted(EXPERIMENTS)}")
    return EXPERIMENTS[name]
