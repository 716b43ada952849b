"""Section 5.4 of the paper, Fig. 4: generalization to unseen goals and manifold
overfitting (book chapters "Generalization" and "Manifold overfitting").

Both experiments compare three policies trained on one frozen diffusion model of the
joint (s, a): π_BC (L_BC only), π_DM (L_DM only, Eq. 5) and DBC (L_BC + λ L_DM, Eq. 6).

* ``generalization`` (Fig. 4a): an open maze, demonstrations toward two goal regions,
  evaluation toward those and three unseen ones.
* ``spiral`` (Fig. 4b-c): a scripted expert with four distinct actions; do the diffusion
  model's samples and the policies' actions stay on those four points?
"""

from __future__ import annotations

import time

import numpy as np
import pandas as pd
import torch

from dbc_lite import paper
from dbc_lite.budget import Budget
from dbc_lite.data import Demonstrations, normalized_pairs
from dbc_lite.envs import (
    OPEN_MAZE, OPEN_MAZE_START_CELL, OPEN_MAZE_TRAIN_GOAL_CELLS, OPEN_MAZE_UNSEEN_GOAL_CELLS,
    START_SPREAD, goal_region_options, goal_region_reset, rollout_from_starts)
from dbc_lite.evaluate import EvalResult, evaluate
from dbc_lite.experiments import (COLUMNS, MAZE_DM, MAZE_POLICY, fit_guide, format_mean_std,
                                  mean_std)
from dbc_lite.experts import (
    SPIRAL_ACTIONS, SPIRAL_PHASE_STEPS, OpenMazeExpert, collect, collect_spiral,
    spiral_expert_act)
from dbc_lite.guides import DiffusionGuide
from dbc_lite.policy import Policy, train_policy

SECTION54_RUNS = [
    {"method": "BC", "bc": True, "lam": 0.0},       # π_BC
    {"method": "DM only", "bc": False, "lam": 1.0},  # π_DM
    {"method": "DBC", "bc": True, "lam": 5.0},       # λ = 5, the paper's best (Table 3)
]
GENERALIZATION_GOAL_SPREAD = 0.4  # goals uniform within ±0.4 of a cell centre
GENERALIZATION_DATA_SEED = 0
SPIRAL_STEPS = 2 * len(SPIRAL_ACTIONS) * SPIRAL_PHASE_STEPS  # two cycles, 320 steps
SPIRAL_START_BOX = ((-1.5, 0.0), (-2.0, -0.5))  # x range, y range of the start positions
SPIRAL_N_STARTS = 16
SPIRAL_DM_SAMPLES = 2000
SPIRAL_NEAR = 0.1  # an action "on the manifold" is within 0.1 of one of the four points


def section54_policies(demos: Demonstrations, budget: Budget, seed: int,
                       progress: bool = False
                       ) -> tuple[DiffusionGuide, dict[str, Policy], dict[str, float]]:
    """Fit the diffusion model of the joint (s, a), then train π_BC, π_DM and DBC on it.

    All three policies start from the same seed and see the same minibatches; π_DM is
    ``train_policy(bc=False, lam=1)`` (Section 5.4), DBC uses λ = 5.

    Returns:
        The frozen guide, the policies by method name, and wall seconds per stage.
    """
    t0 = time.perf_counter()
    guide = fit_guide(demos, budget, seed, progress)
    seconds = {"dm": time.perf_counter() - t0}
    policies = {}
    for run in SECTION54_RUNS:
        t0 = time.perf_counter()
        policies[run["method"]], _ = train_policy(
            demos, budget.policy_steps, budget.policy_lr,
            guide=guide if run["lam"] > 0 else None, lam=run["lam"], bc=run["bc"],
            batch_size=budget.batch_size, seed=seed, progress=progress, **MAZE_POLICY)
        seconds[run["method"]] = time.perf_counter() - t0
    return guide, policies, seconds


