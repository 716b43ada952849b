"""Tasks and methods, one entry each (book chapter "The benchmark").

A task entry holds what an experiment needs of a task: its demonstrations, its evaluator,
the authors' policy size and λ for it, the DBC guide's size, Implicit BC's counter-examples
and any evaluation episodes that differ from the budget's. A method entry holds its train
function. Adding a task or a method to Table 1 is one entry here; nothing else branches on
their names. The experiments above (:mod:`dbc_book.experiments`) read their settings from
these entries, so that each setting has one home (MAZE's policy size and λ = 5 among them).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field
from typing import Callable, Mapping

from dbc_lite.baselines import train_diffusion_policy, train_ibc
from dbc_book.budget import Budget
from dbc_book.seeds import DATA_SEEDS
from dbc_lite.core.demonstrations import Demonstrations, normalized_pairs
from dbc_lite.data import load_official
from dbc_lite.core.diffusion import AUTHORS_ARCHITECTURE, embedded_layers
from dbc_lite.envs import get_task
from dbc_lite.evaluation import evaluate
from dbc_lite.evaluation import evaluate_task
from dbc_lite.experts import collect_fetch
from dbc_lite.guides import DiffusionGuide
from dbc_lite.core.policy import train_policy
from dbc_lite.protocols import LEGACY, FetchProtocol, MazeProtocol, get_protocol
from dbc_lite.task_settings import AUTHORS_TASKS, SETTINGS, NetSize

FETCH_DATA_SEED = DATA_SEEDS["fetch"]


def _authors_data(task: "TaskEntry", budget: Budget, progress: bool) -> Demonstrations:
    offset = task.rules.d4rl_offset if isinstance(task.rules, MazeProtocol) else 0.0
    return load_official(task.id, d4rl_offset=offset)


def _fetch_data(task: "TaskEntry", budget: Budget, progress: bool) -> Demonstrations:
    rules = task.rules
    demos = collect_fetch(task.id, budget.benchmark.fetch_transitions, seed=FETCH_DATA_SEED,
                          progress=progress, data=rules.data)
    if rules.observation.view == "full":
        return demos
    return Demonstrations(rules.observation.project(demos.obs), demos.actions,
                          demos.episode_ends)


def _success_rate(act, task: "TaskEntry", n_episodes: int, seed: int):
    rules = None if task.protocol is None else task.rules
    result = evaluate(act, task.id, n_episodes, seed=seed, rules=rules)
    return result.success_rate, result


def _task_metric(act, task: "TaskEntry", n_episodes: int, seed: int):
    rules = task.rules
    if rules is None:  # WALKER
        result = evaluate_task(act, task.id, n_episodes, seed=seed)
    else:
        result = evaluate_task(act, task.id, n_episodes, seed=seed,
                               evaluation=rules.evaluation, view=rules.observation.project)
    return result.value, result


@dataclass(frozen=True)
class TaskEntry:
    """One task of Table 1.

    Attributes:
        id: the task id of :func:`dbc_lite.envs.get_task`.
        data: where its demonstrations come from, in words (the ``variant`` of its rows).
        policy: the authors' policy size for it (BC and DBC).
        dm: the DBC guide's ε-network (its width capped by the budget on a CPU).
        lam: the book's λ for it: what the ``smoke`` and ``book`` budgets train DBC with
            (:func:`lam_in_force`). MAZE's 5 is the book's choice, the paper's best in
            Table 3, not the authors' configuration (30, :attr:`authors_lam`); elsewhere
            it equals the authors' (FETCHPUSH takes FETCHPICK's).
        n_counter: Implicit BC's counter-examples per expert pair.
        eval_episodes: evaluation episodes per budget name where they differ from the
            budget's ``benchmark.eval_episodes``.
        protocol: the task's protocol (:mod:`dbc_lite.protocols`); ``None`` is
            ``"dbc-lite-v1"``, the book's first protocol, and is left out of
            configurations so that their hashes stay those of the stored results.
        dm_architecture: the ε-network this entry trains: ``None``, the book's own (``dm.depth``
            hidden layers, each with a step embedding), or ``"authors"`` (their
            ``MLPDiffusion(depth=dm.depth)``: step embeddings after ``dm.depth − 1`` hidden
            layers, :func:`dbc_lite.core.diffusion.embedded_layers`), the authors' choice
            (:data:`AUTHORS_DM_ARCHITECTURE`).
        demonstrations: ``(entry, budget, progress) -> Demonstrations``.
        evaluator: ``(act, entry, n_episodes, seed) -> (metric value, result)``.
    """

    id: str
    data: str
    policy: NetSize
    dm: NetSize
    lam: float
    n_counter: int
    eval_episodes: Mapping[str, int] = field(default_factory=dict)
    protocol: FetchProtocol | MazeProtocol | None = field(
        default=None, metadata={"omit_default": True})
    dm_architecture: str | None = field(default=None, metadata={"omit_default": True})
    demonstrations: Callable = field(default=_authors_data, metadata={"config": False})
    evaluator: Callable = field(default=_task_metric, metadata={"config": False})

    @property
    def authors_lam(self) -> float:
        """The authors' λ for this task: ``coeff`` of their ``configs/<task>/dbc.yaml``
        (NTURobotLearningLab/DBC), read from the one table of their per-task settings,
        :data:`dbc_lite.task_settings.AUTHORS_TASKS` (MAZE: 30; the book's :attr:`lam` is 5)."""
        return AUTHORS_TASKS[self.id].lam

    def with_authors_settings(self) -> "TaskEntry":
        """This entry with the authors' λ (:attr:`authors_lam`) and their DDPM
        architecture (:data:`AUTHORS_DM_ARCHITECTURE`) in place of the book's (chapter
        "DBC": does DBC beat BC with the authors' own settings?). Its configuration hashes
        differently from the book's entry."""
        return dataclasses.replace(self, lam=self.authors_lam,
                                   dm_architecture=AUTHORS_DM_ARCHITECTURE)

    @property
    def official_dataset(self) -> str | None:
        """The authors' dataset its demonstrations are read from (``maze``, ``walker``),
        or ``None`` for demonstrations collected here."""
        return self.id if self.demonstrations is _authors_data else None

    def episodes(self, budget: Budget) -> int:
        """Evaluation episodes per seed of this task at ``budget``."""
        own = budget.benchmark.for_task(self.id)
        if own is not None:
            return own.eval_episodes
        return self.eval_episodes.get(budget.name, budget.benchmark.eval_episodes)

    @property
    def rules(self):
        """The protocol in force: :attr:`protocol`, or the task's ``"dbc-lite-v1"``."""
        return self.protocol if self.protocol is not None else get_protocol(self.id, LEGACY)

    @property
    def min_std(self) -> float | None:
        """The normalizer's threshold of the protocol's observation (Fetch tasks)."""
        rules = self.rules
        return rules.observation.min_std if isinstance(rules, FetchProtocol) else None

    def load_demonstrations(self, budget: Budget, progress: bool = False) -> Demonstrations:
        """The task's demonstrations under its protocol."""
        return self.demonstrations(self, budget, progress)

    def under(self, protocol: str | FetchProtocol | MazeProtocol) -> "TaskEntry":
        """This entry under another protocol (a name of :data:`dbc_lite.protocols.PROTOCOLS`
        or a protocol); ``"dbc-lite-v1"`` gives the entry as stored results hash it."""
        if isinstance(protocol, str):
            protocol = None if protocol == LEGACY else get_protocol(self.id, protocol)
        return dataclasses.replace(self, protocol=protocol)

    def settings(self) -> dict:
        """The entry's numbers, without its functions (for configurations)."""
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)
                if f.metadata.get("config", True)}


