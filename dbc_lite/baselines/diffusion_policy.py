"""Diffusion Policy after Pearce et al. 2023, the "Diffusion Policy" row of Table 1
(paper Section 5.2; book chapter "The benchmark").

Where DBC's diffusion model learns the joint ``p(s, a)`` and only scores pairs, Diffusion
Policy learns ``p(a | s)`` and samples its actions from it: a DDPM over the normalized
action conditioned on the normalized state,

    L = || ε̂(a_n, n, s) − ε ||²,   a_n = sqrt(ᾱ_n) a + sqrt(1 − ᾱ_n) ε,

with T = 50 and a linear β from 1e-4 to 0.02 (Pearce et al.; ᾱ_T ≈ 0.6, and sampling
starts from N(0, I) anyway, as theirs does). Acting takes T forward passes per
environment step: the slowest method at inference (Section 5.3).
"""

from __future__ import annotations

import math

import numpy as np
import torch
from torch import nn

from dbc_lite import device
from dbc_lite.baselines import common
from dbc_lite.baselines.common import check_arguments, fit_sampler
from dbc_lite.core.demonstrations import Demonstrations, Normalizer
from dbc_lite.core.diffusion import ancestral_sample, register_schedule
from dbc_lite.core.nets import DEPTH, WIDTH, mlp


def linear_beta_schedule(n_steps: int = 50, beta_start: float = 1e-4,
                         beta_end: float = 0.02) -> torch.Tensor:
    """β_n linear from ``beta_start`` to ``beta_end`` (Pearce et al. 2023)."""
    return torch.linspace(beta_start, beta_end, n_steps)


def sinusoidal_embedding(n: torch.Tensor, dim: int) -> torch.Tensor:
    """The transformer's sinusoidal features of the diffusion step ``n`` (``(B,) -> (B, dim)``)."""
    half = dim // 2
    freqs = torch.exp(-math.log(10_000.0) * torch.arange(half) / half)
    angles = n.float().unsqueeze(-1) * freqs
    return torch.cat([angles.sin(), angles.cos()], dim=-1)


class NoisePredictor(nn.Module):
    """ε̂(a_n, n, s): an MLP over ``concat(state embedding, noisy action, time embedding)``.

    Args:
        obs_dim, action_dim: sizes of the state and the action.
        width, depth: hidden layers of the main MLP (ReLU).
        embed_dim: size of the state and time embeddings.
    """

    def __init__(self, obs_dim: int, action_dim: int, width: int = WIDTH, depth: int = DEPTH,
                 embed_dim: int = 64):
        super().__init__()
        self.embed_dim = embed_dim
        self.state_embedding = mlp(obs_dim, embed_dim, embed_dim, 1, nn.ReLU)
        self.time_embedding = mlp(embed_dim, embed_dim, embed_dim, 1, nn.ReLU)
        self.net = mlp(2 * embed_dim + action_dim, action_dim, width, depth, nn.ReLU)

    def forward(self, noisy_actions: torch.Tensor, n: torch.Tensor,
                states: torch.Tensor) -> torch.Tensor:
        h = torch.cat([self.state_embedding(states), noisy_actions,
                       self.time_embedding(sinusoidal_embedding(n, self.embed_dim))], dim=-1)
        return self.net(h)


class DiffusionPolicy(nn.Module):
    """A conditional DDPM over actions given states, and the policy that samples from it.

    Args:
        obs_normalizer, action_normalizer: the expert data's normalizers.
        n_steps: T, the number of diffusion steps (50).
        width, depth, embed_dim: see :class:`NoisePredictor`.
    """

    def __init__(self, obs_normalizer: Normalizer, action_normalizer: Normalizer,
                 n_steps: int = 50, width: int = WIDTH, depth: int = DEPTH, embed_dim: int = 64):
        super().__init__()
        self.obs_normalizer, self.action_normalizer = obs_normalizer, action_normalizer
        self.obs_dim, self.action_dim = len(obs_normalizer.mean), len(action_normalizer.mean)
        self.n_steps, self.width, self.depth = n_steps, width, depth
        self.eps_net = NoisePredictor(self.obs_dim, self.action_dim, width, depth, embed_dim)
        register_schedule(self, linear_beta_schedule(n_steps))
        self.to(device.current())  # weights drawn on the CPU, the same on every device
        self.generator = device.generator(0)

    def loss(self, states: torch.Tensor, actions: torch.Tensor,
             generator: torch.Generator | None = None) -> torch.Tensor:
        """The ε-prediction loss on a batch of normalized pairs, n ~ U{0..T−1}."""
        n = torch.randint(0, self.n_steps, (len(actions),), generator=generator,
                          device=actions.device)
        eps = torch.randn(actions.shape, generator=generator, device=actions.device)
        ab = self.alpha_bars[n].unsqueeze(-1)
        noisy = ab.sqrt() * actions + (1.0 - ab).sqrt() * eps
        return (self.eps_net(noisy, n, states) - eps).pow(2).mean()

    def sample(self, states: torch.Tensor, generator: torch.Generator | None = None
               ) -> torch.Tensor:
        """Normalized actions ``(B, action_dim)`` given normalized states ``(B, obs_dim)``:
        :func:`dbc_lite.core.diffusion.ancestral_sample` of the conditional ε-network."""
        return ancestral_sample(lambda a, n: self.eps_net(a, n, states),
                                (len(states), self.action_dim), self, generator)

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        """Actions for a batch of raw observations ``(B, obs_dim)``, one sample each."""
        states = self.obs_normalizer.normalize(torch.as_tensor(obs, dtype=torch.float32))
        actions = self.sample(states.to(self.betas.device), self.generator)
        return self.action_normalizer.denormalize(actions.cpu()).numpy()

    def save(self, path, task: str | None = None):
        """Save the ε-network, its schedule, normalizers and the sampler's random state to
        ``path`` atomically (:mod:`dbc_lite.checkpoint`)."""
        settings = {"n_steps": self.n_steps, "width": self.width, "depth": self.depth,
                    "embed_dim": self.eps_net.embed_dim}
        return common.save(self, path, "diffusion_policy", settings, self.obs_dim,
                                       self.action_dim, task)

    @classmethod
    def load(cls, path, task: str | None = None) -> "DiffusionPolicy":
        """A model saved by :meth:`save`; it acts as the saved one would have next.

        Raises:
            CheckpointError: not a Diffusion Policy file, or saved for another task.
        """
        return common.load(cls, path, "diffusion_policy", task)


def train_diffusion_policy(demos: Demonstrations, steps: int, lr: float,
                           batch_size: int = 128, width: int = WIDTH, depth: int = DEPTH,
                           n_steps: int = 50, seed: int = 0, progress: bool = True,
                           min_std: float | None = None
                           ) -> tuple[DiffusionPolicy, list[float]]:
    """Fit Diffusion Policy of ``n_steps`` diffusion steps (Adam at ``lr`` decayed linearly
    to 0, clip 0.5); ``seed`` seeds the initialization, minibatches, noise and the sampler
    at inference; ``min_std`` as :class:`~dbc_lite.core.demonstrations.Normalizer`'s.
    Returns the model and its per-step loss."""
    check_arguments(demos, steps, lr, batch_size, width=(width, 1), depth=(depth, 0),
                      n_steps=(n_steps, 1), seed=(seed, None))
    return fit_sampler(
        demos, lambda obs_norm, act_norm, actions: DiffusionPolicy(obs_norm, act_norm,
                                                                   n_steps, width, depth),
        lambda model, s, a, g: model.loss(s, a, g),
        steps, lr, batch_size, seed, "diffusion policy", progress, min_std)
