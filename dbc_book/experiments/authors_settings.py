"""Does DBC beat BC under the authors' own settings? (book chapter "DBC", section "With the
authors' own settings"; the page "Claims", C1.)

The book decides DBC > BC on MAZE (``maze_power``) with its own λ (5, the paper's best in
Table 3) and its own ε-network, at its own training length. The authors ran their MAZE
with λ = 30 (``coeff`` of ``configs/maze/dbc.yaml`` in NTURobotLearningLab/DBC), their
``MLPDiffusion`` (three step-embedded layers), one diffusion model trained once
(``maze_ddpm.pt``, 8,000 epochs at lr 1e-4) and loaded for every seed, and 2,000 policy
epochs at lr 5e-5. This experiment puts those pieces back one group at a time, always on
the authors' ``maze.pt`` under the authors' MAZE protocol, BC against DBC paired by seed
(:mod:`dbc_book.experiments.paired_studies`'s pairing: the same demonstrations,
initialization, minibatches and evaluation episodes):

* ``a`` (smoke and book budgets): λ = 30 and the authors' DDPM architecture
  (:meth:`dbc_book.registry.TaskEntry.with_authors_settings`), the DDPM trained here at
  the budget's steps, one per seed, as Table 1's DBC does;
* ``b`` (smoke and book): λ = 30, DBC guided by the authors' own trained ``maze_ddpm.pt``
  (:mod:`dbc_book.authors_ddpm`), at the budget's policy training: set beside ``a``
  it separates our DDPM's training from the rest;
* ``c`` (paper budget): ``b`` at the authors' training length, their MAZE settings of the
  ``paper`` budget (:data:`dbc_lite.task_settings.AUTHORS_TASKS`: 288,000 policy steps at lr 5e-5
  decayed linearly to 0, batch 128, 256 × 3, λ = 30), guided by ``maze_ddpm.pt`` as their
  own runs were;
* ``c2`` (paper): ``a`` at the same length, our own DDPM trained once per seed at their
  settings (1,160,000 steps at lr 1e-4).

``maze_ddpm.pt`` is fed actions standardized as it was trained on them
(``guide_actions="standardized"``), as the authors' DBC feeds it (the module
:mod:`dbc_book.authors_ddpm` says where their code does it).

* ``b2`` (book): ``b`` at the authors' learning rate, 5e-5 decayed to 0, at the book's
  length: set beside ``b`` and ``c`` it tells the length from the rate;
* ``d`` (paper): ``c`` as the authors' own code trains it,
  :func:`dbc_book.authors_training.train_policy_as_authors` (their Adam eps 1e-12, their
  initialization and their epoch-shuffled minibatches), BC and DBC alike, 5 seeds.

A second experiment of this module, ``lambda_authors_protocol``, reruns chapter
"Ablations"' λ study (Table 3) under the authors' MAZE protocol on ``maze.pt``, whose
only decided gains of DBC (at λ = 10 and 20) were measured under our own MAZE rules: the
paper's grid plus the authors' λ = 30, with BC, 5 seeds, the book's DDPM trained once per
seed and the policies of a seed trained stacked (:func:`run_lambda_piece`). A third,
``normalization_authors_protocol``, reruns the same chapter's normalization study
(Section 5.6.2) there: DBC with Eq. 5 against DBC with L_agent alone, on one DDPM per
seed (:func:`run_normalization_piece`).

**Cost.** A stored result's provenance records its wall time and each run's (``runs``);
``c`` and ``c2`` train at the paper budget's lengths. Each point runs alone (``reproduce
authors_settings --budget book --point a``), its rows replacing theirs in the stored
result; ``--jobs 2`` fans its seeds out.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import ClassVar

import pandas as pd

from dbc_book import paper_numbers

from dbc_lite import validate
from dbc_book.authors_training import train_policy_as_authors
from dbc_book.budget import Budget, in_words
from dbc_book.seeds import SEEDS
from dbc_lite.task_settings import AUTHORS_TASKS
from dbc_lite.core.demonstrations import normalized_pairs
from dbc_lite.core.diffusion import embedded_layers
from dbc_book.experiments.ablations import LAMBDAS, NORMALIZATION_LOSSES
from dbc_book.experiments.base import ExperimentConfig, Recorder, run_pieces
from dbc_lite.guides import DiffusionGuide
from dbc_book.experiments.differences import difference_curve, paired_claims
from dbc_book.experiments.paired_studies import PROTOCOL, MazePairConfig, _demonstrations
from dbc_book.authors_ddpm import ACTION_INPUTS, authors_maze_guide
from dbc_lite.stacked_training import Member, train_policies_batched
from dbc_lite.core.policy import train_policy
from dbc_book.registry import (MAZE, TaskEntry, Training, dm_architecture_name,
                               evaluate_method, lam_in_force, train_and_evaluate)
from dbc_lite.validate import InputError

NAME = "authors_settings"
# How a part trains beside its guide (``Part.extra``): ``lr``, the authors' learning
# rate at the book's length (b2); ``pipeline``, their own loop (d).
AUTHORS_RATE = {"lr": AUTHORS_TASKS["maze"].lr}
AUTHORS_PIPELINE = {"pipeline": "authors"}
# The points of each budget: (name, whose DDPM guides DBC, how it trains).
PARTS: dict[str, tuple[tuple[str, str, dict], ...]] = {
    "smoke": (("a", "ours", {}), ("b", "theirs", {})),
    "book": (("a", "ours", {}), ("b", "theirs", {}), ("b2", "theirs", AUTHORS_RATE)),
    "paper": (("c", "theirs", {}), ("c2", "ours", {}), ("d", "theirs", AUTHORS_PIPELINE))}
# The parts with seeds of their own (else the configuration's).
PART_SEEDS = {"d": SEEDS["authors_pipeline"]}
GUIDES = {"ours": "the authors' DDPM architecture, trained here",
          "theirs": "the authors' maze_ddpm.pt"}
CLAIM = "DBC > BC, the authors' λ and DDPM"
AUTHORS_LENGTH = "the authors' training length"  # how the rows' variant of c ends
RATE_NOTE = "at the authors' learning rate"
PIPELINE_NOTE = "their optimizer, initialization and minibatches"


@dataclass(frozen=True)
class AuthorsSettingsConfig(ExperimentConfig):
    """BC against DBC on MAZE with the authors' λ and DDPM (module docstring).

    Attributes:
        task: MAZE under the authors' protocol with their λ (30) and DDPM architecture.
        seeds: ``None``, the budget's (at book and paper, those of
            :data:`dbc_book.seeds.SEEDS`).
        guide_actions: how ``maze_ddpm.pt`` is fed actions (``"standardized"`` or ``"raw"``).
    """

    SEEDS: ClassVar[dict[str, tuple[int, ...]]] = SEEDS["authors_settings"]

    task: TaskEntry = MAZE.under(PROTOCOL).with_authors_settings()
    seeds: tuple[int, ...] | None = None
    guide_actions: str = "standardized"
    protocol: int = 1

    def __post_init__(self):
        validate.seeds(self.seeds, "seeds")
        if self.guide_actions not in ACTION_INPUTS:
            raise InputError(f"guide_actions must be one of {ACTION_INPUTS}, got "
                             f"{self.guide_actions!r}")
        if self.budget.name not in PARTS:
            raise InputError(f"{NAME} has no parts for the budget {self.budget.name!r}; "
                             f"it runs at {sorted(PARTS)}")

    @classmethod
    def from_budget(cls, budget: Budget):
        return cls(budget, seeds=cls.SEEDS.get(budget.name))

    def points(self) -> list["Part"]:
        """The parts the budget runs, in order (:data:`PARTS`)."""
        return [Part(name, self.task, part_variant(self.task, self.budget, guide, extra),
                     guide, self._seeds_of(name), self.budget, dict(extra))
                for name, guide, extra in PARTS[self.budget.name]]

    def _seeds_of(self, part: str) -> tuple[int, ...]:
        own = PART_SEEDS.get(part, {}).get(self.budget.name)
        return own or self.seeds or self.budget.seeds


@dataclass(frozen=True)
class Part:
    """One part: its name (``--point``), the task entry, the rows' variant (which λ, which
    DDPM, which budget), whose DDPM guides DBC (``"ours"``, ``"theirs"``), the seeds and
    the budget it trains at."""

    name: str
    task: TaskEntry
    variant: str
    guide: str
    seeds: tuple[int, ...]
    budget: Budget
    extra: dict = field(default_factory=dict)


def part_variant(task: TaskEntry, budget: Budget, guide: str, extra: dict | None = None
                 ) -> str:
    """The rows' variant: whose λ, which DDPM, which training length and (``extra``)
    which learning rate or loop, in words."""
    lam = lam_in_force(task, budget)[0]
    length = (AUTHORS_LENGTH if budget.benchmark.for_task(task.id) is not None
              else f"the {budget.name} budget's training")
    if (extra or {}).get("lr") is not None:
        length += f" {RATE_NOTE} ({extra['lr']:g})"
    if (extra or {}).get("pipeline") == "authors":
        length += f", {PIPELINE_NOTE}"
    return f"λ = {lam:g} (the authors'), {GUIDES[guide]}, {length}"


def point_keys(config: AuthorsSettingsConfig) -> dict[str, tuple[str, str]]:
    """The parts (``--point``): name -> (task, variant) of their rows."""
    return {p.name: (p.task.id, p.variant) for p in config.points()}


def pieces(config: AuthorsSettingsConfig, points: list[str] | None = None
           ) -> list[tuple[str, int]]:
    """The independent pieces of a run: (part, seed), in the run's order."""
    return [(p.name, seed) for p in config.points() if points is None or p.name in points
            for seed in p.seeds]


