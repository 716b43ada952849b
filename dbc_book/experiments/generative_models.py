"""Which generative model guides the policy best? (paper Table 2; book chapter "Which
generative model?").

On our scripted expert's MAZE demonstrations, with the MAZE policy (256 × 3) and the
budget's steps, seeds and evaluation episodes: BC, and each generative model of
:data:`dbc_lite.guides.GUIDES` as the guide, with and without L_BC. Per seed, each model is
fit once and frozen, and both of that seed's policies train on it, stacked by
:func:`dbc_lite.stacked_training.train_policies_batched` (the GAN, whose discriminator trains online
against one policy, one by one). The DDPM of a seed is the one Table 3 and Section 5.6.2
use too (:func:`dbc_book.experiments.maze.maze_ddpm`).

``generative_models_authors_protocol`` runs the same table on the authors' ``maze.pt``
under the authors' MAZE protocol (:class:`GenerativeModelsAuthorsConfig`): only the data
and the evaluation change, to those of Table 1's MAZE cell.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import ClassVar

import numpy as np
import pandas as pd

from dbc_book.budget import Budget
from dbc_lite.core.demonstrations import Demonstrations, normalized_pairs
from dbc_book.experiments.maze import (MAZE_DATA_SEED, STACKED_BC, PointMassConfig,
                                       maze_ddpm, ours_shared, record_maze_eval,
                                       stacked_bc_pieces, train_bc_stacked)
from dbc_book.experiments.base import Recorder, StudySeeds, run_pieces
from dbc_book.experiments.paired_studies import PROTOCOL, _demonstrations
from dbc_lite.guides import GUIDES as GUIDE_TYPES, expert_preference
from dbc_book.paper_numbers import TABLE2
from dbc_lite.stacked_training import Member, train_policies_batched
from dbc_lite.core.policy import Policy, train_policy
from dbc_book.registry import MAZE, TaskEntry, evaluate_method
from dbc_book.stats import Claim, claims_table, format_mean_std, seed_stats, seed_values

# λ of each guide "with BC" (Table 2). DM: 5, the paper's best (Table 3). The other
# guides' losses live on other scales (an energy difference, a reconstruction error, a
# BCE), so their λ was set once, before any success rate was measured, by one rule: the
# gradient of λ·guide on near-expert actions (a + N(0, 0.1²), normalized units) should be
# about as large as DM's at λ = 5. Measured in a pilot (50 demonstration episodes, 600
# fitting steps per model, seed 1; the GAN's discriminator trained online for 600 steps
# against such actions), the rule gave λ ≈ 0.034 (EBM), 3.0 (VAE), 17 (GAN), rounded to
# one significant figure below. "Without BC" trains on λ·guide alone with Adam, which is
# nearly scale-free, so the same λ is used there.
GUIDE_LAMBDA = {"EBM": 0.03, "VAE": 3.0, "GAN": 20.0, "DM": MAZE.lam}
GUIDES = tuple(GUIDE_TYPES)  # EBM, VAE, GAN, DM: the order of Table 2


@dataclass(frozen=True)
class GenerativeModelsConfig(StudySeeds, PointMassConfig):
    """Everything that determines the numbers of Table 2: what runs, and what is hashed
    and stored. The models other than DM are built from ``guide_sizes`` and fit for the
    budget's ``dm_steps`` at ``dm_lr``, as the DDPM is."""

    guides: tuple[str, ...] = GUIDES
    lam: dict = field(default_factory=lambda: dict(GUIDE_LAMBDA))
    guide_sizes: dict = field(default_factory=lambda: {
        "EBM": {"width": 128, "depth": 3, "n_negatives": 64},
        "VAE": {"latent_dim": 4, "width": 128, "depth": 2, "beta": 1.0},
        "GAN": {"width": 128, "depth": 2, "lr": 2e-4}})
    separation_pairs: int = 2000
    negatives: tuple[str, ...] = ("shuffled", "perturbed")
    data_seed: int = MAZE_DATA_SEED
    trainer: str = "train_policies_batched where guides allow, else train_policy"

    def demonstrations(self, rec: Recorder) -> Demonstrations:
        """What the guides and the policies train on: our expert's MAZE demonstrations."""
        return ours_shared(self, rec)

    def record_eval(self, rec: Recorder, method: str, variant: str, seed: int,
                    policy: Policy, train_seconds: float) -> None:
        """Evaluate a policy under our MAZE rules and record it (:func:`record_maze_eval`)."""
        record_maze_eval(rec, method, variant, seed, policy, self.budget, train_seconds)


