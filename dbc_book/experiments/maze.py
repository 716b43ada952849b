"""The MAZE experiment: BC and DBC on our and the authors' demonstrations (paper Table 1's
MAZE column; book chapters "Behavioral cloning on MAZE" to "DBC"), and what the other
MAZE experiments share with it: the demonstrations, the frozen diffusion model of a seed,
and the training of a configuration's policies on it.
"""

from __future__ import annotations

import json
import time
from dataclasses import dataclass
from typing import ClassVar

import pandas as pd

from dbc_book import paper_numbers

from dbc_lite import device
from dbc_book.budget import Budget
from dbc_book.seeds import DATA_SEEDS
from dbc_lite.task_settings import NetSize
from dbc_lite.core.demonstrations import Demonstrations
from dbc_lite.data import load_official
from dbc_lite.evaluation import evaluate
from dbc_book.experiments.base import ExperimentConfig, Recorder, run_pieces
from dbc_lite.experts import collect
from dbc_lite.core.guide import DiffusionGuide, fit_guide
from dbc_lite.protocols import LEGACY
from dbc_lite.stacked_training import Member, train_policies_batched
from dbc_lite.core.policy import Policy, train_policy
from dbc_book.registry import MAZE
from dbc_book.stats import Claim, claims_table, format_mean_std, seed_values

MAZE_DATA_SEED = DATA_SEEDS["maze"]
_DDPM_CACHE: dict[str, DiffusionGuide] = {}


@dataclass(frozen=True)
class PolicyRun:
    """One policy of an experiment: its name in the tables, λ, and whether L_BC is in its
    loss (Eq. 6; ``bc=False`` is π_DM of Section 5.4)."""

    method: str
    lam: float
    bc: bool = True


@dataclass(frozen=True)
class PointMassConfig(ExperimentConfig):
    """What the experiments on the point mass (MAZE and Section 5.4) share: MAZE's policy
    (256 x 3) and DDPM (width 128), from the registry's MAZE entry."""

    policy: NetSize = MAZE.policy
    dm: NetSize = MAZE.dm
    protocol: int = 1
    # The MAZE rules its episodes run under (not hashed: a class constant). The chapters'
    # MAZE experiments were run under PointMaze's own rules, "dbc-lite-v1".
    MAZE_RULES: ClassVar[str | None] = LEGACY


@dataclass(frozen=True)
class MazeConfig(PointMassConfig):
    """Everything that determines the numbers of the MAZE experiment: what runs, and what
    is hashed and stored with its results."""

    runs: tuple[PolicyRun, ...] = (PolicyRun("BC", 0.0), PolicyRun("DBC", MAZE.lam),
                                   PolicyRun("DBC", 30.0))
    data_seed: int = MAZE_DATA_SEED
    authors_data: str = "maze.pt"


def maze_demonstrations(budget: Budget, source: str, progress: bool = False,
                        seed: int = MAZE_DATA_SEED) -> Demonstrations:
    """The MAZE demonstrations: ``"ours"`` (scripted expert) or ``"authors"`` (maze.pt)."""
    if source == "ours":
        return collect("maze", budget.demo_episodes, seed=seed, progress=progress)
    if source == "authors":
        return load_official("maze")
    raise ValueError(f"unknown data source {source!r}; use 'ours' or 'authors'")


def maze_guide(demos: Demonstrations, budget: Budget, seed: int, progress: bool = False,
               normalized: bool = True, dm: NetSize = MAZE.dm) -> DiffusionGuide:
    """The MAZE diffusion model at a budget: :func:`dbc_lite.core.guide.fit_guide` with the
    budget's steps, learning rate and batch, and the ε-network's sizes ``dm``."""
    return fit_guide(demos, budget.dm_steps, budget.dm_lr, budget.batch_size, seed, dm.width,
                     dm.depth, normalized, progress)


def train_runs(demos: Demonstrations, config, guide: DiffusionGuide, seed: int,
               progress: bool = False) -> list[tuple[PolicyRun, Policy, float]]:
    """Train each of ``config.runs`` from ``seed`` on one frozen guide (Eq. 6): the same
    initialization and minibatches for all; returns each run, its policy and seconds."""
    budget, out = config.budget, []
    for run in config.runs:
        t0 = time.perf_counter()
        policy, _ = train_policy(
            demos, budget.policy_steps, budget.policy_lr,
            guide=guide if run.lam > 0 else None, lam=run.lam, bc=run.bc,
            batch_size=budget.batch_size, seed=seed, progress=progress,
            width=config.policy.width, depth=config.policy.depth)
        out.append((run, policy, time.perf_counter() - t0))
    return out


MAZE_SOURCES = ("ours", "authors")


def maze_pieces(config: MazeConfig) -> list[tuple[str, int]]:
    """The independent pieces of :func:`run_maze`, in its order: (data source, seed)."""
    return [(source, seed) for source in MAZE_SOURCES for seed in config.budget.seeds]