def rows_of_piece(config: AuthorsSettingsConfig, piece: tuple[str, int]) -> dict:
    """The rows of a piece (part, seed): its part's variant and its seed (a piece trains
    its seed alone, so a run with more seeds takes a stored run's pieces)."""
    name, seed = piece
    return {"variant": point_keys(config)[name][1], "seed": seed}


def _train_theirs(part: Part, method: str, demos, seed: int, guide_actions: str,
                  progress: bool):
    """BC, or DBC (Eq. 6) guided by ``maze_ddpm.pt``, at the part's budget: the
    registry's settings (:class:`dbc_book.registry.Training`), the authors' model in place
    of a fitted one, the part's learning rate (``extra["lr"]``) and loop (the book's, or
    with ``extra["pipeline"] == "authors"``
    :func:`dbc_book.authors_training.train_policy_as_authors`); then Table 1's evaluation.
    Returns the policy and its metrics."""
    task, budget = part.task, part.budget
    t = Training.of(task, budget)
    train = (train_policy_as_authors if part.extra.get("pipeline") == "authors"
             else train_policy)
    t0 = time.perf_counter()
    guide = (authors_maze_guide(demos, task.rules.d4rl_offset, guide_actions)
             if method == "DBC" else None)
    policy = train(demos, t.steps, part.extra.get("lr", t.lr), guide=guide,
                   lam=t.lam if method == "DBC" else 0.0, width=t.policy.width,
                   depth=t.policy.depth, batch_size=budget.batch_size, seed=seed,
                   progress=progress, min_std=task.min_std)[0]
    train_seconds = time.perf_counter() - t0
    metrics = evaluate_method(policy, task, task.episodes(budget), seed)
    return policy, {**metrics, "train_seconds": train_seconds}


