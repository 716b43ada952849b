"""A variational autoencoder as the guide (paper Table 2, "VAE"; book chapter "Which
generative model?")."""

from __future__ import annotations

import torch
from torch import nn

from dbc_lite import device, validate
from dbc_lite.core.guide import check_pairs
from dbc_lite.guides.common import stacked_pairs
from dbc_lite.core.nets import fit_loop, freeze, mlp


class VAE(nn.Module):
    """A Gaussian VAE (Kingma and Welling, 2014) of ``x = [s, a]``: MLP encoder to the mean and
    log-variance of ``q(z | x)``, MLP decoder to the mean of ``p(x | z)``."""

    def __init__(self, dim: int, latent_dim: int = 4, width: int = 128, depth: int = 2):
        super().__init__()
        self.latent_dim = latent_dim
        self.encoder = mlp(dim, 2 * latent_dim, width, depth)
        self.decoder = mlp(latent_dim, dim, width, depth)

    def encode(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        mu, log_var = self.encoder(x).chunk(2, -1)
        return mu, log_var.clamp(-10.0, 10.0)

    def reconstruction(self, x: torch.Tensor) -> torch.Tensor:
        """Per-sample squared error of decoding the posterior mean, ``(B,)``."""
        mu, _ = self.encode(x)
        return (self.decoder(mu) - x).pow(2).mean(-1)

    def elbo_loss(self, x: torch.Tensor, generator: torch.Generator | None = None,
                  beta: float = 1.0) -> torch.Tensor:
        """Negative ELBO per dimension: reconstruction of a reparameterized sample + β·KL."""
        mu, log_var = self.encode(x)
        z = mu + (0.5 * log_var).exp() * torch.randn(mu.shape, generator=generator,
                                                     device=mu.device)
        recon = (self.decoder(z) - x).pow(2).sum(-1)
        kl = 0.5 * (mu.pow(2) + log_var.exp() - 1.0 - log_var).sum(-1)
        return (recon + beta * kl).mean() / x.shape[1]


class VAEGuide:
    """A VAE of the joint ``[s, a]`` as the guide (Table 2, "VAE").

    After fitting, the reconstruction error ``recon(s, a)`` (decoding the posterior mean,
    so it is deterministic) plays the part of ``L_diff`` in Eq. 5:

        L_VAE = max( recon(s, â) − recon(s, a), 0 )    on batch means.

    ``latent_dim``, the size of z, is below ``obs_dim + action_dim``, so that the VAE
    must learn the structure of expert pairs to reconstruct them; ``width`` and ``depth``
    size the encoder and the decoder; ``beta`` weighs the KL term in training.
    """

    name = "VAE"

    def __init__(self, obs_dim: int, action_dim: int, latent_dim: int = 4, width: int = 128,
                 depth: int = 2, beta: float = 1.0):
        self.dim, self.latent_dim, self.width, self.depth = (
            obs_dim + action_dim, latent_dim, width, depth)
        self.beta = beta
        self.vae: VAE | None = None

    @property
    def fitted(self) -> bool:
        return self.vae is not None

    def fit(self, states, actions, steps, lr, batch_size=128, seed=0, progress=True):
        """Maximize the ELBO on expert pairs (initialized from ``seed``), then freeze."""
        validate.pairs(states, actions)
        check_pairs(states, actions, actions, self.dim)
        validate.training(steps, lr, batch_size)
        torch.manual_seed(seed)
        self.vae = VAE(self.dim, self.latent_dim, self.width,
                       self.depth).to(states.device)  # drawn on the CPU, then moved
        x = torch.cat([states, actions], 1)
        g = device.generator(seed, states.device)
        losses = fit_loop(self.vae, lambda idx: self.vae.elbo_loss(x[idx], g, self.beta),
                           len(x), steps, lr, batch_size, g, "VAE", progress)
        freeze(self.vae)
        return losses

    def loss(self, states, agent_actions, expert_actions, generator=None):
        validate.fitted(self)
        check_pairs(states, agent_actions, expert_actions, self.dim)
        l_agent = self.vae.reconstruction(torch.cat([states, agent_actions], 1)).mean()
        with torch.no_grad():
            l_expert = self.vae.reconstruction(torch.cat([states, expert_actions], 1)).mean()
        return torch.clamp(l_agent - l_expert, min=0.0)

    def stacked_loss(self, states, agent_actions, expert_actions, generator=None):
        """:meth:`loss` for ``K`` stacked policies (``agent_actions``: ``(K, B, A)``)."""
        validate.fitted(self)
        check_pairs(states, agent_actions, expert_actions, self.dim)
        k, b, _ = agent_actions.shape
        l_agent = self.vae.reconstruction(stacked_pairs(states, agent_actions)).view(k, b)
        with torch.no_grad():
            l_expert = self.vae.reconstruction(torch.cat([states, expert_actions], 1)).mean()
        return torch.clamp(l_agent.mean(1) - l_expert, min=0.0)

    def score(self, states, actions, generator=None) -> torch.Tensor:
        """``recon(s, a)`` per pair (lower = more expert-like)."""
        validate.fitted(self)
        with torch.no_grad():
            return self.vae.reconstruction(torch.cat([states, actions], 1))
