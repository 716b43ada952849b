"""Generalization to unseen goals, paper Section 5.4, Fig. 4a (book chapter
"Generalization").

π_BC, π_DM and DBC are trained on one frozen diffusion model of the joint (s, a)
(:func:`dbc_book.experiments.maze.three_policies`) on an open maze, from demonstrations
toward two goal regions, and evaluated toward those and three unseen ones.

* ``generalization`` (Fig. 4a): the paper's regions.
* ``generalization_strict`` (our addition): the same question where merely stopping at the
  nearest seen goal scores nothing and the expert's path bends (:class:`RowFirstExpert`).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

import numpy as np
import pandas as pd

from dbc_book import paper_numbers
from dbc_book.budget import Budget
from dbc_book.seeds import DATA_SEEDS, SEEDS
from dbc_lite.core.demonstrations import Demonstrations
from dbc_lite.evaluation import EvalResult, evaluate
from dbc_lite.envs import (
    OPEN_MAZE, OPEN_MAZE_START_CELL, OPEN_MAZE_TRAIN_GOAL_CELLS, OPEN_MAZE_UNSEEN_GOAL_CELLS,
    START_SPREAD, PointMazeBatch, maze_cell_to_xy)
from dbc_book.experiments.base import Recorder, StudySeeds, run_pieces
from dbc_book.experiments.maze import (THREE_POLICY_RUNS, PointMassConfig, PolicyRun,
                                       seed_means, three_policies)
from dbc_lite.experts import MAZE_KD, MAZE_KP, OpenMazeExpert, RowFirstExpert, collect
from dbc_book.stats import Claim, claims_table, mean_std, seed_values

def sample_near_cell(maze_map: list[list[int]], cell: tuple[int, int], spread: float,
                     rng: np.random.Generator) -> np.ndarray:
    """A point drawn uniformly within ``±spread`` of the centre of ``cell`` (Section 5.4)."""
    return maze_cell_to_xy(maze_map, *cell) + rng.uniform(-spread, spread, 2)


def goal_region_reset(
    goal_cell: tuple[int, int],
    goal_spread: float,
    start_cell: tuple[int, int] = OPEN_MAZE_START_CELL,
    start_spread: float = START_SPREAD,
    maze_map: list[list[int]] = OPEN_MAZE,
):
    """An evaluation ``reset_fn`` that starts near ``start_cell`` with a goal near ``goal_cell``.

    Episode ``k`` draws its start and goal offsets from ``default_rng(episode_seed)``, so
    every policy (and every goal region) evaluated with one seed sees the same starts
    (Section 5.4, Fig. 4a; chapter "Generalization").
    """

    def reset(batch: PointMazeBatch, i: int, seed: int, k: int) -> np.ndarray:
        rng = np.random.default_rng(seed)
        batch.reset_slot(i, seed)
        batch.set_position(i, sample_near_cell(maze_map, start_cell, start_spread, rng))
        return batch.set_goal(i, sample_near_cell(maze_map, goal_cell, goal_spread, rng))

    return reset


def goal_region_options(
    goal_cells: tuple[tuple[int, int], ...],
    goal_spread: float,
    start_cell: tuple[int, int] = OPEN_MAZE_START_CELL,
    maze_map: list[list[int]] = OPEN_MAZE,
):
    """``reset_options`` for :func:`dbc_lite.experts.collect`: start in ``start_cell``
    (PointMaze adds ±0.25 noise), goal drawn near one of ``goal_cells`` chosen uniformly."""

    def options(rng: np.random.Generator):
        cell = goal_cells[rng.integers(len(goal_cells))]
        goal = sample_near_cell(maze_map, cell, goal_spread, rng)
        return {"reset_cell": np.array(start_cell), "goal_cell": np.array(cell)}, goal

    return options


GENERALIZATION_GOAL_SPREAD = 0.4  # goals uniform within ±0.4 of a cell centre
GENERALIZATION_DATA_SEED = DATA_SEEDS["open_maze"]
# The stricter test: the seen regions are the top corners and the unseen ones two cells
# below them, two cells from any seen region, so a policy that stops at the nearest seen
# goal never comes within the success distance; the expert turns at the goal's row.
STRICT_TRAIN_GOAL_CELLS: tuple[tuple[int, int], ...] = ((1, 1), (1, 5))
STRICT_UNSEEN_GOAL_CELLS: tuple[tuple[int, int], ...] = ((3, 1), (3, 5))
ROW_TOLERANCE = 0.3  # the row-first expert turns when the goal's row is this close
NEAREST_SEEN_GOAL = "Nearest seen goal"


def generalization_regions(train_cells=OPEN_MAZE_TRAIN_GOAL_CELLS,
                           unseen_cells=OPEN_MAZE_UNSEEN_GOAL_CELLS
                           ) -> list[tuple[str, tuple[int, int]]]:
    """``(variant label, cell)`` of each evaluation goal region, e.g. ``"unseen (1, 3)"``
    (by default the paper's regions of Fig. 4a)."""
    cells = [("seen", c) for c in train_cells] + [("unseen", c) for c in unseen_cells]
    return [(f"{kind} {cell}", cell) for kind, cell in sorted(cells, key=lambda kc: kc[1])]


def nearest_seen_goal_act(expert, train_cells, goal_spread: float):
    """A reference policy that cannot generalize: ``expert`` aimed at the point of the seen
    goal regions (squares of half-width ``goal_spread`` around ``train_cells``) nearest to
    the goal, so it stops at the edge of the nearest seen region. On a seen goal it is the
    expert."""
    centres = np.stack([maze_cell_to_xy(OPEN_MAZE, *c) for c in train_cells])

    def act(obs: np.ndarray) -> np.ndarray:
        obs = np.array(obs, dtype=np.float32)
        goal = obs[..., 4:6]
        inside = np.clip(goal[..., None, :], centres - goal_spread, centres + goal_spread)
        nearest = np.linalg.norm(inside - goal[..., None, :], axis=-1).argmin(-1)
        obs[..., 4:6] = np.take_along_axis(inside, nearest[..., None, None], -2)[..., 0, :]
        return expert.act(obs)

    return act


@dataclass(frozen=True)
class GeneralizationConfig(StudySeeds, PointMassConfig):
    """Everything that determines the numbers of the generalization experiment (Fig. 4a):
    what runs, and what is hashed and stored. The expert's gains are read by the run."""

    MAZE_RULES: ClassVar[str | None] = None  # its own arena and goals, not MAZE's

    runs: tuple[PolicyRun, ...] = THREE_POLICY_RUNS
    maze: str = "open 5x5 (OPEN_MAZE)"
    start_cell: tuple[int, int] = OPEN_MAZE_START_CELL
    start_spread: float = START_SPREAD
    train_goal_cells: tuple[tuple[int, int], ...] = tuple(OPEN_MAZE_TRAIN_GOAL_CELLS)
    eval_regions: tuple[str, ...] = tuple(label for label, _ in generalization_regions())
    goal_spread: float = GENERALIZATION_GOAL_SPREAD
    metrics: tuple[str, ...] = ("success_rate", "final_distance", "action_error")
    expert_kp: float = MAZE_KP
    expert_kd: float = MAZE_KD
    data_seed: int = GENERALIZATION_DATA_SEED

    def expert(self) -> OpenMazeExpert:
        return OpenMazeExpert(OPEN_MAZE, kp=self.expert_kp, kd=self.expert_kd)

    def unseen_cells(self) -> tuple[tuple[int, int], ...]:
        return OPEN_MAZE_UNSEEN_GOAL_CELLS

    def regions(self) -> list[tuple[str, tuple[int, int]]]:
        """``(variant label, cell)`` of each evaluation goal region."""
        return generalization_regions(self.train_goal_cells, self.unseen_cells())

    def references(self) -> dict:
        """The policies evaluated beside the trained ones, by method name."""
        return {"Expert": self.expert().act}

    def seed_list(self) -> list[int]:
        return list(self.budget.seeds)


@dataclass(frozen=True)
class StrictGeneralizationConfig(GeneralizationConfig):
    """The stricter generalization test (our addition to Fig. 4a): seen goals in the top
    corners, unseen goals two cells below them, the row-first expert, the nearest-seen-goal
    reference, and at book and paper 5 seeds (``None``: the budget's)."""

    train_goal_cells: tuple[tuple[int, int], ...] = STRICT_TRAIN_GOAL_CELLS
    unseen_goal_cells: tuple[tuple[int, int], ...] = STRICT_UNSEEN_GOAL_CELLS
    eval_regions: tuple[str, ...] = tuple(label for label, _ in generalization_regions(
        STRICT_TRAIN_GOAL_CELLS, STRICT_UNSEEN_GOAL_CELLS))
    expert_path: str = "row first, then column (RowFirstExpert)"
    row_tolerance: float = ROW_TOLERANCE
    reference: str = f"{NEAREST_SEEN_GOAL}: the expert stopping in the nearest seen region"
    seeds: tuple[int, ...] | None = None

    @classmethod
    def from_budget(cls, budget: Budget):
        return cls(budget, seeds=SEEDS["study"].get(budget.name))

    def expert(self) -> RowFirstExpert:
        return RowFirstExpert(OPEN_MAZE, kp=self.expert_kp, kd=self.expert_kd,
                              row_tolerance=self.row_tolerance)

    def unseen_cells(self) -> tuple[tuple[int, int], ...]:
        return self.unseen_goal_cells

    def references(self) -> dict:
        expert = self.expert()
        return {"Expert": expert.act, NEAREST_SEEN_GOAL: nearest_seen_goal_act(
            expert, self.train_goal_cells, self.goal_spread)}

    def seed_list(self) -> list[int]:
        return list(self.seeds or self.budget.seeds)


def generalization_demonstrations(budget: Budget, progress: bool = False,
                                  goal_spread: float = GENERALIZATION_GOAL_SPREAD,
                                  expert: OpenMazeExpert | None = None,
                                  seed: int = GENERALIZATION_DATA_SEED,
                                  train_cells=OPEN_MAZE_TRAIN_GOAL_CELLS) -> Demonstrations:
    """Expert episodes from around cell (5, 3) to goals around ``train_cells`` (by default
    (1, 2) and (1, 4)), by ``expert`` (the configuration's; by default the gains of
    :mod:`dbc_lite.experts`)."""
    return collect("open_maze", budget.demo_episodes, seed=seed,
                   expert=expert or GeneralizationConfig(budget).expert(),
                   reset_options=goal_region_options(train_cells, goal_spread),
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


def run_generalization(config: GeneralizationConfig, progress: bool = True
                       ) -> tuple[pd.DataFrame, list[dict]]:
    """π_BC, π_DM and DBC on seen and unseen goal regions of the open maze (Fig. 4a).

    Per seed, one diffusion model is fit and frozen and the three policies are trained
    on it; each policy, and the expert for reference, is evaluated on
    ``budget.eval_episodes`` episodes per goal region, the same episodes for all.
    Metrics: success rate (%), final distance to the goal, and the action error against
    the expert in the visited states (:func:`expert_action_error`).
    """
    return run_pieces("generalization", run_generalization_piece, config,
                      generalization_pieces(config), progress)


def run_generalization_strict(config: StrictGeneralizationConfig, progress: bool = True
                              ) -> tuple[pd.DataFrame, list[dict]]:
    """:func:`run_generalization` on the stricter test (:class:`StrictGeneralizationConfig`),
    with the nearest-seen-goal reference evaluated beside the expert."""
    return run_pieces("generalization_strict", run_generalization_piece, config,
                      generalization_pieces(config), progress)


def generalization_pieces(config: GeneralizationConfig) -> list[int]:
    """The seeds of a generalization run, one piece each."""
    return config.seed_list()


def run_generalization_piece(config: GeneralizationConfig, seed: int, rec: Recorder) -> None:
    """One seed of :func:`run_generalization` (or of :func:`run_generalization_strict`)."""
    budget, expert, progress = config.budget, config.expert(), rec.progress
    demos = rec.shared("demonstrations", lambda: generalization_demonstrations(
        budget, progress, config.goal_spread, expert, config.data_seed,
        config.train_goal_cells))
    _, policies, seconds = three_policies(demos, config, seed, progress)
    for method, policy in policies.items():
        rec.keep(policy, "open_maze", method, "", seed)
    acts = {**config.references(), **{m: p.act for m, p in policies.items()}}
    for method, act in acts.items():
        for variant, cell in config.regions():
            result = evaluate_goal_region(act, cell, budget.eval_episodes, seed,
                                          record=True, goal_spread=config.goal_spread)
            rec.add("open_maze", method, variant, seed, {
                "success_rate": result.success_rate,
                "final_distance": float(result.final_distance.mean()),
                "action_error": expert_action_error(result, expert)})
            rec.run(method=method, variant=variant, seed=seed,
                    train_seconds=seconds.get(method, 0.0), eval_seconds=result.seconds)
            rec.say(f"{method:>17} {variant:<14} seed {seed}: success "
                    f"{result.success_rate:5.1f}%  final distance "
                    f"{result.final_distance.mean():.2f}")
    rec.run(method="diffusion model", seed=seed, dm_seconds=seconds["dm"])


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


def _seen_unseen(df: pd.DataFrame) -> tuple[list[str], list[str]]:
    """The seen and the unseen goal regions' labels among the rows' variants."""
    labels = list(dict.fromkeys(df.variant))
    return ([v for v in labels if v.startswith("seen")],
            [v for v in labels if v.startswith("unseen")])


def generalization_claims(df: pd.DataFrame) -> pd.DataFrame:
    """The paper's claims about Fig. 4a beside the measured numbers (success rate in %,
    averaged over the regions of a kind per seed, then mean ± std over seeds), for either
    generalization experiment."""
    seen, unseen = _seen_unseen(df)
    claims = paper_numbers.SECTION54_CLAIMS["generalization"]

    def success(method, variants):
        return mean_std(seed_means(df, method, "success_rate", variants))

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
    if NEAREST_SEEN_GOAL in set(df.method):
        rows.append(("(reference)", "success of the expert stopping at the nearest seen "
                     "goal, unseen goals (seen goals)",
                     f"{success(NEAREST_SEEN_GOAL, unseen)} "
                     f"({success(NEAREST_SEEN_GOAL, seen)})"))
    for method, name in (("BC", "π_BC"), ("DM only", "π_DM"), ("DBC", "DBC")):
        dist = [mean_std(seed_means(df, method, "final_distance", v), 2)
                for v in (unseen, seen)]
        rows.append(("(our addition)", f"{name}: final distance to the goal, unseen goals "
                     "(seen goals)", f"{dist[0]} ({dist[1]})"))
    for method, name in (("BC", "π_BC"), ("DM only", "π_DM"), ("DBC", "DBC")):
        err = [mean_std(seed_means(df, method, "action_error", v), 3) for v in (unseen, seen)]
        rows.append(("(our addition)", f"{name}: action error against the expert in the states "
                     "it visits, unseen goals (seen goals)", f"{err[0]} ({err[1]})"))
    return pd.DataFrame(rows, columns=["paper's claim", "what we measure", "ours"])


def generalization_verdicts(df: pd.DataFrame) -> pd.DataFrame:
    """Fig. 4a's two claims as orderings, decided by the book's verdict rule
    (:func:`dbc_book.stats.decide`) on the success rate (%), averaged per seed over the
    regions of a kind: π_BC fails on the unseen goals (its success on the seen goals >
    on the unseen ones), and π_DM extrapolates where π_BC fails (π_DM > π_BC on the
    unseen goals). The paper shows a figure, not numbers. Where the rows hold the
    nearest-seen-goal reference (the stricter test), two more: does each policy do better
    on the unseen goals than stopping at the nearest seen goal?"""
    seen, unseen = _seen_unseen(df)

    def success(method, variants):
        return seed_values(df, method=method, variant=variants)

    claims = [
        Claim("π_BC: seen goals > unseen goals (π_BC fails on the unseen goals)",
              "figure only (Fig. 4a)", success("BC", seen), success("BC", unseen)),
        Claim("π_DM > π_BC on the unseen goals (π_DM extrapolates)",
              "figure only (Fig. 4a)", success("DM only", unseen), success("BC", unseen)),
    ]
    if NEAREST_SEEN_GOAL in set(df.method):
        claims += [Claim(f"{name} > stopping at the nearest seen goal, unseen goals "
                         "(our addition)", "—", success(method, unseen),
                         success(NEAREST_SEEN_GOAL, unseen))
                   for method, name in (("BC", "π_BC"), ("DM only", "π_DM"))]
    return claims_table(claims)