def run_piece(config: AuthorsSettingsConfig, piece: tuple[str, int], rec: Recorder) -> None:
    """One piece of :func:`pieces`: BC and DBC of one part and seed, recorded into ``rec``
    with the λ, the policy steps and (ours) the DDPM steps they trained with."""
    name, seed = piece
    part = next(p for p in config.points() if p.name == name)
    task, budget = part.task, part.budget
    demos = _demonstrations(task, budget, rec.progress)
    t = Training.of(task, budget)
    for method in ("BC", "DBC"):
        if part.guide == "theirs" and (method == "DBC" or part.extra):
            model, metrics = _train_theirs(part, method, demos, seed, config.guide_actions,
                                           rec.progress)
        else:
            model, metrics = train_and_evaluate(method, task, demos, budget, seed,
                                                rec.progress)
        own = {"policy_steps": t.steps, **({"policy_lr": part.extra["lr"]}
                                           if "lr" in part.extra else {})}
        if method == "DBC":
            own["lam"] = t.lam
            if part.guide == "ours":
                own["dm_steps"] = t.dm_steps
        rec.keep(model, task.id, method, part.variant, seed)
        rec.add(task.id, method, part.variant, seed, {**metrics, **own},
                skip=("eval_seconds",))
        rec.run(task=task.id, method=method, variant=part.variant, seed=seed,
                train_seconds=metrics["train_seconds"], eval_seconds=metrics["eval_seconds"])
        rec.say(f"{NAME} {part.name:>2} {method:>4} seed {seed}: success "
                f"{metrics['success_rate']:5.1f}%  train {metrics['train_seconds']:7.1f}s")


