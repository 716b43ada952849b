"""Implicit BC (Florence et al. 2022), the "Implicit BC" row of Table 1 (paper Section
5.2; book chapter "The benchmark").

It learns an energy ``E(s, a)``, low for the expert's action and high elsewhere, so that
``p(a | s) ∝ exp(−E(s, a))`` may have many modes, trained with InfoNCE against
counter-examples drawn uniformly in the box of the normalized expert actions (64 for
MAZE, 256 elsewhere, as the authors set it). To act, it *searches* for the action of
lowest energy (:func:`dfo_argmin`): many forward passes per environment step, which
makes it slower than BC and DBC at inference (Section 5.3).
"""

from __future__ import annotations

from typing import Callable

import numpy as np
import torch
from torch import nn

from dbc_lite import device
from dbc_lite.baselines import common
from dbc_lite.baselines.common import check_arguments, fit_sampler
from dbc_lite.core.demonstrations import Demonstrations, Normalizer
from dbc_lite.core.nets import DEPTH, WIDTH, flush_denormals, mlp

EnergyFn = Callable[[torch.Tensor, torch.Tensor], torch.Tensor]


def uniform_in_box(shape: tuple[int, ...], low: torch.Tensor, high: torch.Tensor,
                   generator: torch.Generator | None = None) -> torch.Tensor:
    """Samples uniform in the box ``[low, high]`` (the last dimension of ``shape``)."""
    return low + (high - low) * torch.rand(shape, generator=generator, device=low.device)


def dfo_argmin(energy: EnergyFn, states: torch.Tensor, low: torch.Tensor, high: torch.Tensor,
               n_samples: int = 1000, n_rounds: int = 3, sigma: float = 0.33,
               generator: torch.Generator | None = None) -> torch.Tensor:
    """Derivative-free optimization of ``E(s, ·)`` over the action box (Florence et al.).

    For each state: draw ``n_samples`` actions uniformly in the box; then ``n_rounds``
    times, resample them in proportion to ``softmax(−E)``, add Gaussian noise of standard
    deviation ``sigma`` (halved each round) and clip to the box; return the sample of
    lowest energy.

    ``energy``: ``(states (B, N, obs_dim), actions (B, N, action_dim)) -> (B, N)``;
    ``low``, ``high``: the box's corners. Returns ``(B, action_dim)`` actions.
    """
    batch, action_dim = len(states), len(low)
    s = states.unsqueeze(1).expand(batch, n_samples, states.shape[-1])
    actions = uniform_in_box((batch, n_samples, action_dim), low, high, generator)
    for _ in range(n_rounds):
        probs = torch.softmax(-energy(s, actions), dim=1)
        idx = torch.multinomial(probs, n_samples, replacement=True, generator=generator)
        actions = torch.gather(actions, 1, idx.unsqueeze(-1).expand(-1, -1, action_dim))
        actions = actions + sigma * torch.randn(actions.shape, generator=generator,
                                                device=actions.device)
        actions = torch.maximum(torch.minimum(actions, high), low)
        sigma *= 0.5
    best = energy(s, actions).argmin(dim=1)
    return actions[torch.arange(batch, device=best.device), best]