def _entry(task_id: str, data: str, **functions) -> TaskEntry:
    """A task's entry, its numbers from the one table of settings
    (:data:`dbc_lite.task_settings.SETTINGS`): the authors' policy, the book's ε-network
    and λ, Implicit BC's counter-examples and the book's evaluation episodes."""
    s = SETTINGS[task_id]
    episodes = {} if s.eval_episodes is None else {"smoke": 2, "book": s.eval_episodes}
    return TaskEntry(task_id, data, s.policy, s.dm, s.lam, s.n_counter, episodes, **functions)


_FETCH = {"data": "scripted expert", "demonstrations": _fetch_data}
TASKS: dict[str, TaskEntry] = {
    "maze": _entry("maze", "authors' maze.pt", evaluator=_success_rate),
    "fetch_pick": _entry("fetch_pick", **_FETCH),
    "fetch_push": _entry("fetch_push", **_FETCH),
    "walker": _entry("walker", "authors' walker.pt"),
}
# MAZE's settings are also those of every MAZE experiment of the book (chapters 1-7):
# its policy (256 x 3), its DDPM (width 128, the book's architecture) and the book's
# λ = 5, the paper's best (Table 3). The authors' own λ (30, configs/maze/dbc.yaml) and
# DDPM architecture are named apart: MAZE.authors_lam, AUTHORS_DM_ARCHITECTURE, and
# MAZE.with_authors_settings() gives the entry with both.
MAZE = TASKS["maze"]
# The authors' ε-network, their dbc/ddpm.py MLPDiffusion (dbc_lite.core.diffusion.embedded_layers);
# the book's is None (TaskEntry.dm_architecture's default, left out of stored hashes).
AUTHORS_DM_ARCHITECTURE = AUTHORS_ARCHITECTURE