def run_authors_settings(config: AuthorsSettingsConfig, progress: bool = True,
                         points: list[str] | None = None) -> tuple[pd.DataFrame, list[dict]]:
    """BC and DBC at each part (``points``: their names; ``None``: all)."""
    return run_pieces(NAME, run_piece, config, pieces(config, points), progress)


def differences(df: pd.DataFrame) -> pd.DataFrame:
    """DBC − BC per part by the book's rule (:func:`dbc_book.stats.decide`), as
    :func:`dbc_book.experiments.differences.difference_curve` gives it."""
    return difference_curve(df, "policy_steps")


def claims(df: pd.DataFrame) -> pd.DataFrame:
    """Table 1's MAZE claim DBC > BC at each part, by the rule, the paper's numbers
    beside it (which the authors measured at their settings, 3 seeds)."""
    theirs = f"{paper_numbers.TABLE1[('DBC', 'maze')][0]:.2f} vs {paper_numbers.TABLE1[('BC', 'maze')][0]:.2f}"
    table = paired_claims(df, lambda task, variant: f"{CLAIM}: {in_words(variant)}",
                          lambda t, v: theirs)
    table["point"] = table["point"].map(in_words)  # the stored variant, in a reader's words
    return table



def guide_comparison(df: pd.DataFrame) -> pd.DataFrame:
    """DBC guided by the authors' ``maze_ddpm.pt`` against DBC guided by the DDPM trained
    here, seed by seed, where both parts of a budget are stored ((b) against (a), (c)
    against (c2)), by the rule: how much of DBC − BC is our DDPM's training. No paper
    column: the paper runs their model only."""
    from dbc_book.stats import Claim, claims_table, seed_values

    theirs = [v for v in dict.fromkeys(df.variant) if GUIDES["theirs"] in v]
    ours = [v for v in dict.fromkeys(df.variant) if GUIDES["ours"] in v]
    pairs = [(t, o) for t in theirs for o in ours
             if t.split(GUIDES["theirs"])[1] == o.split(GUIDES["ours"])[1]]
    return claims_table([
        Claim("DBC with maze_ddpm.pt > DBC with our DDPM"
              + in_words(t.split(GUIDES["theirs"])[1]), "—",
              seed_values(df, method="DBC", variant=t),
              seed_values(df, method="DBC", variant=o)) for t, o in pairs])


