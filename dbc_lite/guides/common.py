"""What the other guides share (book chapter "Which generative model?"): the stacking of
``K`` policies' pairs, and :func:`expert_preference`, how well a fitted guide tells expert
pairs from corrupted ones. The :class:`~dbc_lite.core.guide.Guide` protocol and the shape
checks are the core's (:mod:`dbc_lite.core.guide`).
"""

from __future__ import annotations

import torch

from dbc_lite import device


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
