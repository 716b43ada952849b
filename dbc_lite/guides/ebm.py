"""An energy-based model as the guide (paper Table 2, "EBM"; book chapter "Which
generative model?")."""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from dbc_lite import device, validate
from dbc_lite.core.guide import check_pairs
from dbc_lite.guides.common import stacked_pairs
from dbc_lite.core.nets import fit_loop, freeze, mlp


class EBMGuide:
    """An energy-based model ``E(s, a)`` as the guide (Table 2, "EBM").

    The energy MLP is trained with InfoNCE (van den Oord et al., 2018) as in Implicit BC: for
    each expert pair, ``n_negatives`` counter-example actions are drawn uniformly in the
    box of the normalized expert actions, and the loss is the cross-entropy of picking
    the expert's action among them with logits ``−E``. The guide's loss is

        L_EBM = mean | E(s, â) − E(s, a) |

    (the authors' recipe): zero when the policy's pair has the expert's
    energy. It is deterministic, so it uses no noise.

    ``width`` and ``depth`` size the energy MLP; ``n_negatives``: counter-examples per
    expert pair (the authors' IBC on MAZE: 64).
    """

    name = "EBM"

    def __init__(self, obs_dim: int, action_dim: int, width: int = 128, depth: int = 3,
                 n_negatives: int = 64):
        self.obs_dim, self.action_dim = obs_dim, action_dim
        self.width, self.depth, self.n_negatives = width, depth, n_negatives
        self.energy: nn.Module | None = None

    @property
    def fitted(self) -> bool:
        return self.energy is not None

    def energies(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """``E(s, a)`` per pair, shape ``(B,)``."""
        return self.energy(torch.cat([states, actions], -1)).squeeze(-1)

    def fit(self, states, actions, steps, lr, batch_size=128, seed=0, progress=True):
        """InfoNCE against uniform counter-examples (initialized from ``seed``), then freeze."""
        validate.pairs(states, actions, self.obs_dim, self.action_dim)
        validate.training(steps, lr, batch_size)
        validate.integer("n_negatives", self.n_negatives, 1)
        torch.manual_seed(seed)
        self.energy = mlp(self.obs_dim + self.action_dim, 1, self.width,
                          self.depth).to(states.device)  # drawn on the CPU, then moved
        low, high = actions.min(0).values, actions.max(0).values
        g = device.generator(seed, states.device)

        def info_nce(idx):
            s, a = states[idx], actions[idx]
            neg = low + (high - low) * torch.rand(
                (len(idx), self.n_negatives, self.action_dim), generator=g, device=g.device)
            cand = torch.cat([a[:, None], neg], 1)  # the expert's action is candidate 0
            e = self.energies(s[:, None].expand(-1, cand.shape[1], -1), cand)
            return F.cross_entropy(-e, torch.zeros(len(idx), dtype=torch.long,
                                                   device=e.device))

        losses = fit_loop(self.energy, info_nce, len(states), steps, lr, batch_size, g,
                           "energy model", progress)
        freeze(self.energy)
        return losses

    def loss(self, states, agent_actions, expert_actions, generator=None):
        validate.fitted(self)
        check_pairs(states, agent_actions, expert_actions, self.obs_dim + self.action_dim)
        with torch.no_grad():
            e_expert = self.energies(states, expert_actions)
        return (self.energies(states, agent_actions) - e_expert).abs().mean()

    def stacked_loss(self, states, agent_actions, expert_actions, generator=None):
        """:meth:`loss` for ``K`` stacked policies (``agent_actions``: ``(K, B, A)``)."""
        validate.fitted(self)
        check_pairs(states, agent_actions, expert_actions, self.obs_dim + self.action_dim)
        k, b, _ = agent_actions.shape
        with torch.no_grad():
            e_expert = self.energies(states, expert_actions)
        e_agent = self.energy(stacked_pairs(states, agent_actions)).view(k, b)
        return (e_agent - e_expert).abs().mean(1)

    def score(self, states, actions, generator=None) -> torch.Tensor:
        """``E(s, a)`` per pair (lower = more expert-like)."""
        validate.fitted(self)
        with torch.no_grad():
            return self.energies(states, actions)
