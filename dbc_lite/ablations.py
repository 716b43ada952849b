"""The design-choice experiments on MAZE: which generative model guides the policy
(paper Table 2, chapter "Which generative model?"), the weight λ (Table 3) and the
normalization of the diffusion loss by the expert's loss (Section 5.6.2), both in the
chapter "Ablations".

All use our scripted expert's MAZE demonstrations
(:func:`dbc_lite.experiments.maze_demonstrations` with ``"ours"``), the MAZE policy
(256 × 3) and budget's steps, seeds and evaluation episodes. Per seed, each generative
model is fit once and frozen, and every configuration of that seed that uses it is
trained on the same frozen model: one DDPM per seed serves the DM rows of Table 2, all λ
of Table 3 and both losses of Section 5.6.2 (within one process the DDPM is fit once and
reused across these experiments; see :func:`maze_ddpm`). Configurations that share a
seed and a guide, and BC across seeds, are trained together by
:func:`dbc_lite.policy.train_policies_batched`.
"""

from __future__ import annotations

import json
import time

import numpy as np
import pandas as pd

from dbc_lite.budget import Budget
from dbc_lite.data import Demonstrations, normalized_pairs
from dbc_lite.evaluate import evaluate
from dbc_lite.experiments import (COLUMNS, MAZE_DATA_SEED, MAZE_DM, MAZE_POLICY, fit_guide,
                                  format_mean_std, maze_demonstrations)
from dbc_lite.guides import (DiffusionGuide, EBMGuide, GANGuide, VAEGuide,
                             expert_preference)
from dbc_lite.paper import TABLE1, TABLE2, TABLE3, UNNORMALIZED_MAZE
from dbc_lite.policy import Member, Policy, train_policies_batched, train_policy

# λ of each guide "with BC" (Table 2). DM: 5, the paper's best (Table 3). The other
# guides' losses live on other scales (an energy difference, a reconstruction error, a
# BCE), so their λ was set once, before any success rate was measured, by one rule: the
# gradient of λ·guide on near-expert actions (a + N(0, 0.1²), normalized units) should be
# about as large as DM's at λ = 5. Measured in a pilot (50 demonstration episodes, 600
# fitting steps per model, seed 1; the GAN's discriminator trained online for 600 steps
# against such actions), the rule gave λ ≈ 0.034 (EBM), 3.0 (VAE), 17 (GAN), rounded to
# one significant figure below. "Without BC" trains on λ·guide alone with Adam, which is
# nearly scale-free, so the same λ is used there.
GUIDE_LAMBDA = {"EBM": 0.03, "VAE": 3.0, "GAN": 20.0, "DM": 5.0}
GUIDES = ("EBM", "VAE", "GAN", "DM")
EBM_CONFIG = {"width": 128, "depth": 3, "n_negatives": 64}
VAE_CONFIG = {"latent_dim": 4, "width": 128, "depth": 2, "beta": 1.0}
GAN_CONFIG = {"width": 128, "depth": 2, "lr": 2e-4}
LAMBDAS = (1.0, 2.0, 5.0, 10.0, 20.0)  # Table 3
NORMALIZATION_LAMBDA = 5.0  # Section 5.6.2 compares at the paper's best λ
SEPARATION_PAIRS = 2000

_DDPM_CACHE: dict[str, DiffusionGuide] = {}


def _common(experiment: str, budget: Budget) -> dict:

    return {
        "experiment": experiment,
        "protocol": 1,
        "budget": budget.to_dict(),
        "data": {"ours": {"episodes": budget.demo_episodes, "seed": MAZE_DATA_SEED}},
        "policy": MAZE_POLICY,
        "dm": MAZE_DM,
        "trainer": "train_policies_batched where guides allow, else train_policy",
    }


def generative_models_config(budget: Budget) -> dict:
    """Everything that determines the numbers of Table 2 (chapter "Which generative model?")."""
    return {**_common("generative_models", budget),
            "guides": list(GUIDES), "lam": GUIDE_LAMBDA,
            "ebm": EBM_CONFIG, "vae": VAE_CONFIG, "gan": GAN_CONFIG,
            "guide_fit": {"steps": budget.dm_steps, "lr": budget.dm_lr},
            "separation": {"pairs": SEPARATION_PAIRS, "negatives": ["shuffled", "perturbed"]}}


def lambda_config(budget: Budget) -> dict:
    """Everything that determines the numbers of Table 3 (chapter "Ablations")."""
    return {**_common("lambda", budget), "lambdas": [0.0, *LAMBDAS]}