@dataclass(frozen=True)
class GenerativeModelsAuthorsConfig(GenerativeModelsConfig):
    """Table 2 on the authors' ``maze.pt`` under the authors' MAZE protocol: the guides,
    their λ and sizes, the policies and their training of :class:`GenerativeModelsConfig`;
    the demonstrations and the evaluation of Table 1's MAZE cell (``task``)."""

    MAZE_RULES: ClassVar[str | None] = None  # the task entry's rules: the authors'
    # Its smoke reference checks what it adds to generative_models, the data and the
    # evaluation, on BC and DM alone (in seconds, where every guide took 40): the other
    # guides' code is generative_models', whose own reference checks it.
    SMOKE_GUIDES: ClassVar[tuple[str, ...]] = ("DM",)

    task: TaskEntry = MAZE.under(PROTOCOL)
    data_seed: int | None = None  # maze.pt is read, not collected

    @classmethod
    def from_budget(cls, budget: Budget):
        config = super().from_budget(budget)
        return (dataclasses.replace(config, guides=cls.SMOKE_GUIDES)
                if budget.name == "smoke" else config)

    def demonstrations(self, rec: Recorder) -> Demonstrations:
        return rec.shared("demonstrations", lambda: _demonstrations(
            self.task, self.budget, rec.progress))

    def record_eval(self, rec: Recorder, method: str, variant: str, seed: int,
                    policy: Policy, train_seconds: float) -> None:
        """Evaluate a policy as Table 1's MAZE cell does and record the rows that
        :func:`record_maze_eval` records."""
        rec.keep(policy, self.task.id, method, variant, seed)
        metrics = evaluate_method(policy, self.task, self.task.episodes(self.budget), seed)
        rec.add(self.task.id, method, variant, seed, {
            "success_rate": metrics["success_rate"],
            "mean_episode_length": metrics["mean_episode_length"],
            "train_seconds": train_seconds})
        rec.run(method=method, variant=variant, seed=seed, train_seconds=train_seconds,
                eval_seconds=metrics["eval_seconds"])
        rec.say(f"{method:>4} {variant:<18} seed {seed}: success "
                f"{metrics['success_rate']:5.1f}%  train {train_seconds:6.1f}s")


def fit_maze_guide(name: str, demos: Demonstrations, budget: Budget, seed: int,
                   progress: bool = False, config: GenerativeModelsConfig | None = None):
    """A fitted guide of Table 2 by name (``EBM``, ``VAE``, ``GAN``, ``DM``) for ``seed``.

    EBM and VAE train for ``budget.dm_steps`` at ``budget.dm_lr``, as the DDPM does; the
    GAN's discriminator is only initialized (it trains online, with its policy).
    """
    if name == "DM":
        return maze_ddpm(demos, budget, seed, progress)
    config = config or GenerativeModelsConfig(budget)
    states, actions, _, _ = normalized_pairs(demos)
    guide = GUIDE_TYPES[name](states.shape[1], actions.shape[1], **config.guide_sizes[name])
    guide.fit(states, actions, budget.dm_steps, budget.dm_lr, budget.batch_size, seed,
              progress)
    return guide


