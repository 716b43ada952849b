"""Each task's settings in one table (:data:`SETTINGS`): the authors' values, each with the
file of NTURobotLearningLab/DBC it comes from, and the book's own choices as named fields.

Every experiment, budget, notebook and the from-scratch page reads its hyperparameters here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass


@dataclass(frozen=True)
class NetSize:
    """Hidden width and number of hidden layers of an MLP."""

    width: int
    depth: int


@dataclass(frozen=True)
class TaskSizes:
    """One task's training and evaluation as the authors' configuration sets them: the
    demonstrations' pairs, BC and DBC's epochs, learning rate and policy size, the DDPM's
    epochs, learning rate and width, DBC's λ (``coeff``), evaluation episodes per seed.

    Their policy loader drops the last incomplete batch (``drop_last=True`` in
    ``rl-toolkit/rlf/algos/il/base_il.py``), their DDPM's does not (``dbc/ddpm.py``).
    """

    pairs: int
    policy_epochs: int
    lr: float
    dm_epochs: int
    dm_lr: float
    dm_width: int
    policy: NetSize
    lam: float
    eval_episodes: int
    batch_size: int = 128

    @property
    def steps(self) -> int:
        """Policy gradient steps: epochs of ``pairs // batch`` steps."""
        return self.policy_epochs * (self.pairs // self.batch_size)

    @property
    def dm_steps(self) -> int:
        """DDPM gradient steps: epochs of ``ceil(pairs / batch)`` steps."""
        return self.dm_epochs * math.ceil(self.pairs / self.batch_size)


@dataclass(frozen=True)
class BookTraining:
    """The book's training sizes for a task's chapters (MAZE: 1-7): minutes on a laptop."""

    policy_steps: int
    policy_lr: float  # decayed linearly to 0
    dm_steps: int
    dm_lr: float
    eval_episodes: int  # per seed
    demo_episodes: int  # expert episodes collected
    batch_size: int = 128


@dataclass(frozen=True)
class TaskSettings:
    """One task: the authors' values and the book's choices beside them.

    Attributes:
        authors: their configuration (:class:`TaskSizes`).
        lam: the book's λ (MAZE: 5, the paper's best in Table 3; elsewhere the authors').
        dm_depth: hidden layers of the book's ε-network (its width is the authors').
        diffusion_steps: T, the DDPM's diffusion steps (the authors' ``dbc/ddpm.py``: 1000).
        n_counter: Implicit BC's counter-examples per expert pair.
        eval_episodes: the book's evaluation episodes per seed where not its budget's.
        training: the book's training sizes, for a task with chapters of its own.
    """

    authors: TaskSizes
    lam: float
    n_counter: int
    dm_depth: int = 4
    diffusion_steps: int = 1000
    eval_episodes: int | None = None
    training: BookTraining | None = None

    @property
    def policy(self) -> NetSize:
        """The policy's size: the authors'."""
        return self.authors.policy

    @property
    def dm(self) -> NetSize:
        """The book's ε-network: the authors' width, the book's depth."""
        return NetSize(self.authors.dm_width, self.dm_depth)


# Table 1's BC and DBC as the authors train them (their README gives each DDPM's
# pretraining command); 100 evaluation episodes everywhere (rl-toolkit/rlf/args.py:
# --num-eval 10 per process, --eval-num-processes 10).
_PICK = TaskSizes(
    pairs=10_000,  # the paper: 10k FETCHPICK transitions
    policy_epochs=5000, lr=5e-6,  # configs/fetchPick/bc.yaml, dbc.yaml: bc-num-epochs, lr
    dm_epochs=10_000, dm_lr=1e-3, dm_width=1024,  # README: ddpm.py on pick.pt
    policy=NetSize(750, 2),  # configs/fetchPick/bc.yaml: hidden-dim 750, depth 2
    lam=0.5,  # configs/fetchPick/dbc.yaml: coeff
    eval_episodes=100)
AUTHORS_TASKS: dict[str, TaskSizes] = {
    "maze": TaskSizes(
        pairs=18_525,  # maze.pt
        policy_epochs=2000, lr=5e-5,  # configs/maze/bc.yaml, dbc.yaml
        dm_epochs=8000, dm_lr=1e-4, dm_width=128,  # README: ddpm.py on maze.pt
        policy=NetSize(256, 3),  # configs/maze/bc.yaml: hidden-dim 256, depth 3
        lam=30.0,  # configs/maze/dbc.yaml: coeff (the paper's Table 3 finds 5 best)
        eval_episodes=100),
    "fetch_pick": _PICK,
    # FETCHPUSH: no configuration is published; FETCHPICK's (10k pairs in the paper too).
    "fetch_push": _PICK,
    "walker": TaskSizes(
        pairs=5_000,  # walker.pt: 5 episodes
        policy_epochs=1000, lr=1e-4,  # configs/walker/bc.yaml, dbc.yaml
        dm_epochs=8000, dm_lr=2e-4, dm_width=1024,  # README: ddpm.py on walker.pt
        policy=NetSize(1024, 2),  # configs/walker/bc.yaml: hidden-dim 1024, depth 2
        lam=0.2,  # configs/walker/dbc.yaml: coeff
        eval_episodes=100),
}


def _authors(task_id: str, n_counter: int, **book) -> TaskSettings:
    """A task whose λ is the authors' unless ``book`` names its own."""
    authors = AUTHORS_TASKS[task_id]
    return TaskSettings(authors, **{"lam": authors.lam, "n_counter": n_counter, **book})


SETTINGS: dict[str, TaskSettings] = {
    # λ = 5, the paper's best in Table 3 (the authors ran 30); 10,000 steps at lr 1e-3
    # where the authors run 288,000 policy and 1,160,000 DDPM steps
    "maze": _authors("maze", n_counter=64, lam=5.0, training=BookTraining(
        policy_steps=10_000, policy_lr=1e-3, dm_steps=10_000, dm_lr=1e-3,
        eval_episodes=100, demo_episodes=100)),
    "fetch_pick": _authors("fetch_pick", n_counter=256),
    "fetch_push": _authors("fetch_push", n_counter=256),
    "walker": _authors("walker", n_counter=256, eval_episodes=20),  # 20: minutes on a CPU
}
MAZE = SETTINGS["maze"]