def generalization_regions() -> list[tuple[str, tuple[int, int]]]:
    """``(variant label, cell)`` of each evaluation goal region, e.g. ``"unseen (1, 3)"``."""
    cells = [("seen", c) for c in OPEN_MAZE_TRAIN_GOAL_CELLS]
    cells += [("unseen", c) for c in OPEN_MAZE_UNSEEN_GOAL_CELLS]
    return [(f"{kind} {cell}", cell) for kind, cell in sorted(cells, key=lambda kc: kc[1])]


def generalization_config(budget: Budget) -> dict:
    """Everything that determines the numbers of the generalization experiment (Fig. 4a)."""
    return {
        "experiment": "generalization",
        "protocol": 1,
        "budget": budget.to_dict(),
        "runs": SECTION54_RUNS,
        "maze": "open 5x5 (OPEN_MAZE)",
        "start_cell": list(OPEN_MAZE_START_CELL),
        "start_spread": START_SPREAD,
        "train_goal_cells": [list(c) for c in OPEN_MAZE_TRAIN_GOAL_CELLS],
        "eval_regions": [label for label, _ in generalization_regions()],
        "goal_spread": GENERALIZATION_GOAL_SPREAD,
        "metrics": ["success_rate", "final_distance", "action_error"],
        "expert": {"controller": "OpenMazeExpert", "kp": 10.0, "kd": 1.0},
        "data": {"episodes": budget.demo_episodes, "seed": GENERALIZATION_DATA_SEED},
        "policy": MAZE_POLICY,
        "dm": MAZE_DM,
    }


def generalization_demonstrations(budget: Budget, progress: bool = False,
                                  goal_spread: float = GENERALIZATION_GOAL_SPREAD
                                  ) -> Demonstrations:
    """Expert episodes from around cell (5, 3) to goals around (1, 2) and (1, 4)."""
    return collect("open_maze", budget.demo_episodes, seed=GENERALIZATION_DATA_SEED,
                   expert=OpenMazeExpert(OPEN_MAZE),
                   reset_options=goal_region_options(OPEN_MAZE_TRAIN_GOAL_CELLS, goal_spread),
                   progress=progress)


def evaluate_goal_region(act, cell: tuple[int, int], n_episodes: int, seed: int,
                         record: bool = False,
                         goal_spread: float = GENERALIZATION_GOAL_SPREAD) -> EvalResult:
    """Evaluate ``act`` on goals drawn around ``cell``, starting around cell (5, 3)."""
    return evaluate(act, "open_maze", n_episodes, seed=seed, record=record,
                    reset_fn=goal_region_reset(cell, goal_spread))


def expert_action_error(result: EvalResult, expert: OpenMazeExpert) -> float:
    """Mean distance between a policy's actions (clipped to the action box, as the
    environment does) and the expert's actions in the same states, over the states the
    policy visited in recorded episodes: how well it imitates off the demonstrations."""
    obs = np.concatenate([o[:-1] for o, _ in result.trajectories])
    actions = np.clip(np.concatenate([a for _, a in result.trajectories]), -1.0, 1.0)
    return float(np.linalg.norm(actions - expert.act(obs), axis=1).mean())


