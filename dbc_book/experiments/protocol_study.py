"""Which of our deviations from the authors' protocols keeps BC at the ceiling (book chapter
"The benchmark")?

BC, trained as Table 1 trains it (the registry's BC at the budget's benchmark sizes), under
protocols that change one part at a time (:mod:`dbc_lite.protocols`):

FETCHPICK

* (a) ``dbc-lite-v1``: our P-controller's demonstrations, the full 25 + 3 observation,
  gymnasium's resets, success at the last step;
* (b) the same demonstrations and observation, evaluated as the authors evaluate
  (holdout object and goal at noise ratio 1.25, success at any step);
* (c) the authors'-style demonstrations (their controller's phases and gains, object and
  goal from the holdout samplers at ratio 1.0, episodes ending at the first success) with
  the full observation, evaluated as the authors do;
* (d) the authors' protocol: (c) with their 16-number observation (and the normalizer's
  threshold for constant dimensions).

MAZE

* ``dbc-lite-v1`` (600 steps, success within 0.45, PointMaze's resets, ``maze.pt`` mapped
  without the particle's offset);
* the same demonstrations under the maze2d-medium-v2 rules (400 steps, 0.5, ±0.1 start and
  goal noise, N(0, 0.1²) initial velocity);
* the authors' protocol: those rules and ``maze.pt`` mapped with the 0.2 offset.

Every condition uses the same seeds, so the conditions are paired by seed: a seed's
policy starts from the same initialization, and two conditions with the same evaluation
face the same evaluation episodes. Every evaluation records both success rules (at the
last step, at any step), so (a) is also scored at any step; the per-episode outcomes
(success at the end, first success, minimum distance) are in the provenance's runs.

A second experiment, ``dm_depth``, checks on MAZE whether the ε-network's depth (the
book's 4 step-conditioned hidden layers or the authors' 3) changes DBC.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from dbc_lite.core.diffusion import ARCHITECTURES, AUTHORS_ARCHITECTURE
from dbc_book.experiments.base import ExperimentConfig, Recorder, run_pieces
from dbc_lite.protocols import AUTHORS, LEGACY, Observation, get_protocol, in_words
from dbc_book.registry import FETCH_DATA_SEED, METHODS, TASKS, TaskEntry
from dbc_book.stats import mean_std


@dataclass(frozen=True)
class Condition:
    """One protocol of the study: its label in the tables and the task entry under it."""

    label: str
    task: TaskEntry
    # How a page names it where the label (which the configuration hash fixes) is not in a
    # reader's words; outside the configuration, so the stored study's hash stays.
    words: str | None = field(default=None, metadata={"config": False})


def _conditions() -> tuple[Condition, ...]:
    pick, maze = TASKS["fetch_pick"], TASKS["maze"]
    v1, authors = get_protocol("fetch_pick", LEGACY), get_protocol("fetch_pick", AUTHORS)
    mazes = get_protocol("maze", AUTHORS)
    return (
        Condition("(a) dbc-lite-v1", pick),
        Condition("(b) v1 data and observation, authors' evaluation",
                  pick.under(v1.replace(name="v1-data-authors-eval",
                                        evaluation=authors.evaluation)),
                  "(b) our first protocol's data and observation, the authors' evaluation"),
        Condition("(c) authors' data, full observation, authors' evaluation",
                  pick.under(authors.replace(name="authors-full-observation",
                                             observation=Observation("full"))),
                  "(c) the authors' data, the full observation, the authors' evaluation"),
        Condition("(d) authors", pick.under(authors)),
        Condition("dbc-lite-v1", maze),
        Condition("maze2d rules, no offset",
                  maze.under(mazes.replace(name="authors-rules-no-offset", d4rl_offset=0.0)),
                  "the authors' rules (maze2d), without their offset"),
        Condition("authors", maze.under(mazes)),
    )


CONDITIONS = _conditions()


@dataclass(frozen=True)
class ProtocolStudyConfig(ExperimentConfig):
    """Everything that determines the study's numbers: the budget (its benchmark sizes),
    the conditions (each task entry under its protocol) and the method."""

    conditions: tuple[Condition, ...] = CONDITIONS
    method: str = "BC"
    fetch_data_seed: int = FETCH_DATA_SEED


def _outcomes(result) -> dict:
    """The per-episode outcomes of an evaluation, for the provenance."""
    if hasattr(result, "found"):  # a Fetch evaluation
        return {"success_final": result.success.astype(int).tolist(),
                "first_success": result.first_success.tolist(),
                "min_distance": np.round(result.min_distance, 4).tolist()}
    return {"success": result.success.astype(int).tolist(),
            "length": result.lengths.tolist(),
            "min_distance": np.round(result.min_distance, 4).tolist()}


def _metrics(result) -> dict:
    if hasattr(result, "found"):
        return {"success_rate": result.success_rate,
                "success_final": result.final_success_rate,
                "success_any": result.any_success_rate,
                "mean_episode_length": float(result.scored_lengths.mean()),
                "mean_min_distance": float(result.min_distance.mean())}
    return {"success_rate": result.success_rate,
            "mean_episode_length": float(result.lengths.mean()),
            "mean_min_distance": float(result.min_distance.mean())}


def _data_key(task: TaskEntry):
    """What a condition's demonstrations depend on: for Fetch its data and observation,
    for MAZE the particle's offset (conditions that share them share one collection)."""
    rules = task.rules
    if hasattr(rules, "data"):
        return task.id, rules.data, rules.observation.view
    return task.id, rules.d4rl_offset