def _train_with_guide(name: str, lam: float, demos: Demonstrations,
                      config: GenerativeModelsConfig, seed: int, progress: bool):
    """Both policies of a guide and seed, "with BC" and "without BC": their policies and
    seconds, the guide that scores the expert's pairs afterwards, and the seconds of the
    guide's fit."""
    budget = config.budget
    train = dict(batch_size=budget.batch_size, progress=progress,
                 width=config.policy.width, depth=config.policy.depth)
    variants = (True, False)
    t0 = time.perf_counter()
    guide = fit_maze_guide(name, demos, budget, seed, progress, config)
    fit_seconds = time.perf_counter() - t0
    if not hasattr(guide, "observe"):
        t0 = time.perf_counter()
        pols, _ = train_policies_batched(
            demos, budget.policy_steps, budget.policy_lr,
            [Member(seed, lam, bc) for bc in variants], guide=guide, **train)
        sec = (time.perf_counter() - t0) / len(pols)
        return [(p, sec) for p in pols], guide, fit_seconds
    trained, scorer = [], None
    for bc in variants:  # a guide that learns online serves one policy: a fresh one each
        t0 = time.perf_counter()
        guide = fit_maze_guide(name, demos, budget, seed, progress, config)
        pol, _ = train_policy(demos, budget.policy_steps, budget.policy_lr, guide=guide,
                              lam=lam, bc=bc, seed=seed, **train)
        trained.append((pol, time.perf_counter() - t0))
        scorer = guide if bc else scorer  # the discriminator trained against π with BC
    return trained, scorer, fit_seconds


def run_generative_models(config: GenerativeModelsConfig, progress: bool = True
                          ) -> tuple[pd.DataFrame, list[dict]]:
    """Table 2: BC, and each generative model as the guide with and without BC, on MAZE.

    Per seed and guide: fit the model once, train "with BC" (``L_BC + λ·guide``) and
    "without BC" (``λ·guide`` alone) from the same seed, evaluate both on the same
    episodes, and measure how well the model separates expert pairs from shuffled and
    from perturbed pairs (:func:`expert_preference`; for the GAN, its discriminator at
    the end of the "with BC" training).
    """
    return run_pieces("generative_models", run_generative_models_piece, config,
                      stacked_bc_pieces(config), progress)


def run_generative_models_authors(config: GenerativeModelsAuthorsConfig,
                                  progress: bool = True) -> tuple[pd.DataFrame, list[dict]]:
    """Table 2 on ``maze.pt`` under the authors' MAZE protocol: the pieces of
    :func:`run_generative_models`."""
    return run_pieces("generative_models_authors_protocol", run_generative_models_piece,
                      config, stacked_bc_pieces(config), progress)


def run_generative_models_piece(config: GenerativeModelsConfig, piece: str | int,
                                rec: Recorder) -> None:
    """One piece of :func:`run_generative_models`: BC of every seed (stacked), or one
    seed's guides."""
    if piece == STACKED_BC:  # as record_stacked_bc, on the configuration's data
        stacked = train_bc_stacked(config.demonstrations(rec), config.budget, config.policy,
                                   rec.progress)
        for seed, (pol, sec) in stacked.items():
            config.record_eval(rec, "BC", "BC alone", seed, pol, sec)
        return
    budget, progress, demos, seed = (config.budget, rec.progress, config.demonstrations(rec),
                                     piece)
    states, actions, _, _ = normalized_pairs(demos)
    for name in config.guides:
        lam = config.lam[name]
        trained, scorer, fit_seconds = _train_with_guide(name, lam, demos, config, seed,
                                                         progress)
        for variant, (pol, sec) in zip((f"with BC (λ={lam:g})", f"without BC (λ={lam:g})"),
                                       trained):
            config.record_eval(rec, name, variant, seed, pol, sec)
        for negatives in config.negatives:
            pref = expert_preference(scorer, states, actions, negatives,
                                     min(config.separation_pairs, len(states)), seed)
            rec.add("maze", name, f"expert vs {negatives}", seed,
                    {"expert_preference": pref})
        rec.run(method=name, seed=seed, fit_seconds=fit_seconds)