class ImplicitBC(nn.Module):
    """An energy MLP ``E(s, a)`` on ``concat(s, a)`` and the policy it defines.

    Args:
        obs_normalizer, action_normalizer: the expert data's normalizers.
        low, high: the action box in normalized units.
        width, depth: hidden layers of the energy MLP (ReLU).
        n_samples: DFO samples per state at inference (1,000 as in a PyTorch port of the
            original, which used 16,384).
        n_rounds, sigma: DFO rounds and initial noise (3 and 0.33).
    """

    def __init__(self, obs_normalizer: Normalizer, action_normalizer: Normalizer,
                 low: torch.Tensor, high: torch.Tensor, width: int = WIDTH, depth: int = DEPTH,
                 n_samples: int = 1000, n_rounds: int = 3, sigma: float = 0.33):
        super().__init__()
        self.obs_normalizer, self.action_normalizer = obs_normalizer, action_normalizer
        obs_dim, action_dim = len(obs_normalizer.mean), len(action_normalizer.mean)
        self.width, self.depth = width, depth
        self.net = mlp(obs_dim + action_dim, 1, width, depth, nn.ReLU)
        self.register_buffer("low", torch.as_tensor(low, dtype=torch.float32))
        self.register_buffer("high", torch.as_tensor(high, dtype=torch.float32))
        self.n_samples, self.n_rounds, self.sigma = n_samples, n_rounds, sigma
        self.to(device.current())  # weights drawn on the CPU, the same on every device
        self.generator = device.generator(0)

    def energy(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """``E(s, a)`` for states ``(..., obs_dim)`` and actions ``(..., action_dim)``."""
        return self.net(torch.cat([states, actions], dim=-1)).squeeze(-1)

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        """Actions for a batch of raw observations ``(B, obs_dim)``, by :func:`dfo_argmin`."""
        states = self.obs_normalizer.normalize(torch.as_tensor(obs, dtype=torch.float32))
        with flush_denormals():  # softmax(−E) over the samples underflows, as in training
            actions = dfo_argmin(self.energy, states.to(self.low.device), self.low,
                                 self.high, self.n_samples, self.n_rounds, self.sigma,
                                 self.generator)
        return self.action_normalizer.denormalize(actions.cpu()).numpy()

    def save(self, path, task: str | None = None):
        """Save the energy network, its action box, normalizers, search settings and the
        search's random state to ``path`` atomically (:mod:`dbc_lite.checkpoint`)."""
        settings = {"width": self.width, "depth": self.depth, "n_samples": self.n_samples,
                    "n_rounds": self.n_rounds, "sigma": self.sigma}
        return common.save(self, path, "implicit_bc", settings,
                                       len(self.obs_normalizer.mean),
                                       len(self.action_normalizer.mean), task)

    @classmethod
    def load(cls, path, task: str | None = None) -> "ImplicitBC":
        """A model saved by :meth:`save`; it acts as the saved one would have next.

        Raises:
            CheckpointError: not an Implicit BC file, or saved for another task.
        """
        return common.load(
            cls, path, "implicit_bc", task,
            positional=lambda c: (c["state_dict"]["low"], c["state_dict"]["high"]))


def info_nce_loss(model: ImplicitBC, states: torch.Tensor, actions: torch.Tensor,
                  n_counter: int, generator: torch.Generator | None = None) -> torch.Tensor:
    """InfoNCE: the cross-entropy of the expert action (normalized, ``(B, action_dim)``)
    in ``softmax(−E)`` against ``n_counter`` counter-examples drawn uniformly in the action
    box, a scalar."""
    batch, action_dim = actions.shape
    negatives = uniform_in_box((batch, n_counter, action_dim), model.low, model.high, generator)
    candidates = torch.cat([actions.unsqueeze(1), negatives], dim=1)  # (B, 1 + K, A)
    s = states.unsqueeze(1).expand(batch, 1 + n_counter, states.shape[-1])
    logits = -model.energy(s, candidates)
    return nn.functional.cross_entropy(logits, torch.zeros(batch, dtype=torch.long,
                                                           device=logits.device))


def train_ibc(demos: Demonstrations, steps: int, lr: float, n_counter: int = 256,
              batch_size: int = 128, width: int = WIDTH, depth: int = DEPTH, seed: int = 0,
              n_samples: int = 1000, progress: bool = True, min_std: float | None = None
              ) -> tuple[ImplicitBC, list[float]]:
    """Fit Implicit BC with InfoNCE (Adam at ``lr`` decayed linearly to 0, clip 0.5), with
    ``n_counter`` counter-examples per expert pair; ``seed`` seeds the initialization, the
    minibatches, the counter-examples and the search at inference; ``min_std`` as
    :class:`~dbc_lite.core.demonstrations.Normalizer`'s. Returns the model and its
    per-step loss."""
    check_arguments(demos, steps, lr, batch_size, n_counter=(n_counter, 1),
                      width=(width, 1), depth=(depth, 0), n_samples=(n_samples, 1),
                      seed=(seed, None))
    return fit_sampler(
        demos, lambda obs_norm, act_norm, actions: ImplicitBC(
            obs_norm, act_norm, actions.min(0).values, actions.max(0).values, width, depth,
            n_samples),
        lambda model, s, a, g: info_nce_loss(model, s, a, n_counter, g),
        steps, lr, batch_size, seed, "implicit BC", progress, min_std,
        flush=True)  # InfoNCE's tiny probabilities are subnormal: see flush_denormals