def run_protocol_study(config: ProtocolStudyConfig, progress: bool = True
                       ) -> tuple[pd.DataFrame, list[dict]]:
    """BC under each condition, for each seed of the budget (see the module's docstring).

    Returns:
        Rows ``experiment, task, method, variant (the condition), seed, metric, value``
        and per run its seconds and per-episode outcomes.
    """
    return run_pieces("protocol_study", run_protocol_study_piece, config,
                      protocol_study_pieces(config), progress)


def protocol_study_pieces(config: ProtocolStudyConfig) -> list[tuple[str, int]]:
    """The independent pieces of :func:`run_protocol_study`, in its order: (condition
    label, seed)."""
    return [(cond.label, seed) for cond in config.conditions for seed in config.budget.seeds]


def run_protocol_study_piece(config: ProtocolStudyConfig, piece: tuple[str, int],
                             rec: Recorder) -> None:
    """BC under one condition, from one seed."""
    (label, seed), budget, progress = piece, config.budget, rec.progress
    method = METHODS[config.method]
    task = next(c.task for c in config.conditions if c.label == label)
    # Conditions with the same data share one collection.
    demos = rec.shared(_data_key(task), lambda: task.load_demonstrations(budget, progress))
    t0 = time.perf_counter()
    model = method.train(task, demos, budget, seed, progress)
    train_seconds = time.perf_counter() - t0
    _, result = task.evaluator(model.act, task, task.episodes(budget), seed)
    metrics = {**_metrics(result), "train_seconds": train_seconds}
    rec.add(task.id, method.name, label, seed, metrics)
    rec.run(task=task.id, variant=label, seed=seed, protocol=task.rules.name,
            demonstrations=len(demos), demo_episodes=demos.n_episodes,
            train_seconds=train_seconds, eval_seconds=result.seconds,
            episodes=_outcomes(result))
    rec.say(f"{task.id:>10} {label:<58} seed {seed}: success "
            f"{metrics['success_rate']:5.1f}%  train {train_seconds:6.1f}s")


def protocol_table(df: pd.DataFrame) -> pd.DataFrame:
    """BC's success rate per condition, mean ± std over seeds, and the change from the
    first condition of its task paired by seed (mean ± std of the per-seed differences);
    Fetch conditions also under both success rules. A condition is named in a reader's
    words (the rows keep the protocol's id, which their configuration hash fixes)."""
    words = {c.label: c.words for c in CONDITIONS if c.words}
    rows = []
    for task_id, sub in df.groupby("task", sort=False):
        rate = sub[sub.metric == "success_rate"].pivot(index="seed", columns="variant",
                                                       values="value")
        conditions = list(dict.fromkeys(sub.variant))
        for cond in conditions:
            diff = rate[cond] - rate[conditions[0]]
            row = {"task": task_id, "condition": words.get(cond) or in_words(cond),
                   "success rate (%)": mean_std(rate[cond], 1),
                   "change (paired)": mean_std(diff, 1) if cond != conditions[0] else "",
                   "per seed": ", ".join(f"{v:.0f}" for v in rate[cond])}
            for rule in ("final", "any"):
                values = sub[(sub.variant == cond) & (sub.metric == f"success_{rule}")]["value"]
                row[f"at {rule}"] = mean_std(values, 1) if len(values) else ""
            rows.append(row)
    return pd.DataFrame(rows)