def run_maze_piece(config: MazeConfig, piece: tuple[str, int], rec: Recorder) -> None:
    """One data source and seed of :func:`run_maze`: its diffusion model, then BC and both
    DBC policies trained on it from the seed, evaluated on the seed's episodes."""
    (source, seed), budget, progress = piece, config.budget, rec.progress
    demos = rec.shared(("demonstrations", source), lambda: maze_demonstrations(
        budget, source, progress, config.data_seed))
    t0 = time.perf_counter()
    guide = maze_guide(demos, budget, seed, progress, dm=config.dm)
    dm_seconds = time.perf_counter() - t0
    rec.keep(guide, "maze", "DM", f"{source} data", seed)
    for run, policy, train_seconds in train_runs(demos, config, guide, seed, progress):
        result = evaluate(policy.act, "maze", budget.eval_episodes, seed=seed)
        variant = f"{source} data" + (f", λ={run.lam:g}" if run.lam else "")
        rec.keep(policy, "maze", run.method, variant, seed)
        rec.add("maze", run.method, variant, seed, {
            "success_rate": result.success_rate,
            "episodes_per_second": result.episodes_per_second,
            "mean_episode_length": float(result.lengths.mean()),
            "train_seconds": train_seconds})
        rec.run(method=run.method, variant=variant, seed=seed, dm_seconds=dm_seconds,
                train_seconds=train_seconds, eval_seconds=result.seconds)
        rec.say(f"{run.method:>4} {variant:<22} seed {seed}: success "
                f"{result.success_rate:5.1f}%  train {train_seconds:6.1f}s  "
                f"eval {result.seconds:5.2f}s")


def run_maze(config: MazeConfig, progress: bool = True) -> tuple[pd.DataFrame, list[dict]]:
    """BC and DBC (λ = 5, 30) on our and the authors' MAZE demonstrations.

    For each data source and seed, one diffusion model is fit and frozen, then BC and
    both DBC policies are trained from the same seed and evaluated on the same episodes
    (:func:`run_maze_piece`).
    """
    return run_pieces("maze", run_maze_piece, config, maze_pieces(config), progress)


def forget_ddpms() -> None:
    """Drop the DDPMs :func:`maze_ddpm` kept, so that the next experiment fits its own (and
    its smoke reference records their training, as a fresh process would)."""
    _DDPM_CACHE.clear()


def maze_ddpm(demos: Demonstrations, budget: Budget, seed: int, progress: bool = False
              ) -> DiffusionGuide:
    """The frozen MAZE DDPM of ``seed`` (:func:`maze_guide`), fit once per process and
    budget and shared by Table 2, Table 3 and Section 5.6.2 (chapters "Which generative
    model?" and "Ablations"); one per device, which it lives on."""
    key = json.dumps([budget.to_dict(), seed, len(demos), float(demos.actions.sum()),
                      str(device.current())])
    if key not in _DDPM_CACHE:
        _DDPM_CACHE[key] = maze_guide(demos, budget, seed, progress)
    return _DDPM_CACHE[key]


# The piece of Table 2 and Table 3 that trains every seed's BC in one stacked call: it
# stays one piece, since one policy trained alone rounds differently from the same policy
# trained stacked with others (dbc_lite.core.policy), and the stored numbers are the stacked ones.
STACKED_BC = "BC, every seed stacked"


def stacked_bc_pieces(config) -> list[str | int]:
    """The pieces of an experiment that trains BC of every seed stacked, then seed by
    seed: :data:`STACKED_BC`, then the seeds."""
    return [STACKED_BC, *config.budget.seeds]


def train_bc_stacked(demos: Demonstrations, budget: Budget, policy: NetSize = MAZE.policy,
                     progress: bool = False) -> dict[int, tuple[Policy, float]]:
    """BC (λ = 0: no guide) for every seed of the budget, stacked; each seed's policy and
    its share of the seconds."""
    t0 = time.perf_counter()
    policies, _ = train_policies_batched(
        demos, budget.policy_steps, budget.policy_lr, [Member(s) for s in budget.seeds],
        batch_size=budget.batch_size, progress=progress, width=policy.width,
        depth=policy.depth)
    seconds = (time.perf_counter() - t0) / len(budget.seeds)  # per policy
    return {seed: (pol, seconds) for seed, pol in zip(budget.seeds, policies)}


def ours_shared(config, rec: Recorder) -> Demonstrations:
    """Our expert's MAZE demonstrations (``config.data_seed``), once per recorder: what
    the pieces of Table 2, Table 3 and Section 5.6.2 train on."""
    return rec.shared("demonstrations", lambda: maze_demonstrations(
        config.budget, "ours", rec.progress, config.data_seed))


def record_stacked_bc(config, rec: Recorder, variant: str) -> None:
    """The piece :data:`STACKED_BC`: BC of every seed, trained stacked on our expert's
    demonstrations, each evaluated and recorded as ``variant``."""
    stacked = train_bc_stacked(ours_shared(config, rec), config.budget, config.policy,
                               rec.progress)
    for seed, (pol, sec) in stacked.items():
        record_maze_eval(rec, "BC", variant, seed, pol, config.budget, sec)


