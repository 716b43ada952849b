"""Is a baseline weak, or is our budget short? Two checks behind Table 1's baseline rows
(book chapter "The benchmark").

At the book budget Diffusion Policy and Implicit BC fall far below the paper's numbers on
the Fetch tasks. These experiments change one thing at a time, all else as in Table 1:

* ``dp_steps``: Diffusion Policy trained :data:`DP_STEPS_FACTOR` times longer on
  FETCHPICK and FETCHPUSH.
* ``ibc_search``: Implicit BC's FETCHPICK models, the very ones of Table 1's cell (same
  seeds, same training), each evaluated with fewer and more samples in its
  derivative-free search (:func:`ibc_search_samples`), and checked on the
  demonstrations' own states for how often the search misses the expert's energy
  (:func:`search_missed`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pandas as pd
import torch

from dbc_book import paper_numbers

from dbc_lite import device
from dbc_lite.baselines.ibc import ImplicitBC, dfo_argmin
from dbc_book.budget import Budget
from dbc_lite.core.demonstrations import Demonstrations, normalized_pairs
from dbc_lite.envs import get_task
from dbc_book.experiments.base import ExperimentConfig, Recorder, run_pieces, seed_pieces
from dbc_lite.core.nets import flush_denormals
from dbc_book.registry import (FETCH_DATA_SEED, METHODS, TASKS, TaskEntry, evaluate_method,
                               train_diffusion_policy_for)
from dbc_book.stats import format_mean_std, mean_std

# ------------------------------------------------ Diffusion Policy, trained longer

# At the book budget every method gets the same steps, and Diffusion Policy collapses on
# the Fetch tasks (5-8% against the paper's 74-87%) while BC does not. This experiment
# trains it DP_STEPS_FACTOR times longer there, all else equal, to tell a weak method
# from a short budget.
DP_STEPS_FACTOR = 4
DP_STEPS_TASKS: tuple[str, ...] = ("fetch_pick", "fetch_push")


@dataclass(frozen=True)
class DpStepsConfig(ExperimentConfig):
    """Everything that determines the numbers of the ``dp_steps`` experiment: Table 1's
    Diffusion Policy (the budget's ``benchmark`` sizes) with ``factor`` times its steps."""

    tasks: tuple[TaskEntry, ...] = tuple(TASKS[t] for t in DP_STEPS_TASKS)
    factor: int = DP_STEPS_FACTOR
    fetch_data_seed: int = FETCH_DATA_SEED
    protocol: int = 1


def run_dp_steps(config: DpStepsConfig, progress: bool = True
                 ) -> tuple[pd.DataFrame, list[dict]]:
    """Diffusion Policy on :data:`DP_STEPS_TASKS` with ``DP_STEPS_FACTOR`` times the
    benchmark's steps (the same network, data, seeds and evaluation as Table 1's row).

    Returns:
        Rows with variant ``"<steps> steps"``: the task's metric, ``final_loss`` (the mean
        training loss over the last 5% of steps) and ``train_seconds``; and the runs' times.
    """
    return run_pieces("dp_steps", run_dp_steps_piece, config, dp_steps_pieces(config),
                      progress)


def dp_steps_pieces(config: DpStepsConfig) -> list[tuple[str, int]]:
    """The independent pieces of :func:`run_dp_steps`, in its order: (task id, seed)."""
    return [(task.id, seed) for task in config.tasks for seed in config.budget.seeds]


def run_dp_steps_piece(config: DpStepsConfig, piece: tuple[str, int], rec: Recorder) -> None:
    """One task and seed of :func:`run_dp_steps`."""
    (task_id, seed), budget, progress = piece, config.budget, rec.progress
    task = next(t for t in config.tasks if t.id == task_id)
    steps = config.factor * budget.benchmark.steps
    demos = rec.shared(("demonstrations", task_id),
                       lambda: task.load_demonstrations(budget, progress))
    t0 = time.perf_counter()
    model, losses = train_diffusion_policy_for(task.id, demos, budget, seed, steps, progress)
    rec.keep(model, task.id, "Diffusion Policy", f"{steps} steps", seed)
    metrics = evaluate_method(model, task, task.episodes(budget), seed)
    metrics["final_loss"] = float(np.mean(losses[-max(1, steps // 20):]))
    metrics["train_seconds"] = time.perf_counter() - t0
    rec.add(task.id, "Diffusion Policy", f"{steps} steps", seed, metrics,
            skip=("eval_seconds",))
    rec.run(task=task.id, seed=seed, train_seconds=metrics["train_seconds"],
            eval_seconds=metrics["eval_seconds"])
    metric = get_task(task.id).metric
    rec.say(f"{task.id:>10} Diffusion Policy, {steps} steps, seed {seed}: {metric} "
            f"{metrics[metric]:8.2f}  final loss {metrics['final_loss']:.4f}")


def dp_steps_table(benchmark_df: pd.DataFrame, dp_steps_df: pd.DataFrame) -> pd.DataFrame:
    """Diffusion Policy's success rate (mean ± std over seeds) at Table 1's steps and at
    ``DP_STEPS_FACTOR`` times as many, the longer run's final loss, and the paper's."""
    out = {}
    for task_id in [t for t in DP_STEPS_TASKS if t in set(dp_steps_df.task)]:
        short = benchmark_df[(benchmark_df.task == task_id)
                             & (benchmark_df.method == "Diffusion Policy")
                             & (benchmark_df.metric == "success_rate")].value
        longer = dp_steps_df[dp_steps_df.task == task_id]
        variant = longer.variant.iloc[0]
        out[task_id] = {
            "Table 1's steps": mean_std(short) if len(short) else "not run",
            variant: mean_std(longer[longer.metric == "success_rate"].value),
            f"final loss at {variant}": round(
                float(longer[longer.metric == "final_loss"].value.mean()), 4),
            "paper": format_mean_std(*paper_numbers.TABLE1[("Diffusion Policy", task_id)]),
        }
    return pd.DataFrame(out).T


# ---------------------------------------------- Implicit BC, searched harder or less

# Implicit BC acts by a search over the action box (baselines.ibc.dfo_argmin). The book
# budget uses 512 samples per state, the authors' port 1,000, the original 16,384. If the
# search, not the energy, limited Table 1's FETCHPICK cell, more samples would help.
IBC_SEARCH_TASK = "fetch_pick"
IBC_SEARCH_FACTORS: tuple[float, ...] = (0.25, 1.0, 4.0)
IBC_PROBE_PAIRS = 2000  # demonstration pairs on which search_missed is measured


def ibc_search_samples(budget: Budget) -> list[int]:
    """The search sizes tried: :data:`IBC_SEARCH_FACTORS` times the budget's own."""
    return [max(1, round(f * budget.benchmark.ibc_samples)) for f in IBC_SEARCH_FACTORS]


@dataclass(frozen=True)
class IbcSearchConfig(ExperimentConfig):
    """Everything that determines the numbers of the ``ibc_search`` experiment: Table 1's
    Implicit BC on one task, evaluated with each search size of ``samples``."""

    task: TaskEntry = TASKS[IBC_SEARCH_TASK]
    samples: tuple[int, ...] = ()
    probe_pairs: int = IBC_PROBE_PAIRS
    fetch_data_seed: int = FETCH_DATA_SEED
    protocol: int = 2

    @classmethod
    def from_budget(cls, budget: Budget) -> "IbcSearchConfig":
        return cls(budget, samples=tuple(ibc_search_samples(budget)))


@torch.no_grad()
def search_missed(model: ImplicitBC, demos: Demonstrations, n_samples: int, n_pairs: int,
                  seed: int) -> float:
    """The share (%) of demonstration pairs ``(s, a)`` where the search's action ``â`` has
    a higher energy than the expert's, ``E(s, â) > E(s, a)``: states where a better search
    would find a lower energy. Elsewhere the search did its job and any error is the
    energy's: it prefers another action to the expert's.

    ``n_pairs`` pairs drawn with ``seed``; the search uses its own generator, so that the
    model's evaluation generator is left as it was.
    """
    states, actions, _, _ = normalized_pairs(demos)
    g = device.generator(seed, states.device)
    idx = torch.randperm(len(states), generator=g, device=states.device)[:n_pairs]
    s, a = states[idx], actions[idx]
    with flush_denormals():
        a_hat = dfo_argmin(model.energy, s, model.low, model.high, n_samples, model.n_rounds,
                           model.sigma, g)
        missed = model.energy(s, a_hat) > model.energy(s, a)
    return 100.0 * missed.float().mean().item()


def run_ibc_search(config: IbcSearchConfig, progress: bool = True
                   ) -> tuple[pd.DataFrame, list[dict]]:
    """Implicit BC trained as in Table 1 on :data:`IBC_SEARCH_TASK`, one model per seed,
    each evaluated with every search size of :func:`ibc_search_samples`.

    Every evaluation restarts the search's random generator from the seed, as Table 1's
    evaluation does, so the row with the budget's own search size repeats Table 1's cell.

    Returns:
        Rows with variant ``"<n> samples"`` (the task's metric, episodes per second and
        :func:`search_missed` on :data:`IBC_PROBE_PAIRS` demonstration pairs) and
        ``"training"`` (``train_seconds``); and the runs' times.
    """
    return run_pieces("ibc_search", run_ibc_search_piece, config, seed_pieces(config),
                      progress)


def run_ibc_search_piece(config: IbcSearchConfig, seed: int, rec: Recorder) -> None:
    """One seed of :func:`run_ibc_search`: its model, evaluated with every search size."""
    budget, task, progress = config.budget, config.task, rec.progress
    metric = get_task(task.id).metric
    demos = rec.shared("demonstrations", lambda: task.load_demonstrations(budget, progress))
    t0 = time.perf_counter()
    model = METHODS["Implicit BC"].train(task, demos, budget, seed, progress)
    train_seconds = time.perf_counter() - t0
    rec.keep(model, task.id, "Implicit BC", "", seed)
    rec.add(task.id, "Implicit BC", "training", seed, {"train_seconds": train_seconds})
    eval_seconds = 0.0
    for n_samples in config.samples:
        model.n_samples = n_samples
        model.generator.manual_seed(seed)
        metrics = evaluate_method(model, task, task.episodes(budget), seed)
        eval_seconds += metrics["eval_seconds"]
        metrics["search_missed"] = search_missed(model, demos, n_samples,
                                                 config.probe_pairs, seed)
        rec.add(task.id, "Implicit BC", f"{n_samples} samples", seed,
                {m: metrics[m] for m in (metric, "episodes_per_second", "search_missed")})
        rec.say(f"{task.id:>10} Implicit BC seed {seed}, {n_samples:5d} search samples: "
                f"{metric} {metrics[metric]:6.2f}, search missed "
                f"{metrics['search_missed']:5.1f}% of demonstration states")
    rec.run(task=task.id, seed=seed, train_seconds=train_seconds, eval_seconds=eval_seconds)


def ibc_search_table(ibc_search_df: pd.DataFrame) -> pd.DataFrame:
    """Per search size: the success rate (mean ± std over seeds), each seed's, episodes
    per second and each seed's :func:`search_missed`, beside the paper's Implicit BC."""
    def per_seed(sub: pd.DataFrame, metric: str) -> pd.Series:
        return sub[sub.metric == metric].sort_values("seed").value

    out = {}
    evals = ibc_search_df[ibc_search_df.variant != "training"]
    for variant, sub in evals.groupby("variant", sort=False):
        rate = per_seed(sub, "success_rate")
        out[variant] = {
            "success rate (%)": mean_std(rate),
            "per seed": " / ".join(f"{v:.0f}" for v in rate),
            "episodes/s": round(float(per_seed(sub, "episodes_per_second").mean()), 1),
            "search missed (%)": " / ".join(
                f"{v:.0f}" for v in per_seed(sub, "search_missed")),
        }
    table = pd.DataFrame(out).T
    task_id = ibc_search_df.task.iloc[0]
    table.index.name = "search samples per state"
    table["paper (1,000 samples)"] = format_mean_std(*paper_numbers.TABLE1[("Implicit BC", task_id)])
    return table