def run_generalization(budget: Budget, progress: bool = True
                       ) -> tuple[pd.DataFrame, list[dict]]:
    """π_BC, π_DM and DBC on seen and unseen goal regions of the open maze (Fig. 4a).

    Per seed, one diffusion model is fit and frozen and the three policies are trained
    on it; each policy, and the expert for reference, is evaluated on
    ``budget.eval_episodes`` episodes per goal region, the same episodes for all.
    Metrics: success rate (%), final distance to the goal, and the action error against
    the expert in the visited states (:func:`expert_action_error`).
    """
    demos = generalization_demonstrations(budget, progress)
    expert = OpenMazeExpert(OPEN_MAZE)
    rows, runs = [], []
    for seed in budget.seeds:
        _, policies, seconds = section54_policies(demos, budget, seed, progress)
        acts = {"Expert": expert.act, **{m: p.act for m, p in policies.items()}}
        for method, act in acts.items():
            for variant, cell in generalization_regions():
                result = evaluate_goal_region(act, cell, budget.eval_episodes, seed,
                                              record=True)
                for metric, value in (("success_rate", result.success_rate),
                                      ("final_distance", float(result.final_distance.mean())),
                                      ("action_error", expert_action_error(result, expert))):
                    rows.append(["generalization", "open_maze", method, variant, seed,
                                 metric, value])
                runs.append({"method": method, "variant": variant, "seed": seed,
                             "train_seconds": round(seconds.get(method, 0.0), 2),
                             "eval_seconds": round(result.seconds, 2)})
                if progress:
                    print(f"{method:>7} {variant:<14} seed {seed}: success "
                          f"{result.success_rate:5.1f}%  final distance "
                          f"{result.final_distance.mean():.2f}")
        runs.append({"method": "diffusion model", "seed": seed,
                     "dm_seconds": round(seconds["dm"], 2)})
    return pd.DataFrame(rows, columns=COLUMNS), runs


def spiral_starts(which: str = "training", n: int = SPIRAL_N_STARTS) -> np.ndarray:
    """Start positions of the spiral: the demonstrations' (``"training"``) or ``"new"`` ones,
    both uniform in :data:`SPIRAL_START_BOX`."""
    seeds = {"training": 0, "new": 1}
    if which not in seeds:
        raise ValueError(f"unknown start set {which!r}; use 'training' or 'new'")
    rng = np.random.default_rng(seeds[which])
    (x0, x1), (y0, y1) = SPIRAL_START_BOX
    return np.stack([rng.uniform(x0, x1, n), rng.uniform(y0, y1, n)], axis=1)


def spiral_demonstrations() -> Demonstrations:
    """The spiral script run for two cycles from each training start (Fig. 4c)."""
    return collect_spiral(spiral_starts("training"), SPIRAL_STEPS)


def spiral_config(budget: Budget) -> dict:
    """Everything that determines the numbers of the manifold-overfitting experiment."""
    return {
        "experiment": "spiral",
        "protocol": 1,
        "budget": budget.to_dict(),
        "runs": SECTION54_RUNS,
        "script": {"actions": SPIRAL_ACTIONS.tolist(), "steps_per_action": SPIRAL_PHASE_STEPS,
                   "steps": SPIRAL_STEPS},
        "arena": "9x9 free area (SPIRAL_MAZE)",
        "starts": {"n": SPIRAL_N_STARTS, "box": SPIRAL_START_BOX, "seeds": [0, 1]},
        "dm_samples": SPIRAL_DM_SAMPLES,
        "near": SPIRAL_NEAR,
        "policy": MAZE_POLICY,
        "dm": MAZE_DM,
    }


def spiral_rollouts(policy: Policy, starts: np.ndarray) -> np.ndarray:
    """States ``(B, SPIRAL_STEPS + 1, 4)`` of a policy run from ``starts`` (Fig. 4c)."""
    return rollout_from_starts(lambda s, t: policy.act(s), starts, SPIRAL_STEPS)[0]


def trajectory_distance(states: np.ndarray, expert_states: np.ndarray) -> float:
    """Mean over starts and steps of the distance between positions at the same step."""
    return float(np.linalg.norm(states[..., :2] - expert_states[..., :2], axis=-1).mean())


def action_manifold_stats(actions: np.ndarray, points: np.ndarray = SPIRAL_ACTIONS,
                          near: float = SPIRAL_NEAR) -> dict[str, float]:
    """How concentrated 2-D actions are on the script's four action points (Fig. 4b).

    Returns:
        ``fraction_near_points`` (share within ``near`` of a point) and
        ``mean_nearest_point_distance``.
    """
    d = np.linalg.norm(np.asarray(actions)[:, None, :] - points[None], axis=-1).min(1)
    return {"fraction_near_points": float((d <= near).mean()),
            "mean_nearest_point_distance": float(d.mean())}