def normalization_config(budget: Budget) -> dict:
    """Everything that determines the numbers of Section 5.6.2 (chapter "Ablations")."""
    return {**_common("normalization", budget), "lam": NORMALIZATION_LAMBDA,
            "losses": ["L_DM (Eq. 5)", "L_agent alone"]}


def maze_ddpm(demos: Demonstrations, budget: Budget, seed: int, progress: bool = False
              ) -> DiffusionGuide:
    """The frozen MAZE DDPM of ``seed`` (:func:`dbc_lite.experiments.fit_guide`), fit once
    per process and budget and shared by Table 2, Table 3 and Section 5.6.2."""

    key = json.dumps([budget.to_dict(), seed, len(demos), float(demos.actions.sum())])
    if key not in _DDPM_CACHE:
        _DDPM_CACHE[key] = fit_guide(demos, budget, seed, progress)
    return _DDPM_CACHE[key]


def fit_maze_guide(name: str, demos: Demonstrations, budget: Budget, seed: int,
                   progress: bool = False):
    """A fitted guide of Table 2 by name (``EBM``, ``VAE``, ``GAN``, ``DM``) for ``seed``.

    EBM and VAE train for ``budget.dm_steps`` at ``budget.dm_lr``, as the DDPM does; the
    GAN's discriminator is only initialized (it trains online, with its policy).
    """
    if name == "DM":
        return maze_ddpm(demos, budget, seed, progress)
    states, actions, _, _ = normalized_pairs(demos)
    obs_dim, action_dim = states.shape[1], actions.shape[1]
    guide = {"EBM": lambda: EBMGuide(obs_dim, action_dim, **EBM_CONFIG),
             "VAE": lambda: VAEGuide(obs_dim, action_dim, **VAE_CONFIG),
             "GAN": lambda: GANGuide(obs_dim, action_dim, **GAN_CONFIG)}[name]()
    guide.fit(states, actions, budget.dm_steps, budget.dm_lr, budget.batch_size, seed,
              progress)
    return guide


def _evaluate_rows(experiment: str, method: str, variant: str, seed: int, policy: Policy,
                   budget: Budget, train_seconds: float, rows: list, runs: list,
                   progress: bool) -> float:
    result = evaluate(policy.act, "maze", budget.eval_episodes, seed=seed)
    metrics = {"success_rate": result.success_rate,
               "mean_episode_length": float(result.lengths.mean()),
               "train_seconds": train_seconds}
    rows.extend([experiment, "maze", method, variant, seed, m, v] for m, v in metrics.items())
    runs.append({"method": method, "variant": variant, "seed": seed,
                 "train_seconds": round(train_seconds, 2),
                 "eval_seconds": round(result.seconds, 2)})
    if progress:
        print(f"{method:>4} {variant:<18} seed {seed}: success {result.success_rate:5.1f}%  "
              f"train {train_seconds:6.1f}s", flush=True)
    return result.success_rate


def _train_bc(demos: Demonstrations, budget: Budget, progress: bool) -> dict:
    """BC for every seed, stacked (λ = 0: no guide)."""

    t0 = time.perf_counter()
    policies, _ = train_policies_batched(
        demos, budget.policy_steps, budget.policy_lr, [Member(s) for s in budget.seeds],
        batch_size=budget.batch_size, progress=progress, **MAZE_POLICY)
    seconds = (time.perf_counter() - t0) / len(budget.seeds)  # per policy
    return {seed: (pol, seconds) for seed, pol in zip(budget.seeds, policies)}