# ------------------------------------------------------------------------ reporting
# Tables and the paper's orderings, computed from measured results (no number is typed
# in here except the paper's, which come from dbc_book.paper_numbers).


def _with_bc(variant: str) -> str:
    return "without BC" if variant.startswith("without BC") else "with BC"


def table2(df: pd.DataFrame) -> pd.DataFrame:
    """Table 2 with ours beside the paper's: one row per (guide, with/without BC)."""

    stats = seed_stats(df.assign(bc=df.variant.map(_with_bc)), "success_rate",
                       ["method", "bc"])
    stats["λ"] = stats.method.map(GUIDE_LAMBDA)
    stats["paper_mean"] = [TABLE2.get((m, b), (np.nan, np.nan))[0]
                           for m, b in zip(stats.method, stats.bc)]
    stats["paper_std"] = [TABLE2.get((m, b), (np.nan, np.nan))[1]
                          for m, b in zip(stats.method, stats.bc)]
    stats["ours (mean ± std)"] = [format_mean_std(m, s) for m, s in zip(stats["mean"], stats["std"])]
    stats["paper (Table 2)"] = [format_mean_std(m, s) for m, s in zip(stats.paper_mean, stats.paper_std)]
    return stats.rename(columns={"method": "guide", "bc": "L_BC"})


def table2_claims(df: pd.DataFrame) -> pd.DataFrame:
    """The orderings of Table 2 (success rate, %), each decided by the book's verdict rule
    (:func:`dbc_book.stats.decide`): every guide with BC > without BC; each guide with BC
    against BC alone, as the paper's means have it; and "DM is the best guide", with and
    without BC, as one ordering per other guide (DM > that guide)."""
    rows = df.assign(bc=df.variant.map(_with_bc))

    def ours(guide, kind):
        return seed_values(rows, method=guide, bc=kind)

    def theirs(guide, kind):
        return TABLE2[(guide, kind)][0]

    claims = [Claim(f"{g}: with BC > without BC",
                    f"{theirs(g, 'with BC'):.2f} vs {theirs(g, 'without BC'):.2f}",
                    ours(g, "with BC"), ours(g, "without BC")) for g in GUIDES]
    alone = ("BC", "with BC")
    for g in GUIDES:
        pa, pb = theirs(g, "with BC"), theirs(*alone)
        if pa > pb:
            claims.append(Claim(f"{g} with BC > BC alone", f"{pa:.2f} vs {pb:.2f}",
                                ours(g, "with BC"), ours(*alone)))
        else:
            claims.append(Claim(f"BC alone > {g} with BC", f"{pb:.2f} vs {pa:.2f}",
                                ours(*alone), ours(g, "with BC")))
    for kind in ("with BC", "without BC"):
        claims += [Claim(f"DM {kind} > {g} {kind} (DM is the best guide)",
                         f"{theirs('DM', kind):.2f} vs {theirs(g, kind):.2f}",
                         ours("DM", kind), ours(g, kind)) for g in GUIDES if g != "DM"]
    return claims_table(claims)


def preference_table(df: pd.DataFrame) -> pd.DataFrame:
    """Per guide: how often it prefers the expert's action (mean ± std over seeds)."""
    sub = df[df.metric == "expert_preference"]
    stats = sub.groupby(["method", "variant"], sort=False)["value"].agg(["mean", "std"])
    text = stats.apply(lambda r: format_mean_std(r["mean"], r["std"], 3), axis=1).unstack("variant")
    text = text.reindex(index=[g for g in GUIDES if g in text.index])
    text.index.name = "guide"
    text.columns.name = (f"share of states preferring the expert's action "
                         f"({sub.seed.nunique()} seeds)")
    return text
