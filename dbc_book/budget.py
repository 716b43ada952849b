"""Budgets: how much compute an experiment spends (book chapter "Introduction").

Three budgets share one code path:

* ``smoke``: CI and tests. Proves that everything runs end to end, in seconds.
* ``book`` (default): a reader on a laptop. Enough steps, seeds and episodes for a
  chapter's claim to be visible, in minutes on 2 CPU cores.
* ``paper``: the authors' hyperparameters (their configuration files), meant for a GPU: at
  this budget the networks train on CUDA where torch sees one, on the CPU otherwise
  (:mod:`dbc_lite.device`; ``reproduce --device`` or ``DBC_LITE_DEVICE`` chooses).

The budget is read from the ``DBC_LITE_BUDGET`` environment variable.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass, field
from typing import Mapping

# The budget's variable, read here and by the device default (dbc_lite.device).
from dbc_lite.device import BUDGET_ENV_VAR as ENV_VAR
from dbc_lite.task_settings import AUTHORS_TASKS, MAZE, NetSize, TaskSizes
from dbc_book.seeds import SEEDS

# The budget whose stored results the rendered book shows (chapters, the page "Claims").
STORED_BUDGET = "book"
# The budgets' names for readers: the code's names (smoke, book, paper) stay in the
# commands and variables a reader types, never in what a page says.
READER_NAMES = {"smoke": "the quick check", "book": "the full budget",
                "paper": "the authors' settings"}


def reader_name(budget_name: str) -> str:
    """The name a page gives the budget ``budget_name`` (:data:`READER_NAMES`)."""
    return READER_NAMES.get(budget_name, budget_name)


def in_words(text: str) -> str:
    """``text`` (a stored variant such as "..., the book budget's training") with each
    budget by its reader's name: the stored rows keep the code's, which their
    configuration hashes fix."""
    for name in READER_NAMES:
        text = text.replace(f"the {name} budget's", f"{reader_name(name)}'s")
    return text


@dataclass(frozen=True)
class BenchmarkSizes:
    """How much the Table 1 experiments spend (book chapter "The benchmark"); the same
    for every task, except evaluation episodes, which a task may override
    (:mod:`dbc_book.registry`).

    Attributes:
        steps: gradient steps of every method's policy or model.
        dm_steps: gradient steps of DBC's diffusion model.
        lr: initial Adam learning rate of every method, decayed linearly to 0.
        fetch_transitions: pairs of the scripted Fetch experts' demonstrations (whole
            episodes).
        eval_episodes: evaluation episodes per seed.
        dm_width_cap: caps the DBC guide's width on a CPU (the authors' 1024 is for a GPU).
        baseline: Diffusion Policy's network.
        ibc: Implicit BC's energy network, smaller on a CPU because every training step
            scores 1 + K candidates per pair (K = 256 outside MAZE).
        ibc_samples: samples of Implicit BC's search per action (each action scores 4 x
            this; 1,000 in a PyTorch port of the original, 16,384 in the original).
        tasks: per task id, BC's and DBC's settings where they follow the authors'
            configuration per task (:class:`TaskSizes`; the ``paper`` budget); ``None``
            elsewhere, and then left out of configurations.
    """

    steps: int
    dm_steps: int
    lr: float
    fetch_transitions: int
    eval_episodes: int
    dm_width_cap: int
    baseline: NetSize
    ibc: NetSize
    ibc_samples: int
    tasks: Mapping[str, TaskSizes] | None = field(default=None,
                                                   metadata={"omit_default": True})

    def for_task(self, task_id: str) -> TaskSizes | None:
        """The task's own settings at this budget, or ``None`` (the sizes above apply)."""
        return (self.tasks or {}).get(task_id)