LAM_SOURCES = {"book": "the book's λ (TaskEntry.lam)",
               "authors": "the authors' λ (their configs/<task>/dbc.yaml coeff)"}


def lam_in_force(task: "TaskEntry", budget: Budget) -> tuple[float, str]:
    """The λ that the registry's DBC trains ``task`` with at ``budget``, and whose it is.

    At the budgets of common sizes (smoke, book) it is the entry's :attr:`TaskEntry.lam`;
    at a budget that follows the authors per task (``paper``) their configuration's. It is
    ``"authors"`` where it equals the authors' value (:attr:`TaskEntry.authors_lam`: always
    at ``paper``, and at book outside MAZE or in :meth:`TaskEntry.with_authors_settings`),
    else ``"book"`` (:data:`LAM_SOURCES` says each in words). MAZE's Table 1 cell thus
    trains with the book's λ = 5 at ``book`` and the authors' 30 at ``paper``: a stored
    table says which (:meth:`dbc_book.experiments.Experiment.dbc_settings`)."""
    own = budget.benchmark.for_task(task.id)
    lam = task.lam if own is None else own.lam
    return lam, ("authors" if lam == task.authors_lam else "book")


def dm_architecture_name(architecture: str | None) -> str:
    """An ε-network architecture in words, for tables (``None`` is the book's)."""
    return "the authors' ε-network (MLPDiffusion)" if architecture == AUTHORS_DM_ARCHITECTURE \
        else "the book's ε-network"


@dataclass(frozen=True)
class Training:
    """BC's and DBC's settings on one task at one budget: the budget's common sizes with
    the task entry's networks and λ, or the task's own (:meth:`BenchmarkSizes.for_task`,
    the authors' configuration per task at the ``paper`` budget)."""

    steps: int
    lr: float
    dm_steps: int
    dm_lr: float
    dm_width: int
    policy: NetSize
    lam: float

    @classmethod
    def of(cls, task: "TaskEntry", budget: Budget) -> "Training":
        size, own = budget.benchmark, budget.benchmark.for_task(task.id)
        lam = lam_in_force(task, budget)[0]  # the one place that says whose λ applies
        if own is None:
            return cls(size.steps, size.lr, size.dm_steps, size.lr,
                       min(task.dm.width, size.dm_width_cap), task.policy, lam)
        return cls(own.steps, own.lr, own.dm_steps, own.dm_lr,
                   min(own.dm_width, size.dm_width_cap), own.policy, lam)


def _train_bc(task: TaskEntry, demos: Demonstrations, budget: Budget, seed: int,
              progress: bool):
    t = Training.of(task, budget)
    return train_policy(demos, t.steps, t.lr, width=t.policy.width, depth=t.policy.depth,
                        batch_size=budget.batch_size, seed=seed, progress=progress,
                        min_std=task.min_std)[0]


def _train_dbc(task: TaskEntry, demos: Demonstrations, budget: Budget, seed: int,
               progress: bool):
    t = Training.of(task, budget)
    states, actions, _, _ = normalized_pairs(demos, task.min_std)
    guide = DiffusionGuide(states.shape[1], actions.shape[1], t.dm_width,
                           depth=embedded_layers(task.dm.depth, task.dm_architecture))
    guide.fit(states, actions, t.dm_steps, t.dm_lr, budget.batch_size, seed, progress)
    return train_policy(demos, t.steps, t.lr, guide=guide, lam=t.lam,
                        width=t.policy.width, depth=t.policy.depth,
                        batch_size=budget.batch_size, seed=seed, progress=progress,
                        min_std=task.min_std)[0]


def _train_ibc(task: TaskEntry, demos: Demonstrations, budget: Budget, seed: int,
               progress: bool):
    size = budget.benchmark
    return train_ibc(demos, size.steps, size.lr, n_counter=task.n_counter,
                     n_samples=size.ibc_samples, width=size.ibc.width, depth=size.ibc.depth,
                     batch_size=budget.batch_size, seed=seed, progress=progress,
                     min_std=task.min_std)[0]


def _train_dp(task: TaskEntry, demos: Demonstrations, budget: Budget, seed: int,
              progress: bool, steps: int | None = None):
    size = budget.benchmark
    return train_diffusion_policy(demos, steps or size.steps, size.lr,
                                  width=size.baseline.width, depth=size.baseline.depth,
                                  batch_size=budget.batch_size, seed=seed, progress=progress,
                                  min_std=task.min_std)