def dm_action_samples(guide: DiffusionGuide, demos: Demonstrations, n: int, seed: int = 0
                      ) -> np.ndarray:
    """Actions of ``n`` joint samples ``(s, a)`` of the diffusion model, in raw units."""
    x = guide.ddpm.sample(n, generator=torch.Generator().manual_seed(seed))
    _, _, _, act_norm = normalized_pairs(demos)
    return act_norm.denormalize(x[:, demos.obs.shape[1]:]).numpy()


def run_spiral(budget: Budget, progress: bool = True) -> tuple[pd.DataFrame, list[dict]]:
    """π_BC, π_DM and DBC on the spiral script's demonstrations (Fig. 4b-c).

    Per seed: the diffusion model's action samples against the four action points; each
    policy's actions on the expert's states; each policy's trajectories from the
    training starts and from new starts against the expert's.
    """
    demos = spiral_demonstrations()
    expert_actions = demos.actions
    start_sets = {variant: spiral_starts(which) for variant, which in
                  (("training starts", "training"), ("new starts", "new"))}
    expert_states = {variant: rollout_from_starts(spiral_expert_act, starts, SPIRAL_STEPS)[0]
                     for variant, starts in start_sets.items()}
    rows, runs = [], []

    def add(method, variant, seed, metrics):
        rows.extend(["spiral", "spiral", method, variant, seed, m, v] for m, v in metrics.items())

    for seed in budget.seeds:
        guide, policies, seconds = section54_policies(demos, budget, seed, progress)
        t0 = time.perf_counter()
        samples = dm_action_samples(guide, demos, SPIRAL_DM_SAMPLES, seed)
        add("diffusion model", "action samples", seed, action_manifold_stats(samples))
        runs.append({"method": "diffusion model", "seed": seed,
                     "dm_seconds": round(seconds["dm"], 2),
                     "sample_seconds": round(time.perf_counter() - t0, 2)})
        for method, policy in policies.items():
            actions = policy.act(demos.obs)
            add(method, "actions on expert states", seed, {
                **action_manifold_stats(actions),
                "action_error": float(np.linalg.norm(actions - expert_actions, axis=1).mean())})
            for variant, starts in start_sets.items():
                distance = trajectory_distance(spiral_rollouts(policy, starts),
                                               expert_states[variant])
                add(method, variant, seed, {"trajectory_distance": distance})
                if progress:
                    print(f"{method:>7} {variant:<16} seed {seed}: trajectory distance "
                          f"{distance:.3f}")
            runs.append({"method": method, "seed": seed,
                         "train_seconds": round(seconds[method], 2)})
    return pd.DataFrame(rows, columns=COLUMNS), runs


def generalization_trajectories(act, cells, n_per_cell: int, seed: int
                                ) -> tuple[list[np.ndarray], np.ndarray]:
    """Recorded episodes of ``act`` toward goals around each of ``cells`` (for Fig. 4a).

    Returns:
        The observation arrays of all episodes and whether each reached its goal.
    """
    trajectories, success = [], []
    for cell in cells:
        result = evaluate_goal_region(act, cell, n_per_cell, seed, record=True)
        trajectories += [obs for obs, _ in result.trajectories]
        success.append(result.success)
    return trajectories, np.concatenate(success)


def section54_table(df: pd.DataFrame, metric: str, digits: int = 1) -> pd.DataFrame:
    """``mean ± std`` over seeds of one metric, methods as rows and variants as columns."""
    sub = df[df.metric == metric]
    stats = sub.groupby(["method", "variant"], sort=False)["value"].agg(["mean", "std"])
    text = stats.apply(lambda r: format_mean_std(r["mean"], r["std"], digits), axis=1)
    table = text.unstack("variant")
    table = table.reindex(index=list(dict.fromkeys(sub.method)),
                          columns=list(dict.fromkeys(sub.variant)))
    table.columns.name = f"{metric} (mean ± std over {sub.seed.nunique()} seeds)"
    return table


