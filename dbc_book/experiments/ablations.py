"""The ablations of DBC on MAZE (book chapter "Ablations"): the weight λ of the guide's
loss (paper Table 3), and the normalization of the diffusion loss by the expert's
(Section 5.6.2).

Both use our scripted expert's MAZE demonstrations, the MAZE policy (256 × 3), the
budget's steps and evaluation episodes, 5 seeds at the book and paper budgets
(:class:`dbc_book.experiments.base.StudySeeds`), and per seed the one frozen DDPM that
Table 2's DM rows use too (:func:`dbc_book.experiments.maze.maze_ddpm`). The λ grid of a
seed, and BC across seeds, are trained together by
:func:`dbc_lite.stacked_training.train_policies_batched`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import pandas as pd

from dbc_book.experiments.maze import (MAZE_DATA_SEED, STACKED_BC, PointMassConfig,
                                       maze_ddpm, ours_shared, record_maze_eval,
                                       record_stacked_bc, stacked_bc_pieces)
from dbc_book.experiments.base import Recorder, run_pieces, seed_pieces, StudySeeds
from dbc_lite.guides import DiffusionGuide
from dbc_book.paper_numbers import TABLE1, TABLE3, UNNORMALIZED_MAZE
from dbc_lite.stacked_training import Member, train_policies_batched
from dbc_lite.core.policy import train_policy
from dbc_book.registry import MAZE
from dbc_book.stats import (MISSING, Claim, claims_table, format_mean_std, seed_stats,
                             seed_values)

LAMBDAS = (1.0, 2.0, 5.0, 10.0, 20.0)  # Table 3
# Section 5.6.2: the guide's loss, normalized (Eq. 5) or the agent's diffusion loss alone
NORMALIZATION_LOSSES = ("L_DM (Eq. 5)", "L_agent alone")


@dataclass(frozen=True)
class LambdaConfig(StudySeeds, PointMassConfig):
    """Everything that determines the numbers of Table 3: what runs, and what is hashed
    and stored. λ = 0 is BC."""

    lambdas: tuple[float, ...] = LAMBDAS
    data_seed: int = MAZE_DATA_SEED
    trainer: str = "train_policies_batched"


@dataclass(frozen=True)
class NormalizationConfig(StudySeeds, PointMassConfig):
    """Everything that determines the numbers of Section 5.6.2: L_DM (Eq. 5) against
    L_agent alone, at the paper's best λ (Table 3)."""

    lam: float = MAZE.lam
    losses: tuple[str, ...] = NORMALIZATION_LOSSES
    data_seed: int = MAZE_DATA_SEED
    trainer: str = "train_policy"


def run_lambda(config: LambdaConfig, progress: bool = True) -> tuple[pd.DataFrame, list[dict]]:
    """Table 3: DBC with λ ∈ {1, 2, 5, 10, 20} and BC (λ = 0) on MAZE.

    Per seed, one DDPM is fit and frozen; the five DBC policies are trained on it together
    (stacked, same seed: same initialization, minibatches and noise); BC for all seeds is
    trained together too.
    """
    return run_pieces("lambda", run_lambda_piece, config, stacked_bc_pieces(config),
                      progress)


def run_lambda_piece(config: LambdaConfig, piece: str | int, rec: Recorder) -> None:
    """One piece of :func:`run_lambda`: BC of every seed (stacked), or one seed's λ grid."""
    if piece == STACKED_BC:
        return record_stacked_bc(config, rec, "λ=0")
    budget, progress, demos, seed = config.budget, rec.progress, ours_shared(config, rec), piece
    t0 = time.perf_counter()
    guide = maze_ddpm(demos, budget, seed, progress)
    rec.run(method="DM", seed=seed, fit_seconds=time.perf_counter() - t0)
    t0 = time.perf_counter()
    pols, _ = train_policies_batched(
        demos, budget.policy_steps, budget.policy_lr,
        [Member(seed, lam) for lam in config.lambdas], guide=guide,
        batch_size=budget.batch_size, progress=progress, width=config.policy.width,
        depth=config.policy.depth)
    sec = (time.perf_counter() - t0) / len(pols)
    for lam, pol in zip(config.lambdas, pols):
        record_maze_eval(rec, "DBC", f"λ={lam:g}", seed, pol, budget, sec)


def run_normalization(config: NormalizationConfig, progress: bool = True
                      ) -> tuple[pd.DataFrame, list[dict]]:
    """Section 5.6.2: DBC with L_DM (Eq. 5) against DBC with L_agent alone, λ = 5, MAZE.

    Per seed, both losses use the same frozen DDPM, the same initialization and the same
    minibatches and noise (one-by-one :func:`train_policy`: the two losses are two guides).
    """
    return run_pieces("normalization", run_normalization_piece, config, seed_pieces(config),
                      progress)