def run_generative_models(budget: Budget, progress: bool = True
                          ) -> tuple[pd.DataFrame, list[dict]]:
    """Table 2: BC, and each generative model as the guide with and without BC, on MAZE.

    Per seed and guide: fit the model once, train "with BC" (``L_BC + λ·guide``) and
    "without BC" (``λ·guide`` alone) from the same seed (stacked, except the GAN, whose
    online discriminator is per policy: each GAN policy gets a fresh one), evaluate both
    on the same episodes, and measure how well the model separates expert pairs from
    shuffled and from perturbed pairs (:func:`expert_preference`; for the GAN, its
    discriminator at the end of the "with BC" training).
    """

    demos = maze_demonstrations(budget, "ours", progress)
    states, actions, _, _ = normalized_pairs(demos)
    rows: list = []
    runs: list[dict] = []
    for seed, (pol, sec) in _train_bc(demos, budget, progress).items():
        _evaluate_rows("generative_models", "BC", "BC alone", seed, pol, budget, sec, rows,
                       runs, progress)
    train = dict(batch_size=budget.batch_size, progress=progress, **MAZE_POLICY)
    for seed in budget.seeds:
        for name in GUIDES:
            lam = GUIDE_LAMBDA[name]
            variants = [(f"with BC (λ={lam:g})", True), (f"without BC (λ={lam:g})", False)]
            t0 = time.perf_counter()
            guide = fit_maze_guide(name, demos, budget, seed, progress)
            fit_seconds = time.perf_counter() - t0
            trained = []
            if name == "GAN":
                for _, bc in variants:
                    t0 = time.perf_counter()
                    guide = fit_maze_guide(name, demos, budget, seed, progress)
                    pol, _ = train_policy(demos, budget.policy_steps, budget.policy_lr,
                                          guide=guide, lam=lam, bc=bc, seed=seed, **train)
                    trained.append((pol, time.perf_counter() - t0))
                    if bc:
                        scorer = guide  # the discriminator trained against π with BC
            else:
                t0 = time.perf_counter()
                pols, _ = train_policies_batched(
                    demos, budget.policy_steps, budget.policy_lr,
                    [Member(seed, lam, bc) for _, bc in variants], guide=guide, **train)
                sec = (time.perf_counter() - t0) / len(pols)
                trained = [(p, sec) for p in pols]
                scorer = guide
            for (variant, _), (pol, sec) in zip(variants, trained):
                _evaluate_rows("generative_models", name, variant, seed, pol, budget, sec,
                               rows, runs, progress)
            for negatives in ("shuffled", "perturbed"):
                pref = expert_preference(scorer, states, actions, negatives,
                                     min(SEPARATION_PAIRS, len(states)), seed)
                rows.append(["generative_models", "maze", name, f"expert vs {negatives}",
                             seed, "expert_preference", pref])
            runs.append({"method": name, "seed": seed, "fit_seconds": round(fit_seconds, 2)})
    return pd.DataFrame(rows, columns=COLUMNS), runs


def run_lambda(budget: Budget, progress: bool = True) -> tuple[pd.DataFrame, list[dict]]:
    """Table 3: DBC with λ ∈ {1, 2, 5, 10, 20} and BC (λ = 0) on MAZE.

    Per seed, one DDPM is fit and frozen; the five DBC policies are trained on it together
    (stacked, same seed: same initialization, minibatches and noise); BC for all seeds is
    trained together too.
    """

    demos = maze_demonstrations(budget, "ours", progress)
    rows: list = []
    runs: list[dict] = []
    for seed, (pol, sec) in _train_bc(demos, budget, progress).items():
        _evaluate_rows("lambda", "BC", "λ=0", seed, pol, budget, sec, rows, runs, progress)
    for seed in budget.seeds:
        t0 = time.perf_counter()
        guide = maze_ddpm(demos, budget, seed, progress)
        runs.append({"method": "DM", "seed": seed,
                     "fit_seconds": round(time.perf_counter() - t0, 2)})
        t0 = time.perf_counter()
        pols, _ = train_policies_batched(
            demos, budget.policy_steps, budget.policy_lr, [Member(seed, lam) for lam in LAMBDAS],
            guide=guide, batch_size=budget.batch_size, progress=progress, **MAZE_POLICY)
        sec = (time.perf_counter() - t0) / len(pols)
        for lam, pol in zip(LAMBDAS, pols):
            _evaluate_rows("lambda", "DBC", f"λ={lam:g}", seed, pol, budget, sec, rows, runs,
                           progress)
    return pd.DataFrame(rows, columns=COLUMNS), runs


