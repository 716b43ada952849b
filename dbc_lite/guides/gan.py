"""A GAN discriminator as the guide, trained online against the policy (paper Table 2,
"GAN"; book chapter "Which generative model?")."""

from __future__ import annotations

import torch
from torch import nn
from torch.nn import functional as F

from dbc_lite import validate
from dbc_lite.core.guide import check_pairs
from dbc_lite.core.nets import mlp


class GANGuide:
    """A GAN discriminator ``D(s, a)`` as the guide (Table 2, "GAN"; Goodfellow et al., 2014).

    The policy is the generator. The discriminator is *not* frozen: it trains online,
    one step per policy step, to tell expert pairs (label 1) from the policy's current
    pairs (label 0). The guide's loss is the non-saturating generator loss

        L_GAN = BCE( D(s, â), 1 ) = mean softplus(−D(s, â))

    computed through the discriminator's parameters *detached*, so it has gradients
    toward the policy's actions only. The discriminator's own step happens in
    :meth:`observe`, on detached actions, with its own Adam; :func:`train_policy` calls
    it after each policy step. Because of this state, one ``GANGuide`` serves one policy:
    call :meth:`fit` again (a fresh discriminator) before training the next one.

    ``width`` and ``depth`` size the discriminator; ``lr`` is its Adam learning rate
    (betas 0.5, 0.999, as is usual for GANs).
    """

    name = "GAN"

    def __init__(self, obs_dim: int, action_dim: int, width: int = 128, depth: int = 2,
                 lr: float = 2e-4):
        self.dim, self.width, self.depth, self.lr = obs_dim + action_dim, width, depth, lr
        self.discriminator: nn.Module | None = None
        self.opt: torch.optim.Optimizer | None = None
        self.updates = 0

    @property
    def fitted(self) -> bool:
        return self.discriminator is not None

    def fit(self, states, actions, steps=0, lr=None, batch_size=128, seed=0, progress=True):
        """A fresh discriminator initialized from ``seed``; it has no policy to train
        against yet, so ``steps`` and ``lr`` are unused (training is online)."""
        validate.pairs(states, actions)
        check_pairs(states, actions, actions, self.dim)
        validate.number("lr (the discriminator's, set at construction)", self.lr, 0.0,
                        low_open=True)
        torch.manual_seed(seed)
        self.discriminator = mlp(self.dim, 1, self.width, self.depth,
                                 nn.LeakyReLU).to(states.device)  # drawn on the CPU
        self.opt = torch.optim.Adam(self.discriminator.parameters(), lr=self.lr,
                                    betas=(0.5, 0.999))
        self.updates = 0
        return []

    def logits(self, states: torch.Tensor, actions: torch.Tensor,
               detach_params: bool = True) -> torch.Tensor:
        """``D(s, a)`` logits ``(B,)``; with ``detach_params`` no gradient reaches ``D``."""
        x = torch.cat([states, actions], -1)
        if detach_params:
            params = {k: v.detach() for k, v in self.discriminator.named_parameters()}
            return torch.func.functional_call(self.discriminator, params, (x,)).squeeze(-1)
        return self.discriminator(x).squeeze(-1)

    def loss(self, states, agent_actions, expert_actions, generator=None):
        validate.fitted(self)
        check_pairs(states, agent_actions, expert_actions, self.dim)
        return F.softplus(-self.logits(states, agent_actions)).mean()

    def observe(self, states: torch.Tensor, agent_actions: torch.Tensor,
                expert_actions: torch.Tensor) -> float:
        """One discriminator step: expert pairs -> 1, the policy's (detached) pairs -> 0.

        Returns:
            The discriminator's loss.
        """
        validate.fitted(self)
        d_expert = self.logits(states, expert_actions, detach_params=False)
        d_agent = self.logits(states, agent_actions.detach(), detach_params=False)
        loss = (F.binary_cross_entropy_with_logits(d_expert, torch.ones_like(d_expert))
                + F.binary_cross_entropy_with_logits(d_agent, torch.zeros_like(d_agent)))
        self.opt.zero_grad()
        loss.backward()
        nn.utils.clip_grad_norm_(self.discriminator.parameters(), 0.5)
        self.opt.step()
        self.opt.zero_grad(set_to_none=True)  # leave no gradients on D between steps
        self.updates += 1
        return loss.item()

    def score(self, states, actions, generator=None) -> torch.Tensor:
        """``−D(s, a)`` per pair (lower = more expert-like)."""
        validate.fitted(self)
        with torch.no_grad():
            return -self.logits(states, actions)