@dataclass(frozen=True)
class Budget:
    """Step counts, seeds and episode counts for the experiments of the book.

    Attributes:
        name: ``smoke``, ``book`` or ``paper``.
        seeds: training seeds; the paper uses 1, 2, 3.
        eval_episodes: evaluation episodes per seed (the paper: 100).
        demo_episodes: expert episodes collected for MAZE (the paper: 100).
        dm_steps: gradient steps of the diffusion model on expert pairs.
        dm_lr: Adam learning rate of the diffusion model.
        policy_steps: gradient steps of the policy (BC and DBC alike).
        policy_lr: initial Adam learning rate of the policy, decayed linearly to 0.
        benchmark: the sizes of Table 1 and the experiments built on it.
        batch_size: minibatch size of every training loop (the paper: 128).
    """

    name: str
    seeds: tuple[int, ...]
    eval_episodes: int
    demo_episodes: int
    dm_steps: int
    dm_lr: float
    policy_steps: int
    policy_lr: float
    benchmark: BenchmarkSizes
    batch_size: int = 128

    @classmethod
    def from_dict(cls, d: Mapping) -> "Budget":
        """The budget a stored configuration records (its ``budget``, as
        :func:`dbc_book.results.config_dict` writes it).

        Raises:
            ValueError: a record that is not a budget of this code's fields.
        """
        try:
            bench = dict(d["benchmark"])
            tasks = bench.pop("tasks", None)
            bench.update(baseline=NetSize(**bench["baseline"]), ibc=NetSize(**bench["ibc"]))
            if tasks is not None:
                bench["tasks"] = {k: TaskSizes(**{**v, "policy": NetSize(**v["policy"])})
                                  for k, v in tasks.items()}
            return cls(**{**d, "seeds": tuple(d["seeds"]),
                          "benchmark": BenchmarkSizes(**bench)})
        except (KeyError, TypeError) as e:
            raise ValueError(f"not a budget of this code's fields: {e}") from None

    @property
    def reader_name(self) -> str:
        """The budget as a page names it (:data:`READER_NAMES`)."""
        return reader_name(self.name)

    def to_dict(self) -> dict:
        """The budget as a plain dict (for provenance files and configuration hashes)."""
        d = dataclasses.asdict(self)
        d["seeds"] = list(self.seeds)
        if self.benchmark.tasks is None:  # as configurations leave it out (opt-in field)
            del d["benchmark"]["tasks"]
        return d


_BOOK, _AUTHORS = MAZE.training, AUTHORS_TASKS["maze"]
BUDGETS: dict[str, Budget] = {
    # The smoke budget's sizes may shrink without rerunning a stored result: see
    # dbc_book.reproduction.repin (the references it checks were made at 300 steps and
    # 10 episodes, and Table 1's at 100 steps and 4 episodes, until December 2026).
    "smoke": Budget("smoke", seeds=SEEDS["budget"]["smoke"], eval_episodes=5,
                    demo_episodes=20, dm_steps=150, dm_lr=1e-3, policy_steps=150,
                    policy_lr=1e-3, benchmark=BenchmarkSizes(
                        steps=50, dm_steps=50, lr=1e-3, fetch_transitions=200,
                        eval_episodes=2, dm_width_cap=128, baseline=NetSize(128, 2),
                        ibc=NetSize(64, 2), ibc_samples=64)),
    # the book's MAZE training (chapters 1-7), and Table 1's common sizes
    "book": Budget("book", SEEDS["budget"]["book"], _BOOK.eval_episodes, _BOOK.demo_episodes,
                   _BOOK.dm_steps, _BOOK.dm_lr, _BOOK.policy_steps, _BOOK.policy_lr,
                   BenchmarkSizes(10_000, 10_000, 1e-3, 10_000, 100, 256, NetSize(256, 3),
                                  NetSize(128, 2), 512), batch_size=_BOOK.batch_size),
    # The authors' MAZE settings (chapters 1-7): 8000 DM epochs at lr 1e-4 of
    # ceil(18525 / 128) = 145 steps, and 2000 policy epochs at lr 5e-5 of 18525 // 128 =
    # 144 steps (AUTHORS_TASKS["maze"]). Table 1's BC and DBC per task: AUTHORS_TASKS;
    # its baselines, which the authors publish no configuration for, at the sizes of
    # BenchmarkSizes.
    "paper": Budget("paper", SEEDS["budget"]["paper"], _AUTHORS.eval_episodes, 100,
                    _AUTHORS.dm_steps, _AUTHORS.dm_lr, _AUTHORS.steps, _AUTHORS.lr,
                    BenchmarkSizes(100_000, 200_000, 1e-4, 10_000, 100, 2048, NetSize(512, 3),
                                   NetSize(512, 3), 1000, tasks=AUTHORS_TASKS),
                    batch_size=_AUTHORS.batch_size),
}


def get_budget(name: str | None = None) -> Budget:
    """Return a budget by name, or the one named by ``DBC_LITE_BUDGET`` (default ``book``).

    Raises:
        ValueError: if the name is not one of ``smoke``, ``book``, ``paper``.
    """
    if isinstance(name, Budget):
        return name
    if name is None:
        name = os.environ.get(ENV_VAR, "book")
    if name not in BUDGETS:
        raise ValueError(
            f"unknown budget {name!r} (from {ENV_VAR} or the caller); "
            f"choose one of {sorted(BUDGETS)}"
        )
    return BUDGETS[name]

