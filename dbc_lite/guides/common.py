"""What every guide shares (paper Eq. 3-5; book chapter "DBC: behavioral cloning plus a
diffusion-model loss"): the :class:`Guide` protocol that the policy's training loop needs,
shape checks, the stacking of ``K`` policies' pairs, and
:func:`expert_preference`, how well a fitted guide tells expert pairs from corrupted ones
(chapter "Which generative model?").
"""

from __future__ import annotations

from typing import Protocol

import torch

from dbc_lite import device, validate
from dbc_lite.validate import InputError


class Guide(Protocol):
    """What the policy's training loop needs from a generative model."""

    def fit(self, states: torch.Tensor, actions: torch.Tensor, steps: int, lr: float,
            batch_size: int = 128, seed: int = 0, progress: bool = True) -> list[float]:
        ...

    def loss(self, states: torch.Tensor, agent_actions: torch.Tensor,
             expert_actions: torch.Tensor, generator: torch.Generator | None = None
             ) -> torch.Tensor:
        ...


def check_pairs(states: torch.Tensor, agent_actions: torch.Tensor,
                expert_actions: torch.Tensor, dim: int | None = None) -> None:
    """Raise :class:`~dbc_lite.validate.InputError` unless the agent's ``(B, A)`` or
    ``(K, B, A)`` actions match the expert's ``(B, A)``, the ``(B, S)`` states have as
    many rows, states and expert actions are finite, and ``S + A == dim`` (the size of
    the pairs the guide models). The agent's actions may be non-finite: the training
    loop stops on the loss they give, naming its step."""
    validate.tensor("states", states, 2)
    validate.tensor("expert_actions", expert_actions, 2, rows=len(states))
    if not isinstance(agent_actions, torch.Tensor) or agent_actions.ndim not in (2, 3) or (
            agent_actions.shape[-2:] != expert_actions.shape):
        shape = tuple(getattr(agent_actions, "shape", ()))
        raise InputError(
            f"agent_actions must have the shape of expert_actions "
            f"{tuple(expert_actions.shape)}, or (K, {expert_actions.shape[0]}, "
            f"{expert_actions.shape[1]}) for K stacked policies; got {shape}")
    if dim is not None and states.shape[1] + expert_actions.shape[1] != dim:
        raise InputError(f"the guide models pairs of size {dim}; states {tuple(states.shape)} "
                         f"and actions {tuple(expert_actions.shape)} make "
                         f"{states.shape[1] + expert_actions.shape[1]}")


def stacked_pairs(states: torch.Tensor, agent_actions: torch.Tensor) -> torch.Tensor:
    """``(K, B, A)`` agent actions with the shared ``(B, S)`` states -> ``(K·B, S + A)``."""
    k = agent_actions.shape[0]
    return torch.cat([states.expand(k, -1, -1), agent_actions], -1).reshape(
        -1, states.shape[1] + agent_actions.shape[-1])


def expert_preference(guide, states: torch.Tensor, actions: torch.Tensor, negatives: str,
                      n_pairs: int = 2000, seed: int = 0) -> float:
    """How often a fitted guide prefers the expert's action to a corrupted one in the same
    state (chapter "Which generative model?").

    For each of ``n_pairs`` expert pairs ``(s, a)`` a corrupted action ``a'`` is made:
    ``"shuffled"`` (another pair's expert action) or ``"perturbed"`` (``a`` plus
    N(0, 0.5²) noise, in normalized units). Both are scored in the same state with the
    same noise (a generator with the same seed), as DBC compares the agent's pair with
    the expert's (Eq. 3-4). Returns the share of states where ``score(s, a) <
    score(s, a')`` (ties count half): 0.5 is chance, 1 is a perfect preference.
    """
    on = states.device
    g = device.generator(seed, on)
    idx = torch.randperm(len(states), generator=g, device=on)[:n_pairs]
    s, a = states[idx], actions[idx]
    if negatives == "shuffled":
        a_neg = a[torch.randperm(len(a), generator=g, device=on)]
    elif negatives == "perturbed":
        a_neg = a + 0.5 * torch.randn(a.shape, generator=g, device=on)
    else:
        raise ValueError(f"negatives must be 'shuffled' or 'perturbed', got {negatives!r}")
    pos = guide.score(s, a, generator=device.generator(seed + 1, on))
    neg = guide.score(s, a_neg, generator=device.generator(seed + 1, on))
    return float((pos < neg).double().mean() + 0.5 * (pos == neg).double().mean())