def _variant_of(df: pd.DataFrame, part: str) -> str | None:
    """The variant of part ``part``'s rows in ``df`` (parts b, b2, c, d, guided by
    ``maze_ddpm.pt``), or ``None`` where they are not stored."""
    def is_part(v: str) -> bool:
        if GUIDES["theirs"] not in v:
            return False
        return {"b": RATE_NOTE not in v and not v.endswith(AUTHORS_LENGTH) and
                PIPELINE_NOTE not in v, "b2": RATE_NOTE in v, "c": v.endswith(AUTHORS_LENGTH),
                "d": PIPELINE_NOTE in v}[part]
    found = [v for v in dict.fromkeys(df.variant) if is_part(v)]
    return found[0] if found else None


def compare_parts(first: tuple[pd.DataFrame, str], second: tuple[pd.DataFrame, str],
                  what: str) -> pd.DataFrame:
    """Part ``first`` against part ``second`` (each ``(rows, part name)``), seed by seed
    over the seeds both ran (a seed runs the same evaluation episodes in both), by the
    rule: DBC − BC, then DBC and BC on their own, each claimed ``"<side>: <what>"``.
    Empty unless both parts are stored."""
    from dbc_book.stats import Claim, claims_table, seed_values

    variants = [_variant_of(df, part) for df, part in (first, second)]
    if None in variants:
        return pd.DataFrame()
    sides = []
    for (df, _), variant in zip((first, second), variants):
        dbc, bc = (seed_values(df, method=m, variant=variant) for m in ("DBC", "BC"))
        sides.append({"DBC − BC": dbc - bc, "DBC": dbc, "BC": bc})
    seeds = sorted(set(sides[0]["BC"].index) & set(sides[1]["BC"].index))
    return claims_table([Claim(f"{side}: {what}", "—", sides[0][side].loc[seeds],
                               sides[1][side].loc[seeds]) for side in ("DBC − BC", "DBC", "BC")])


def length_comparison(book: pd.DataFrame, paper_rows: pd.DataFrame) -> pd.DataFrame:
    """The authors' training length and rate against the book budget's, both guided by
    ``maze_ddpm.pt``: (c) against (b), by :func:`compare_parts`."""
    return compare_parts((paper_rows, "c"), (book, "b"),
                         "the authors' training length > the full budget's")


def rate_comparisons(book: pd.DataFrame, paper_rows: pd.DataFrame) -> pd.DataFrame:
    """Which of the two changes from (b) to (c) moves DBC − BC: the learning rate alone,
    (b2) against (b) at the book's length, and the length alone, (c) against (b2) at the
    authors' rate, by :func:`compare_parts`; the rows of both that are stored."""
    tables = [compare_parts((book, "b2"), (book, "b"),
                            "the authors' learning rate > the book's, at the book's length"),
              compare_parts((paper_rows, "c"), (book, "b2"),
                            "the authors' length > the book's, at the authors' rate")]
    tables = [t for t in tables if not t.empty]
    return pd.concat(tables, ignore_index=True) if tables else pd.DataFrame()


def pipeline_comparison(paper_rows: pd.DataFrame) -> pd.DataFrame:
    """The authors' own loop against the book's at their settings: (d) against (c), by
    :func:`compare_parts` (their optimizer, initialization and minibatches)."""
    return compare_parts((paper_rows, "d"), (paper_rows, "c"),
                         "the authors' own loop > the book's, at their settings")


def claim_text(budget_name: str, part: str) -> str:
    """The text of part ``part``'s row in :func:`claims` at the budget ``budget_name``
    (the page "Claims" finds its rows by it)."""
    from dbc_book.budget import get_budget  # budgets are data: no cost at import

    config = AuthorsSettingsConfig.from_budget(get_budget(budget_name))
    variant = next(p.variant for p in config.points() if p.name == part)
    return f"{CLAIM}: {in_words(variant)}"


