"""Budgets: how much compute an experiment spends (book chapter "Introduction").

Three budgets share one code path:

* ``smoke``: CI and tests. Proves that everything runs end to end, in seconds.
* ``book`` (default): a reader on a laptop. Enough steps, seeds and episodes for a
  chapter's claim to be visible, in minutes on 2 CPU cores.
* ``paper``: the authors' hyperparameters (REFERENCE §3), meant for a GPU; the library
  does not place its networks on one yet, so this budget trains on the CPU.

The budget is read from the ``DBC_LITE_BUDGET`` environment variable.
"""

from __future__ import annotations

import dataclasses
import os
from dataclasses import dataclass

ENV_VAR = "DBC_LITE_BUDGET"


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
    batch_size: int = 128

    def to_dict(self) -> dict:
        """The budget as a plain dict (for provenance files and configuration hashes)."""
        d = dataclasses.asdict(self)
        d["seeds"] = list(self.seeds)
        return d


BUDGETS: dict[str, Budget] = {
    "smoke": Budget(
        name="smoke",
        seeds=(1,),
        eval_episodes=10,
        demo_episodes=20,
        dm_steps=300,
        dm_lr=1e-3,
        policy_steps=300,
        policy_lr=1e-3,
    ),
    "book": Budget(
        name="book",
        seeds=(1, 2, 3),
        eval_episodes=100,
        demo_episodes=100,
        dm_steps=10_000,
        dm_lr=1e-3,
        policy_steps=10_000,
        policy_lr=1e-3,
    ),
    # The authors' MAZE settings: 8000 DM epochs at lr 1e-4 and 2000 policy epochs at
    # lr 5e-5 over 18,525 pairs with batch 128 (145 steps per epoch).
    "paper": Budget(
        name="paper",
        seeds=(1, 2, 3),
        eval_episodes=100,
        demo_episodes=100,
        dm_steps=8000 * 145,
        dm_lr=1e-4,
        policy_steps=2000 * 145,
        policy_lr=5e-5,
    ),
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