def run_normalization(budget: Budget, progress: bool = True
                      ) -> tuple[pd.DataFrame, list[dict]]:
    """Section 5.6.2: DBC with L_DM (Eq. 5) against DBC with L_agent alone, λ = 5, MAZE.

    Per seed, both losses use the same frozen DDPM, the same initialization and the same
    minibatches and noise (one-by-one :func:`train_policy`: the two losses are two guides).
    """

    demos = maze_demonstrations(budget, "ours", progress)
    rows: list = []
    runs: list[dict] = []
    for seed in budget.seeds:
        normalized = maze_ddpm(demos, budget, seed, progress)
        unnormalized = DiffusionGuide(normalized.dim - demos.actions.shape[1],
                                      demos.actions.shape[1], normalized.width,
                                      normalized.depth, normalized=False)
        unnormalized.ddpm = normalized.ddpm  # same frozen model, only the loss differs
        for method, guide in (("DBC", normalized), ("DBC, unnormalized", unnormalized)):
            t0 = time.perf_counter()
            pol, history = train_policy(
                demos, budget.policy_steps, budget.policy_lr, guide=guide,
                lam=NORMALIZATION_LAMBDA, batch_size=budget.batch_size, seed=seed,
                progress=progress, **MAZE_POLICY)
            variant = ("L_DM (Eq. 5)" if guide.normalized else "L_agent alone") + \
                f", λ={NORMALIZATION_LAMBDA:g}"
            _evaluate_rows("normalization", method, variant, seed, pol, budget,
                           time.perf_counter() - t0, rows, runs, progress)
            tail = max(1, len(history["bc_loss"]) // 20)
            rows.append(["normalization", "maze", method, variant, seed, "final_bc_loss",
                         float(np.mean(history["bc_loss"][-tail:]))])
    return pd.DataFrame(rows, columns=COLUMNS), runs


def table(df: pd.DataFrame, metric: str = "success_rate", digits: int = 1) -> pd.DataFrame:
    """``mean ± std`` over seeds and the number of seeds, per (method, variant)."""
    sub = df[df.metric == metric]
    out = (sub.groupby(["method", "variant"], sort=False)["value"]
           .agg(mean="mean", std="std", seeds="count").reset_index())
    out[f"{metric} (mean ± std)"] = [
        format_mean_std(m, s, digits) for m, s in zip(out["mean"], out["std"])]
    return out


# ------------------------------------------------------------------------ reporting
# Tables and the paper's orderings, computed from measured results (no number is typed
# in here except the paper's, which come from dbc_lite.paper).


def _with_bc(variant: str) -> str:
    return "without BC" if variant.startswith("without BC") else "with BC"


def table2(df: pd.DataFrame) -> pd.DataFrame:
    """Table 2 with ours beside the paper's: one row per (guide, with/without BC)."""

    sub = df[df.metric == "success_rate"].copy()
    sub["bc"] = sub.variant.map(_with_bc)
    stats = sub.groupby(["method", "bc"], sort=False)["value"].agg(
        mean="mean", std="std", seeds="count").reset_index()
    stats["lam"] = stats.method.map(GUIDE_LAMBDA)
    stats["paper_mean"] = [TABLE2.get((m, b), (np.nan, np.nan))[0]
                           for m, b in zip(stats.method, stats.bc)]
    stats["paper_std"] = [TABLE2.get((m, b), (np.nan, np.nan))[1]
                          for m, b in zip(stats.method, stats.bc)]
    stats["ours (mean ± std)"] = [format_mean_std(m, s) for m, s in zip(stats["mean"], stats["std"])]
    stats["paper (Table 2)"] = [format_mean_std(m, s) for m, s in zip(stats.paper_mean, stats.paper_std)]
    return stats.rename(columns={"method": "guide", "bc": "L_BC"})


def _claims(rows: list[tuple[str, float, float, float, float]]) -> pd.DataFrame:
    """``(ordering "A > B", paper A, paper B, ours A, ours B)`` -> a claims table;
    "reproduced" is ``yes``, ``no``, or ``tie`` where our two means are equal."""
    out = [(text, f"{pa:.2f} vs {pb:.2f}", f"{oa:.1f} vs {ob:.1f}",
            "tie" if oa == ob else "yes" if (oa > ob) == (pa > pb) else "no")
           for text, pa, pb, oa, ob in rows]
    return pd.DataFrame(out, columns=["the paper's ordering", "paper", "ours",
                                      "reproduced"])


def table2_claims(df: pd.DataFrame) -> pd.DataFrame:
    """The orderings of Table 2, each checked on our means (success rate, %)."""
    t = table2(df).set_index(["guide", "L_BC"])
    ours, paper_ = t["mean"], t["paper_mean"]
    rows = []
    for g in GUIDES:
        a, b = (g, "with BC"), (g, "without BC")
        rows.append((f"{g}: with BC > without BC", paper_[a], paper_[b], ours[a], ours[b]))
    bc = ("BC", "with BC")
    for g in GUIDES:
        a = (g, "with BC")
        sign = ">" if paper_[a] > paper_[bc] else "<"
        rows.append((f"{g} with BC {sign} BC alone", paper_[a], paper_[bc], ours[a], ours[bc]))
    for kind in ("with BC", "without BC"):
        others = [g for g in GUIDES if g != "DM"]
        best_paper = max(others, key=lambda g: paper_[(g, kind)])
        best_ours = max(others, key=lambda g: ours[(g, kind)])
        rows.append((f"DM {kind} > the best other guide {kind} (paper: {best_paper}; "
                     f"ours: {best_ours})", paper_[("DM", kind)], paper_[(best_paper, kind)],
                     ours[("DM", kind)], ours[(best_ours, kind)]))
    return _claims(rows)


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


def lambda_table(df: pd.DataFrame) -> pd.DataFrame:
    """Table 3 with ours beside the paper's, one row per λ (λ = 0 is BC, Table 1)."""

    sub = df[df.metric == "success_rate"].copy()
    sub["lam"] = sub.variant.str.replace("λ=", "", regex=False).astype(float)
    stats = sub.groupby("lam")["value"].agg(mean="mean", std="std", seeds="count").reset_index()
    paper_rows = {0.0: TABLE1[("BC", "maze")], **{float(k): v for k, v in TABLE3.items()}}
    stats["paper_mean"] = [paper_rows.get(lam, (np.nan, np.nan))[0] for lam in stats.lam]
    stats["paper_std"] = [paper_rows.get(lam, (np.nan, np.nan))[1] for lam in stats.lam]
    stats["ours (mean ± std)"] = [format_mean_std(m, s) for m, s in zip(stats["mean"], stats["std"])]
    stats["paper"] = [format_mean_std(m, s) for m, s in zip(stats.paper_mean, stats.paper_std)]
    return stats.rename(columns={"lam": "λ"})


def lambda_claims(df: pd.DataFrame) -> pd.DataFrame:
    """The orderings of Table 3 (and Table 1's BC at λ = 0), checked on our means."""
    t = lambda_table(df).set_index("λ")
    ours, paper_ = t["mean"], t["paper_mean"]
    lams = [lam for lam in t.index if lam > 0]
    best_o = ours[lams].idxmax()
    rows = [(f"DBC (λ={lam:g}) > BC", paper_[lam], paper_[0.0], ours[lam], ours[0.0])
            for lam in lams]
    rows.append((f"λ=5 is the best λ (ours: λ={best_o:g})", paper_[5.0],
                 paper_[[lam for lam in lams if lam != 5.0]].max(), ours[5.0],
                 ours[[lam for lam in lams if lam != 5.0]].max()))
    table = _claims(rows)
    spread_p = paper_[lams].max() - paper_[lams].min()
    spread_o = ours[lams].max() - ours[lams].min()
    std_p, std_o = t["paper_std"][lams].mean(), t["std"][lams].mean()
    table.loc[len(table)] = [
        "the curve is flat: max − min over λ > 0 is below the mean std over seeds",
        f"{spread_p:.2f} vs {std_p:.2f}", f"{spread_o:.1f} vs {std_o:.1f}",
        "yes" if (spread_o < std_o) == (spread_p < std_p) else "no"]
    return table


def normalization_table(df: pd.DataFrame) -> pd.DataFrame:
    """Section 5.6.2 with ours beside the paper's: success rate and the final L_BC."""

    succ = table(df)
    bc = table(df, "final_bc_loss", 4)
    out = succ[["method", "variant", "mean", "std", "seeds", "success_rate (mean ± std)"]].copy()
    out["final L_BC (mean ± std)"] = bc["final_bc_loss (mean ± std)"].to_numpy()
    out["paper"] = [TABLE1[("DBC", "maze")][0] if m == "DBC" else UNNORMALIZED_MAZE
                    for m in out.method]
    return out


def normalization_claims(df: pd.DataFrame) -> pd.DataFrame:
    """Section 5.6.2's ordering, full DBC > unnormalized, checked on our means."""
    t = normalization_table(df).set_index("method")
    return _claims([("DBC with L_DM (Eq. 5) > DBC with L_agent alone",
                     t.loc["DBC", "paper"], t.loc["DBC, unnormalized", "paper"],
                     t.loc["DBC", "mean"], t.loc["DBC, unnormalized", "mean"])])


def describe(meta: dict) -> str:
    """One sentence saying which budget, seeds and episodes made a stored table."""
    b = meta["config"]["budget"]
    return (f"budget `{meta['budget']}`: seeds {meta['seeds']}, {b['eval_episodes']} "
            f"evaluation episodes per seed, {b['policy_steps']} policy steps, "
            f"{b['dm_steps']} model steps; {meta['wall_seconds'] / 60:.0f} min on "
            f"{meta['machine']['cpu_count']} CPU cores ({meta['machine']['torch_threads']} "
            f"torch thread(s)), {meta['date']}")