def architecture_of(config: AuthorsSettingsConfig) -> str:
    """The DDPM architecture of the parts trained here, in words (for tables)."""
    return dm_architecture_name(config.task.dm_architecture)


# ------------------------------------------- Table 3 under the authors' MAZE protocol


@dataclass(frozen=True)
class LambdaAuthorsConfig(ExperimentConfig):
    """Chapter "Ablations"' λ study on ``maze.pt`` under the authors' MAZE protocol: BC
    (λ = 0) and DBC at each of ``lambdas`` (Table 3's grid and the authors' 30), the
    book's DDPM and training (Table 1's MAZE cell at the budget), 5 seeds at book and
    paper (``None``: the budget's)."""

    SEEDS: ClassVar[dict[str, tuple[int, ...]]] = SEEDS["study"]

    # Its λ is the grid's, each row names its own (not the entry's λ).
    task: TaskEntry = field(default=MAZE.under(PROTOCOL), metadata={"dbc_settings": False})
    lambdas: tuple[float, ...] = (*LAMBDAS, MAZE.authors_lam)
    seeds: tuple[int, ...] | None = None
    trainer: str = "train_policies_batched"
    protocol: int = 1

    def __post_init__(self):
        validate.seeds(self.seeds, "seeds")
        if not self.lambdas or any(isinstance(v, bool) or not isinstance(v, (int, float))
                                   or not v > 0 for v in self.lambdas):
            raise InputError(f"lambdas must be λ values > 0 (λ = 0 is BC, always run), "
                             f"got {self.lambdas!r}")

    @classmethod
    def from_budget(cls, budget: Budget):
        return cls(budget, seeds=cls.SEEDS.get(budget.name))


def study_seed_pieces(config) -> list[int]:
    """The pieces of ``lambda_authors_protocol`` and ``normalization_authors_protocol``:
    their seeds (5 at book and paper)."""
    return list(config.seeds or config.budget.seeds)


def run_lambda_piece(config: LambdaAuthorsConfig, seed: int, rec: Recorder) -> None:
    """One seed: the book's DDPM fit from the seed as Table 1's DBC fits it, then BC and
    DBC at every λ trained stacked (:func:`dbc_lite.stacked_training.train_policies_batched`: the
    same initialization, minibatches and noise), each evaluated on the seed's episodes.
    Rows: BC as ``λ=0``, DBC as ``λ=<value>`` (the rows of chapter "Ablations")."""
    task, budget = config.task, config.budget
    demos, t, guide = _fit_book_ddpm(task, budget, seed, rec)
    members = [Member(seed, 0.0), *(Member(seed, float(lam)) for lam in config.lambdas)]
    t0 = time.perf_counter()
    policies, _ = train_policies_batched(demos, t.steps, t.lr, members, guide=guide,
                                         batch_size=budget.batch_size, width=t.policy.width,
                                         depth=t.policy.depth, progress=rec.progress)
    seconds = (time.perf_counter() - t0) / len(policies)
    for m, policy in zip(members, policies):
        _record_policy(rec, policy, task, budget, "BC" if m.lam == 0 else "DBC",
                       f"λ={m.lam:g}", seed, seconds)


def _fit_book_ddpm(task: TaskEntry, budget: Budget, seed: int, rec: Recorder):
    """The task's demonstrations, its Table 1 training settings, and the book's DDPM fit
    from ``seed`` on them as Table 1's DBC fits it (its fit recorded as a run)."""
    demos = _demonstrations(task, budget, rec.progress)
    t = Training.of(task, budget)
    states, actions, _, _ = normalized_pairs(demos, task.min_std)
    t0 = time.perf_counter()
    guide = DiffusionGuide(states.shape[1], actions.shape[1], t.dm_width,
                           depth=embedded_layers(task.dm.depth, task.dm_architecture))
    guide.fit(states, actions, t.dm_steps, t.dm_lr, budget.batch_size, seed, rec.progress)
    rec.run(method="DM", seed=seed, fit_seconds=time.perf_counter() - t0)
    return demos, t, guide