# ------------------------------------------------------- the ε-network's depth on MAZE

DM_ARCHITECTURES: tuple[str | None, ...] = ARCHITECTURES  # the book's and the authors'
# The ε-networks as a page names them (the stored variants keep their ids: dm_variant)
DM_ARCHITECTURE_NAMES = {None: "the book's", AUTHORS_ARCHITECTURE: "the authors' (MLPDiffusion)"}


def dm_variant(architecture: str | None) -> str:
    """The stored variant of DBC under ``architecture`` (its configuration hash fixes it)."""
    return f"ε-network: {architecture or 'dbc-lite-v1'}"


@dataclass(frozen=True)
class DmDepthConfig(ExperimentConfig):
    """DBC on MAZE (Table 1's MAZE entry, its ``dbc-lite-v1`` protocol) with the book's
    ε-network (4 hidden layers, each with a step embedding) and the authors'
    (``MLPDiffusion(depth=4)``: 3); everything else as Table 1 trains DBC."""

    task: TaskEntry = TASKS["maze"]
    architectures: tuple[str | None, ...] = DM_ARCHITECTURES


def run_dm_depth(config: DmDepthConfig, progress: bool = True
                 ) -> tuple[pd.DataFrame, list[dict]]:
    """DBC under each architecture, for each seed of the budget, paired by seed (the same
    demonstrations, initial policy, minibatches and evaluation episodes)."""
    return run_pieces("dm_depth", run_dm_depth_piece, config, dm_depth_pieces(config),
                      progress)


def dm_depth_pieces(config: DmDepthConfig) -> list[tuple[str | None, int]]:
    """The independent pieces of :func:`run_dm_depth`, in its order: (architecture,
    seed)."""
    return [(arch, seed) for arch in config.architectures for seed in config.budget.seeds]


def run_dm_depth_piece(config: DmDepthConfig, piece: tuple[str | None, int],
                       rec: Recorder) -> None:
    """DBC under one ε-network architecture, from one seed."""
    (architecture, seed), budget, progress = piece, config.budget, rec.progress
    demos = rec.shared("demonstrations",
                       lambda: config.task.load_demonstrations(budget, progress))
    task = dataclasses.replace(config.task, dm_architecture=architecture)
    variant = dm_variant(architecture)
    t0 = time.perf_counter()
    model = METHODS["DBC"].train(task, demos, budget, seed, progress)
    train_seconds = time.perf_counter() - t0
    _, result = task.evaluator(model.act, task, task.episodes(budget), seed)
    rec.add(task.id, "DBC", variant, seed, {**_metrics(result),
                                            "train_seconds": train_seconds})
    rec.run(task=task.id, variant=variant, seed=seed, train_seconds=train_seconds,
            eval_seconds=result.seconds, episodes=_outcomes(result))
    rec.say(f"DBC {variant:<28} seed {seed}: success {result.success_rate:5.1f}%  "
            f"train {train_seconds:6.1f}s")


def dm_depth_table(df: pd.DataFrame) -> pd.DataFrame:
    """DBC's MAZE success rate per ε-network, in a reader's words, in the order of
    :data:`DM_ARCHITECTURES` (chapter "The benchmark"): the mean ± std over seeds and each
    seed's rate, in seed order.

    Raises:
        ValueError: a variant that is not one of the experiment's ε-networks.
    """
    names = {dm_variant(a): name for a, name in DM_ARCHITECTURE_NAMES.items()}
    unknown = sorted(set(df.variant) - set(names))
    if unknown:
        raise ValueError(f"not an ε-network of dm_depth: {unknown}; known: {sorted(names)}")
    rates = (df[df.metric == "success_rate"]
             .pivot(index="seed", columns="variant", values="value").sort_index())
    shown = [v for v in names if v in rates.columns]
    return pd.DataFrame({
        "ε-network": [names[v] for v in shown],
        "success rate (%)": [mean_std(rates[v]) for v in shown],
        "per seed": [", ".join(f"{x:.0f}" for x in rates[v]) for v in shown]})