def record_maze_eval(rec: Recorder, method: str, variant: str, seed: int, policy: Policy,
                     budget: Budget, train_seconds: float) -> float:
    """Evaluate a MAZE policy on the budget's episodes and record its success rate, mean
    episode length and training seconds (and keeps the policy when the run keeps its
    models); returns the success rate."""
    rec.keep(policy, "maze", method, variant, seed)
    result = evaluate(policy.act, "maze", budget.eval_episodes, seed=seed)
    rec.add("maze", method, variant, seed, {
        "success_rate": result.success_rate,
        "mean_episode_length": float(result.lengths.mean()),
        "train_seconds": train_seconds})
    rec.run(method=method, variant=variant, seed=seed, train_seconds=train_seconds,
            eval_seconds=result.seconds)
    rec.say(f"{method:>4} {variant:<18} seed {seed}: success {result.success_rate:5.1f}%  "
            f"train {train_seconds:6.1f}s")
    return result.success_rate


def maze_claims(df: pd.DataFrame) -> pd.DataFrame:
    """Table 1's MAZE claim, DBC > BC, on each data source of the experiment (our expert's
    and the authors'), with λ = 5 (the paper's, Table 3) and λ = 30 (the authors'
    configuration files), each decided by the book's verdict rule
    (:func:`dbc_book.stats.decide`)."""
    theirs = f"{paper_numbers.TABLE1[('DBC', 'maze')][0]:.2f} vs {paper_numbers.TABLE1[('BC', 'maze')][0]:.2f}"
    claims = []
    for source, label in (("ours data", "our expert's data"),
                          ("authors data", "the authors' data")):
        bc = seed_values(df, method="BC", variant=source)
        for lam in (5, 30):
            variant = f"{source}, λ={lam}"
            if variant in set(df.variant):
                claims.append(Claim(f"DBC (λ={lam}) > BC, {label}",
                                    theirs if lam == 5 else "—",
                                    seed_values(df, method="DBC", variant=variant), bc))
    return claims_table(claims)


# ------------------------------- π_BC, π_DM and DBC on one guide (Section 5.4, Fig. 4)

THREE_POLICY_RUNS = (
    PolicyRun("BC", 0.0),              # π_BC
    PolicyRun("DM only", 1.0, False),  # π_DM
    PolicyRun("DBC", MAZE.lam),        # λ = 5, the paper's best (Table 3)
)


def three_policies(demos: Demonstrations, config, seed: int, progress: bool = False
                   ) -> tuple[DiffusionGuide, dict[str, Policy], dict[str, float]]:
    """Fit the diffusion model of the joint (s, a), then train π_BC, π_DM and DBC on it.

    All three policies start from the same seed and see the same minibatches; π_DM is
    ``train_policy(bc=False, lam=1)`` (Section 5.4), DBC uses λ = 5.

    Args:
        config: a :class:`~dbc_book.experiments.generalization.GeneralizationConfig` or
            :class:`~dbc_book.experiments.spiral.SpiralConfig`.

    Returns:
        The frozen guide, the policies by method name, and wall seconds per stage.
    """
    t0 = time.perf_counter()
    guide = maze_guide(demos, config.budget, seed, progress, dm=config.dm)
    seconds = {"dm": time.perf_counter() - t0}
    policies = {}
    for run, policy, train_seconds in train_runs(demos, config, guide, seed, progress):
        policies[run.method], seconds[run.method] = policy, train_seconds
    return guide, policies, seconds


# The metrics of stored rows as a table's header says them to a reader.
METRIC_NAMES = {
    "success_rate": "success rate (%)",
    "final_distance": "final distance to the goal (m)",
    "action_error": "action error (distance to the expert's action)",
    "trajectory_distance": "distance to the expert's trajectory (length units)",
    "mean_nearest_point_distance": "mean distance to the nearest action point",
    "fraction_near_points": "share within 0.1 of an action point",
}


def seed_mean_table(df: pd.DataFrame, metric: str, digits: int = 1) -> pd.DataFrame:
    """``mean ± std`` over seeds of one metric, methods as rows and variants as columns,
    under the metric's name for readers (:data:`METRIC_NAMES`)."""
    sub = df[df.metric == metric]
    stats = sub.groupby(["method", "variant"], sort=False)["value"].agg(["mean", "std"])
    text = stats.apply(lambda r: format_mean_std(r["mean"], r["std"], digits), axis=1)
    table = text.unstack("variant")
    table = table.reindex(index=list(dict.fromkeys(sub.method)),
                          columns=list(dict.fromkeys(sub.variant)))
    table.columns.name = f"{METRIC_NAMES.get(metric, metric)}, mean ± std over {sub.seed.nunique()} seeds"
    return table


def seed_means(df: pd.DataFrame, method: str, metric: str, variants) -> pd.Series:
    """Per seed, the mean of ``metric`` of ``method`` over the ``variants``."""
    sub = df[(df.method == method) & (df.metric == metric) & df.variant.isin(variants)]
    return sub.groupby("seed")["value"].mean()