def run_normalization_piece(config: NormalizationConfig, seed: int, rec: Recorder) -> None:
    """One seed of :func:`run_normalization`."""
    budget, progress, demos = config.budget, rec.progress, ours_shared(config, rec)
    normalized = maze_ddpm(demos, budget, seed, progress)
    unnormalized = DiffusionGuide(normalized.dim - demos.actions.shape[1],
                                  demos.actions.shape[1], normalized.width,
                                  normalized.depth, normalized=False)
    unnormalized.ddpm = normalized.ddpm  # same frozen model, only the loss differs
    for (method, guide), loss in zip((("DBC", normalized),
                                      ("DBC, unnormalized", unnormalized)), config.losses):
        t0 = time.perf_counter()
        pol, history = train_policy(
            demos, budget.policy_steps, budget.policy_lr, guide=guide, lam=config.lam,
            batch_size=budget.batch_size, seed=seed, progress=progress,
            width=config.policy.width, depth=config.policy.depth)
        variant = f"{loss}, λ={config.lam:g}"
        record_maze_eval(rec, method, variant, seed, pol, budget, time.perf_counter() - t0)
        tail = max(1, len(history["bc_loss"]) // 20)
        rec.add("maze", method, variant, seed,
                {"final_bc_loss": float(np.mean(history["bc_loss"][-tail:]))})


def table(df: pd.DataFrame, metric: str = "success_rate", digits: int = 1) -> pd.DataFrame:
    """``mean ± std`` over seeds and the number of seeds, per (method, variant)."""
    out = seed_stats(df, metric, ["method", "variant"])
    out[f"{metric} (mean ± std)"] = [
        format_mean_std(m, s, digits) for m, s in zip(out["mean"], out["std"])]
    return out


# The paper's success rate per λ: Table 3, and BC (λ = 0) from Table 1.
PAPER_ROWS = {0.0: TABLE1[("BC", "maze")], **{float(k): v for k, v in TABLE3.items()}}


def lambda_table(df: pd.DataFrame) -> pd.DataFrame:
    """Table 3 with ours beside the paper's, one row per λ (λ = 0 is BC, Table 1)."""

    sub = df[df.metric == "success_rate"].copy()
    sub["lam"] = sub.variant.str.replace("λ=", "", regex=False).astype(float)
    stats = sub.groupby("lam")["value"].agg(mean="mean", std="std", seeds="count").reset_index()
    stats["paper_mean"] = [PAPER_ROWS.get(lam, (np.nan, np.nan))[0] for lam in stats.lam]
    stats["paper_std"] = [PAPER_ROWS.get(lam, (np.nan, np.nan))[1] for lam in stats.lam]
    stats["ours (mean ± std)"] = [format_mean_std(m, s) for m, s in zip(stats["mean"], stats["std"])]
    stats["paper"] = [format_mean_std(m, s) if lam in PAPER_ROWS else MISSING
                      for lam, m, s in zip(stats.lam, stats.paper_mean, stats.paper_std)]
    return stats.rename(columns={"lam": "λ"})


def lambda_claims(df: pd.DataFrame) -> pd.DataFrame:
    """The orderings of Table 3 (and Table 1's BC at λ = 0), each decided by the book's
    verdict rule (:func:`dbc_book.stats.decide`): DBC at every λ > BC, and "λ = 5 is
    the best λ" as one ordering per other λ (λ = 5 > λ), since a best value is only
    decided once it beats every other one."""
    sub = df[df.metric == "success_rate"].copy()
    sub["lam"] = sub.variant.str.replace("λ=", "", regex=False).astype(float)
    lams = sorted(lam for lam in set(sub.lam) if lam > 0)
    at = {lam: seed_values(sub, lam=lam) for lam in [0.0, *lams]}

    def theirs(a, b):  # the paper's two numbers, or a dash where it has no such λ
        if a not in PAPER_ROWS or b not in PAPER_ROWS:
            return "—"
        return f"{PAPER_ROWS[a][0]:.2f} vs {PAPER_ROWS[b][0]:.2f}"

    claims = [Claim(f"DBC (λ={lam:g}) > BC", theirs(lam, 0.0), at[lam], at[0.0])
              for lam in lams]
    if 5.0 in at:
        claims += [Claim(f"λ=5 > λ={lam:g} (λ=5 is the best λ)", theirs(5.0, lam), at[5.0],
                         at[lam]) for lam in lams if lam != 5.0]
    return claims_table(claims)


def normalization_table(df: pd.DataFrame) -> pd.DataFrame:
    """Section 5.6.2 with ours beside the paper's: success rate and the final L_BC."""

    succ = table(df)
    bc = table(df, "final_bc_loss", 4)
    out = succ[["method", "variant", "mean", "std", "seeds", "success_rate (mean ± std)"]].rename(
        columns={"success_rate (mean ± std)": "success rate (%, mean ± std)"})  # a reader's header
    out["final L_BC (mean ± std)"] = bc["final_bc_loss (mean ± std)"].to_numpy()
    out["paper"] = [TABLE1[("DBC", "maze")][0] if m == "DBC" else UNNORMALIZED_MAZE
                    for m in out.method]
    return out


def normalization_claims(df: pd.DataFrame) -> pd.DataFrame:
    """Section 5.6.2's ordering, full DBC > unnormalized, decided by the book's verdict
    rule (:func:`dbc_book.stats.decide`)."""
    return claims_table([Claim(
        "DBC with L_DM (Eq. 5) > DBC with L_agent alone",
        f"{TABLE1[('DBC', 'maze')][0]:.2f} vs {UNNORMALIZED_MAZE:.2f}",
        seed_values(df, method="DBC"), seed_values(df, method="DBC, unnormalized"))])