def _train_dp_model(task: TaskEntry, demos: Demonstrations, budget: Budget, seed: int,
                    progress: bool):
    return _train_dp(task, demos, budget, seed, progress)[0]


@dataclass(frozen=True)
class MethodEntry:
    """One method of Table 1: its name in the paper, short names for the command line,
    and ``train(task, demos, budget, seed, progress) -> model`` (a model has ``act``)."""

    name: str
    aliases: tuple[str, ...]
    train: Callable


METHODS: dict[str, MethodEntry] = {
    "BC": MethodEntry("BC", ("bc",), _train_bc),
    "Implicit BC": MethodEntry("Implicit BC", ("ibc", "implicit_bc"), _train_ibc),
    "Diffusion Policy": MethodEntry("Diffusion Policy", ("dp", "diffusion_policy"),
                                    _train_dp_model),
    "DBC": MethodEntry("DBC", ("dbc",), _train_dbc),
}


def train_diffusion_policy_for(task_id: str, demos: Demonstrations, budget: Budget,
                               seed: int, steps: int, progress: bool = False):
    """Diffusion Policy as Table 1 trains it on a task, for ``steps`` steps; returns the
    model and its per-step loss (the ``dp_steps`` check of chapter "The benchmark")."""
    return _train_dp(TASKS[task_id], demos, budget, seed, progress, steps)


def resolve(tasks: list[str] | None, methods: list[str] | None
            ) -> tuple[list[str], list[str]]:
    """Check a ``--task``/``--method`` restriction; ``None`` means every entry.

    Methods may be given by name (``"Implicit BC"``) or alias (``ibc``, ``dp``...).

    Raises:
        ValueError: an unknown task or method, naming the known ones.
    """
    for t in tasks or ():
        if t not in TASKS:
            hint = (" (HANDROTATE has no expert here: see chapter 'The benchmark')"
                    if t == "hand_rotate" else "")
            raise ValueError(f"unknown benchmark task {t!r}{hint}; choose from {list(TASKS)}")
    aliases = {a: m.name for m in METHODS.values() for a in m.aliases}
    resolved = []
    for m in methods or METHODS:
        name = m if m in METHODS else aliases.get(m.lower())
        if name is None:
            raise ValueError(f"unknown method {m!r}; choose from {list(METHODS)} or "
                             f"{sorted(aliases)}")
        resolved.append(name)
    return list(tasks or TASKS), list(dict.fromkeys(resolved))


def train_method(method: str, task_id: str, demos: Demonstrations, budget: Budget,
                 seed: int, progress: bool = False):
    """Train one Table 1 method on a task's demonstrations; returns the trained model."""
    return METHODS[method].train(TASKS[task_id], demos, budget, seed, progress)


def evaluate_method(model, task: TaskEntry | str, n_episodes: int, seed: int
                    ) -> dict[str, float]:
    """Evaluate a trained model by its task's evaluator: the task's metric, episodes per
    second, mean episode length and the evaluation's seconds."""
    task = TASKS[task] if isinstance(task, str) else task
    value, result = task.evaluator(model.act, task, n_episodes, seed)
    return {get_task(task.id).metric: value,
            "episodes_per_second": result.episodes_per_second,
            "mean_episode_length": float(getattr(result, "scored_lengths",
                                                 result.lengths).mean()),
            "eval_seconds": result.seconds}


def train_and_evaluate(method: str, task: TaskEntry, demos: Demonstrations, budget: Budget,
                       seed: int, progress: bool = False):
    """One run of a Table 1 cell: the method trained from ``seed`` on the demonstrations,
    then evaluated on the task's episodes of ``seed`` (:func:`evaluate_method`); returns
    the model and its metrics, with the training's seconds (``train_seconds``). The
    experiments that compare with Table 1 (chapter "DBC", "Where DBC helps") train
    through this, so their rows are the benchmark's."""
    t0 = time.perf_counter()
    model = METHODS[method].train(task, demos, budget, seed, progress)
    train_seconds = time.perf_counter() - t0
    metrics = evaluate_method(model, task, task.episodes(budget), seed)
    return model, {**metrics, "train_seconds": train_seconds}


def demonstrations(task_id: str, budget: Budget, progress: bool = False) -> Demonstrations:
    """The demonstrations of a Table 1 task: the authors' maze.pt and walker.pt, and our
    scripted Fetch experts (``budget.benchmark.fetch_transitions`` pairs)."""
    if task_id not in TASKS:
        raise ValueError(f"no demonstrations for {task_id!r}; Table 1 tasks: {list(TASKS)}")
    return TASKS[task_id].load_demonstrations(budget, progress)