def _seed_means(df: pd.DataFrame, method: str, metric: str, variants) -> pd.Series:
    sub = df[(df.method == method) & (df.metric == metric) & df.variant.isin(variants)]
    return sub.groupby("seed")["value"].mean()


def generalization_claims(df: pd.DataFrame) -> pd.DataFrame:
    """The paper's claims about Fig. 4a beside the measured numbers (success rate in %,
    averaged over the regions of a kind per seed, then mean ± std over seeds)."""
    labels = [label for label, _ in generalization_regions()]
    seen = [v for v in labels if v.startswith("seen")]
    unseen = [v for v in labels if v.startswith("unseen")]
    claims = paper.SECTION54_CLAIMS["generalization"]

    def success(method, variants):
        return mean_std(_seed_means(df, method, "success_rate", variants))

    rows = [
        (claims["bc_unseen"], "π_BC success, unseen goals (seen goals)",
         f"{success('BC', unseen)} ({success('BC', seen)})"),
        (claims["dm_unseen"], "π_DM success, unseen goals (seen goals)",
         f"{success('DM only', unseen)} ({success('DM only', seen)})"),
        ("(not in the paper's figure)", "DBC success, unseen goals (seen goals)",
         f"{success('DBC', unseen)} ({success('DBC', seen)})"),
        ("(reference)", "expert success, unseen goals (seen goals)",
         f"{success('Expert', unseen)} ({success('Expert', seen)})"),
    ]
    for method, name in (("BC", "π_BC"), ("DM only", "π_DM"), ("DBC", "DBC")):
        err = [mean_std(_seed_means(df, method, "action_error", v), 3) for v in (unseen, seen)]
        rows.append(("(our addition)", f"{name}: action error against the expert in the states "
                     "it visits, unseen goals (seen goals)", f"{err[0]} ({err[1]})"))
    return pd.DataFrame(rows, columns=["paper's claim", "what we measure", "ours"])


def spiral_claims(df: pd.DataFrame) -> pd.DataFrame:
    """The paper's claims about Fig. 4b-c beside the measured numbers (mean ± std over
    seeds)."""
    claims = paper.SECTION54_CLAIMS["spiral"]

    def value(method, variant, metric, digits=2):
        return mean_std(_seed_means(df, method, metric, [variant]), digits)

    dist = "trajectory_distance"
    rows = [
        (claims["bc_follows"], "π_BC: mean distance to the expert's trajectory "
         "(training starts; new starts)",
         f"{value('BC', 'training starts', dist)}; {value('BC', 'new starts', dist)}"),
        (claims["dm_deviates"], "π_DM: mean distance to the expert's trajectory "
         "(training starts; new starts)",
         f"{value('DM only', 'training starts', dist)}; {value('DM only', 'new starts', dist)}"),
        ("(not in the paper's figure)", "DBC: mean distance to the expert's trajectory "
         "(training starts; new starts)",
         f"{value('DBC', 'training starts', dist)}; {value('DBC', 'new starts', dist)}"),
        (claims["dm_samples"], f"diffusion model: share of action samples within "
         f"{SPIRAL_NEAR} of an action point; mean distance to the nearest point",
         f"{value('diffusion model', 'action samples', 'fraction_near_points')}; "
         f"{value('diffusion model', 'action samples', 'mean_nearest_point_distance')}"),
        ("(our addition)", f"π_DM: share of its actions on expert states within {SPIRAL_NEAR} "
         "of an action point (π_BC's)",
         f"{value('DM only', 'actions on expert states', 'fraction_near_points')} "
         f"({value('BC', 'actions on expert states', 'fraction_near_points')})"),
    ]
    return pd.DataFrame(rows, columns=["paper's claim", "what we measure", "ours"])

