"""Manifold overfitting, paper Section 5.4, Fig. 4b-c (book chapter "Manifold
overfitting").

A scripted expert with four distinct actions draws a spiral; π_BC, π_DM and DBC are
trained on one frozen diffusion model of its (s, a) pairs
(:func:`dbc_book.experiments.maze.three_policies`). Do the diffusion model's samples and
the policies' actions stay on those four points, and do the policies' trajectories follow
the expert's?
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pandas as pd

from dbc_book import paper_numbers

from dbc_lite import device
from dbc_lite.core.demonstrations import Demonstrations, normalized_pairs
from dbc_lite.core.guide import DiffusionGuide
from dbc_lite.core.policy import Policy
from dbc_lite.envs import rollout_from_starts
from dbc_book.experiments.base import Recorder, StudySeeds, run_pieces, seed_pieces
from dbc_book.experiments.maze import (THREE_POLICY_RUNS, PointMassConfig, PolicyRun,
                                       seed_means, three_policies)
from dbc_lite.experts import (SPIRAL_ACTIONS, SPIRAL_PHASE_STEPS, collect_spiral,
                              spiral_expert_act)
from dbc_book.stats import Claim, claims_table, mean_std, seed_values

SPIRAL_STEPS = 2 * len(SPIRAL_ACTIONS) * SPIRAL_PHASE_STEPS  # two cycles, 320 steps
SPIRAL_START_BOX = ((-1.5, 0.0), (-2.0, -0.5))  # x range, y range of the start positions
SPIRAL_N_STARTS = 16
SPIRAL_DM_SAMPLES = 2000
SPIRAL_NEAR = 0.1  # an action "on the manifold" is within 0.1 of one of the four points


@dataclass(frozen=True)
class SpiralConfig(StudySeeds, PointMassConfig):
    """Everything that determines the numbers of the manifold-overfitting experiment
    (Fig. 4b-c)."""

    MAZE_RULES: ClassVar[str | None] = None  # its own arena and goals, not MAZE's

    runs: tuple[PolicyRun, ...] = THREE_POLICY_RUNS
    script_actions: tuple[tuple[float, float], ...] = tuple(map(tuple, SPIRAL_ACTIONS.tolist()))
    steps_per_action: int = SPIRAL_PHASE_STEPS
    steps: int = SPIRAL_STEPS
    arena: str = "9x9 free area (SPIRAL_MAZE)"
    n_starts: int = SPIRAL_N_STARTS
    start_box: tuple = SPIRAL_START_BOX
    start_seeds: tuple[int, int] = (0, 1)
    dm_samples: int = SPIRAL_DM_SAMPLES
    near: float = SPIRAL_NEAR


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


def smooth_script(states: np.ndarray, t: int) -> np.ndarray:
    """Chapter 5, exercise 1: the spiral's four actions joined by straight lines, the
    force moving along the polygon in 40 steps instead of jumping between its corners."""
    k, u = (t // 40) % 4, (t % 40) / 40
    a = (1 - u) * SPIRAL_ACTIONS[k] + u * SPIRAL_ACTIONS[(k + 1) % 4]
    return np.tile(a, (len(states), 1))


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
    x = guide.ddpm.sample(n, generator=device.generator(seed, guide.ddpm.betas.device))
    _, _, _, act_norm = normalized_pairs(demos)
    return act_norm.denormalize(x[:, demos.obs.shape[1]:].cpu()).numpy()


def run_spiral(config: SpiralConfig, progress: bool = True
               ) -> tuple[pd.DataFrame, list[dict]]:
    """π_BC, π_DM and DBC on the spiral script's demonstrations (Fig. 4b-c).

    Per seed: the diffusion model's action samples against the four action points; each
    policy's actions on the expert's states; each policy's trajectories from the
    training starts and from new starts against the expert's (one seed:
    :func:`run_spiral_piece`).
    """
    return run_pieces("spiral", run_spiral_piece, config, seed_pieces(config), progress)


def _spiral_data() -> tuple[Demonstrations, dict, dict]:
    """The spiral's demonstrations, start sets and the expert's states from each set."""
    start_sets = {variant: spiral_starts(which) for variant, which in
                  (("training starts", "training"), ("new starts", "new"))}
    expert_states = {variant: rollout_from_starts(spiral_expert_act, starts, SPIRAL_STEPS)[0]
                     for variant, starts in start_sets.items()}
    return spiral_demonstrations(), start_sets, expert_states


def run_spiral_piece(config: SpiralConfig, seed: int, rec: Recorder) -> None:
    """One seed of :func:`run_spiral`."""
    demos, start_sets, expert_states = rec.shared("spiral data", _spiral_data)
    guide, policies, seconds = three_policies(demos, config, seed, rec.progress)
    t0 = time.perf_counter()
    samples = dm_action_samples(guide, demos, config.dm_samples, seed)
    rec.add("spiral", "diffusion model", "action samples", seed,
            action_manifold_stats(samples, near=config.near))
    rec.run(method="diffusion model", seed=seed, dm_seconds=seconds["dm"],
            sample_seconds=time.perf_counter() - t0)
    for method, policy in policies.items():
        actions = policy.act(demos.obs)
        rec.add("spiral", method, "actions on expert states", seed, {
            **action_manifold_stats(actions, near=config.near),
            "action_error": float(np.linalg.norm(actions - demos.actions, axis=1).mean())})
        for variant, starts in start_sets.items():
            distance = trajectory_distance(spiral_rollouts(policy, starts),
                                           expert_states[variant])
            rec.add("spiral", method, variant, seed, {"trajectory_distance": distance})
            rec.say(f"{method:>7} {variant:<16} seed {seed}: trajectory distance "
                    f"{distance:.3f}")
        rec.run(method=method, seed=seed, train_seconds=seconds[method])


def spiral_claims(df: pd.DataFrame) -> pd.DataFrame:
    """The paper's claims about Fig. 4b-c beside the measured numbers (mean ± std over
    seeds)."""
    claims = paper_numbers.SECTION54_CLAIMS["spiral"]

    def value(method, variant, metric, digits=2):
        return mean_std(seed_means(df, method, metric, [variant]), digits)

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


def spiral_verdicts(df: pd.DataFrame) -> pd.DataFrame:
    """Fig. 4c's claim as an ordering, decided by the book's verdict rule
    (:func:`dbc_book.stats.decide`): π_DM's trajectories end further from the expert's
    than π_BC's (mean distance to the expert's trajectory), from the training starts; the
    same from new starts is our addition. The paper shows a figure, not numbers."""
    dist = "trajectory_distance"
    return claims_table([
        Claim("π_DM's distance to the expert's trajectories > π_BC's, training starts",
              "figure only (Fig. 4c)",
              seed_values(df, dist, method="DM only", variant="training starts"),
              seed_values(df, dist, method="BC", variant="training starts"), digits=3),
        Claim("the same from new starts (our addition)", "—",
              seed_values(df, dist, method="DM only", variant="new starts"),
              seed_values(df, dist, method="BC", variant="new starts"), digits=3),
    ])