def _record_policy(rec: Recorder, policy, task: TaskEntry, budget: Budget, method: str,
                   variant: str, seed: int, train_seconds: float, **extra: float) -> None:
    """Evaluate a policy as Table 1's cell of ``task`` does and record its metrics, its
    training seconds and ``extra`` (the reruns under the authors' protocol)."""
    metrics = evaluate_method(policy, task, task.episodes(budget), seed)
    rec.keep(policy, task.id, method, variant, seed)
    rec.add(task.id, method, variant, seed,
            {**metrics, "train_seconds": train_seconds, **extra}, skip=("eval_seconds",))
    rec.run(task=task.id, method=method, variant=variant, seed=seed,
            train_seconds=train_seconds, eval_seconds=metrics["eval_seconds"])
    rec.say(f"{rec.experiment} {method} {variant} seed {seed}: success "
            f"{metrics['success_rate']:5.1f}%")


def run_lambda_authors(config: LambdaAuthorsConfig, progress: bool = True
                       ) -> tuple[pd.DataFrame, list[dict]]:
    """Every seed of :func:`run_lambda_piece`, one after another."""
    return run_pieces("lambda_authors_protocol", run_lambda_piece, config,
                      study_seed_pieces(config), progress)


# ----------------------------- Section 5.6.2 under the authors' MAZE protocol


@dataclass(frozen=True)
class NormalizationAuthorsConfig(MazePairConfig):
    """Chapter "Ablations"' normalization study on ``maze.pt`` under the authors' MAZE
    protocol: DBC with L_DM (Eq. 5) against DBC with L_agent alone, at Table 1's MAZE
    settings for the budget (its λ, the book's DDPM fit once per seed and shared by both
    losses), 5 seeds at book and paper (``None``: the budget's)."""

    losses: tuple[str, ...] = NORMALIZATION_LOSSES
    trainer: str = "train_policy"


def run_normalization_piece(config: NormalizationAuthorsConfig, seed: int,
                            rec: Recorder) -> None:
    """One seed: the book's DDPM fit from the seed as Table 1's DBC fits it, then DBC
    trained with each loss on that frozen model from the same seed (the same
    initialization, minibatches and noise: :func:`train_policy` one after the other),
    each evaluated on the seed's episodes. Rows: ``DBC`` and ``DBC, unnormalized`` with
    the variants of chapter "Ablations"' rows, and each policy's final L_BC."""
    task, budget = config.task, config.budget
    demos, t, normalized = _fit_book_ddpm(task, budget, seed, rec)
    unnormalized = DiffusionGuide(normalized.obs_dim, normalized.action_dim,
                                  normalized.width, normalized.depth, normalized=False)
    unnormalized.ddpm = normalized.ddpm  # the same frozen model: only the loss differs
    for (method, guide), loss in zip((("DBC", normalized),
                                      ("DBC, unnormalized", unnormalized)), config.losses):
        t0 = time.perf_counter()
        policy, history = train_policy(demos, t.steps, t.lr, guide=guide, lam=t.lam,
                                       width=t.policy.width, depth=t.policy.depth,
                                       batch_size=budget.batch_size, seed=seed,
                                       progress=rec.progress, min_std=task.min_std)
        seconds = time.perf_counter() - t0
        tail = max(1, len(history["bc_loss"]) // 20)
        _record_policy(rec, policy, task, budget, method, f"{loss}, λ={t.lam:g}", seed,
                       seconds, final_bc_loss=float(sum(history["bc_loss"][-tail:]) / tail))


def run_normalization_authors(config: NormalizationAuthorsConfig, progress: bool = True
                              ) -> tuple[pd.DataFrame, list[dict]]:
    """Every seed of :func:`run_normalization_piece`, one after another."""
    return run_pieces("normalization_authors_protocol", run_normalization_piece, config,
                      study_seed_pieces(config), progress)
