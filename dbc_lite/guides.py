"""Generative models that score state-action pairs and guide the policy (paper Eq. 3-5;
book chapter "DBC: behavioral cloning plus a diffusion-model loss").

A guide is fit on expert pairs, then frozen; its :meth:`loss` compares the policy's pairs
``(s, â)`` with the expert's ``(s, a)`` and is differentiable in ``â`` only. Every
tensor here is normalized (see :class:`dbc_lite.data.Normalizer`).

Besides DBC's diffusion model, the chapter "Which generative model?" (paper Table 2) uses
an energy-based model (:class:`EBMGuide`), a variational autoencoder (:class:`VAEGuide`)
and a GAN discriminator (:class:`GANGuide`) behind the same interface. Each guide also has

* ``stacked_loss(states, agent_actions, expert_actions, generator)``: the same loss for
  ``K`` policies at once (``agent_actions`` of shape ``(K, B, action_dim)``, the same
  minibatch and the same noise for all), returning ``(K,)`` losses; used by
  :func:`dbc_lite.policy.train_policies_batched`;
* ``score(states, actions)``: one number per pair, lower = more expert-like, used to
  measure how well a fitted model separates expert pairs from shuffled ones.

The GAN is the one guide that is not frozen after :meth:`GANGuide.fit`: its discriminator
trains online against the policy through the optional ``observe`` hook, which
:func:`dbc_lite.policy.train_policy` calls after each policy step.
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import torch

from torch import nn
from torch.nn import functional as F
from tqdm.auto import tqdm

from dbc_lite.diffusion import DDPM, antithetic_steps
from dbc_lite.nets import adam, gradient_step, linear_decay, mlp


class Guide(Protocol):
    """What the policy's training loop needs from a generative model."""

    def fit(self, states: torch.Tensor, actions: torch.Tensor, steps: int, lr: float,
            batch_size: int = 128, seed: int = 0, progress: bool = True) -> list[float]:
        ...

    def loss(self, states: torch.Tensor, agent_actions: torch.Tensor,
             expert_actions: torch.Tensor, generator: torch.Generator | None = None
             ) -> torch.Tensor:
        ...


def dm_loss(
    ddpm: DDPM,
    states: torch.Tensor,
    agent_actions: torch.Tensor,
    expert_actions: torch.Tensor,
    normalized: bool = True,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """The diffusion-model loss of DBC.

    ``L_agent = L_diff(s, â)`` (Eq. 3) and ``L_expert = L_diff(s, a)`` (Eq. 4) use the
    same noise ε and the same steps n; both are batch means, and

        L_DM = max(L_agent − L_expert, 0)                                   (Eq. 5)

    is taken once on the means, as in the authors' code. ``L_expert`` is a constant for
    the policy, so it is computed without a graph. With ``normalized=False`` the loss is
    ``L_agent`` alone (the ablation of Section 5.6.2).
    """
    if agent_actions.shape != expert_actions.shape:
        raise ValueError(
            f"agent actions {tuple(agent_actions.shape)} and expert actions "
            f"{tuple(expert_actions.shape)} differ in shape"
        )
    if states.shape[0] != agent_actions.shape[0]:
        raise ValueError(f"{states.shape[0]} states but {agent_actions.shape[0]} actions")
    x_agent = torch.cat([states, agent_actions], dim=1)
    n = antithetic_steps(len(x_agent), ddpm.n_steps, generator)
    eps = torch.randn(x_agent.shape, generator=generator)
    l_agent = ddpm.diffusion_loss(x_agent, n, eps)
    if not normalized:
        return l_agent
    with torch.no_grad():
        l_expert = ddpm.diffusion_loss(torch.cat([states, expert_actions], dim=1), n, eps)
    return torch.clamp(l_agent - l_expert, min=0.0)


class DiffusionGuide:
    """The DDPM of the joint ``p(s, a)`` as a guide (DBC's own choice).

    Args:
        obs_dim: state size.
        action_dim: action size.
        width: ε-network width (MAZE: 128).
        depth: ε-network hidden layers.
        normalized: use L_DM (Eq. 5); ``False`` uses L_agent alone (Section 5.6.2).
    """

    name = "DM"

    def __init__(self, obs_dim: int, action_dim: int, width: int = 128, depth: int = 4,
                 normalized: bool = True):
        self.dim, self.width, self.depth = obs_dim + action_dim, width, depth
        self.normalized = normalized
        self.ddpm: DDPM | None = None

    def fit(self, states, actions, steps, lr, batch_size=128, seed=0, progress=True):
        """Train a fresh DDPM on expert pairs (initialized from ``seed``), then freeze it."""
        torch.manual_seed(seed)
        self.ddpm = DDPM(self.dim, width=self.width, depth=self.depth)
        losses = self.ddpm.fit(torch.cat([states, actions], 1), steps, lr, batch_size,
                               seed, progress)
        self.ddpm.freeze()
        return losses

    def loss(self, states, agent_actions, expert_actions, generator=None):
        return dm_loss(self.ddpm, states, agent_actions, expert_actions, self.normalized,
                       generator)

    def stacked_loss(self, states, agent_actions, expert_actions, generator=None):
        """:func:`dm_loss` for ``K`` stacked policies: ``agent_actions`` is ``(K, B, A)``.

        The steps n and the noise ε are drawn exactly as :func:`dm_loss` draws them for one
        policy, and shared by all ``K``; returns the ``(K,)`` losses.
        """
        k, b, _ = agent_actions.shape
        n = antithetic_steps(b, self.ddpm.n_steps, generator)
        eps = torch.randn((b, self.dim), generator=generator)
        x_agent = torch.cat([states.expand(k, -1, -1), agent_actions], -1).reshape(k * b, -1)
        l_agent = self.ddpm.diffusion_loss(x_agent, n.repeat(k), eps.repeat(k, 1),
                                           reduction="none").view(k, b).mean(1)
        if not self.normalized:
            return l_agent
        with torch.no_grad():
            l_expert = self.ddpm.diffusion_loss(torch.cat([states, expert_actions], 1), n, eps)
        return torch.clamp(l_agent - l_expert, min=0.0)

    def score(self, states, actions, n_draws: int = 8, generator=None) -> torch.Tensor:
        """Per-pair ``L_diff`` averaged over ``n_draws`` noise draws (lower = more expert-like)."""
        x = torch.cat([states, actions], 1)
        with torch.no_grad():
            return torch.stack([
                self.ddpm.diffusion_loss(x, reduction="none", generator=generator)
                for _ in range(n_draws)
            ]).mean(0)


def score_action_grid(
    guide: DiffusionGuide,
    obs_normalizer,
    action_normalizer,
    obs: np.ndarray,
    low: float = -1.0,
    high: float = 1.0,
    resolution: int = 41,
    n_draws: int = 16,
    seed: int = 0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``L_diff(s, a)`` over a grid of 2-D actions for one raw observation ``obs``.

    Used by the chapter "A diffusion model of expert state-action pairs" to show that
    the loss is lowest near the expert's action. The same noise draws are used at every
    grid point, so differences between points come from the action alone.

    Returns:
        ``(grid_x, grid_y, values)`` with actions in raw units.
    """
    axis = np.linspace(low, high, resolution, dtype=np.float32)
    gx, gy = np.meshgrid(axis, axis)
    actions = torch.as_tensor(np.stack([gx.ravel(), gy.ravel()], 1))
    states = obs_normalizer.normalize(torch.as_tensor(obs, dtype=torch.float32)).expand(
        len(actions), -1)
    x = torch.cat([states, action_normalizer.normalize(actions)], 1)
    g = torch.Generator().manual_seed(seed)
    total = torch.zeros(len(x))
    with torch.no_grad():
        for _ in range(n_draws):
            n = torch.randint(0, guide.ddpm.n_steps, (1,), generator=g).expand(len(x))
            eps = torch.randn((1, x.shape[1]), generator=g).expand(len(x), -1)
            total += guide.ddpm.diffusion_loss(x, n, eps, reduction="none")
    return gx, gy, (total / n_draws).reshape(gx.shape).numpy()


# ------------------------------------------------ the other generative models (Table 2)


def _check_pairs(states: torch.Tensor, agent_actions: torch.Tensor,
                 expert_actions: torch.Tensor) -> None:
    if agent_actions.shape[-2:] != expert_actions.shape:
        raise ValueError(
            f"agent actions {tuple(agent_actions.shape)} and expert actions "
            f"{tuple(expert_actions.shape)} differ in shape"
        )
    if states.shape[0] != expert_actions.shape[0]:
        raise ValueError(f"{states.shape[0]} states but {expert_actions.shape[0]} actions")


def _stacked_pairs(states: torch.Tensor, agent_actions: torch.Tensor) -> torch.Tensor:
    """``(K, B, A)`` agent actions with the shared ``(B, S)`` states -> ``(K·B, S + A)``."""
    k = agent_actions.shape[0]
    return torch.cat([states.expand(k, -1, -1), agent_actions], -1).reshape(
        -1, states.shape[1] + agent_actions.shape[-1])


def _freeze(module: nn.Module) -> None:
    for p in module.parameters():
        p.requires_grad_(False)
        p.grad = None
    module.eval()


def _fit_loop(module: nn.Module, loss_fn, n_data: int, steps: int, lr: float,
              batch_size: int, g: torch.Generator, desc: str, progress: bool) -> list[float]:
    """Adam with gradient clipping at 0.5 and linear decay, as the DDPM is trained."""
    opt = adam(module.parameters(), lr)
    sched = linear_decay(opt, steps)
    losses = []
    module.train()
    for _ in tqdm(range(steps), desc=desc, disable=not progress):
        idx = torch.randint(0, n_data, (batch_size,), generator=g)
        loss = loss_fn(idx)
        gradient_step(loss, opt, module.parameters(), sched)
        losses.append(loss.item())
    return losses


class EBMGuide:
    """An energy-based model ``E(s, a)`` as the guide (Table 2, "EBM").

    The energy MLP is trained with InfoNCE (van den Oord et al., 2018) as in Implicit BC: for
    each expert pair, ``n_negatives`` counter-example actions are drawn uniformly in the
    box of the normalized expert actions, and the loss is the cross-entropy of picking
    the expert's action among them with logits ``−E``. The guide's loss is

        L_EBM = mean | E(s, â) − E(s, a) |

    (the authors' recipe, REFERENCE §3): zero when the policy's pair has the expert's
    energy. It is deterministic, so it uses no noise.

    Args:
        obs_dim: state size.
        action_dim: action size.
        width: hidden width of the energy MLP.
        depth: hidden layers.
        n_negatives: counter-examples per expert pair (the authors' IBC on MAZE: 64).
    """

    name = "EBM"

    def __init__(self, obs_dim: int, action_dim: int, width: int = 128, depth: int = 3,
                 n_negatives: int = 64):
        self.obs_dim, self.action_dim = obs_dim, action_dim
        self.width, self.depth, self.n_negatives = width, depth, n_negatives
        self.energy: nn.Module | None = None

    def energies(self, states: torch.Tensor, actions: torch.Tensor) -> torch.Tensor:
        """``E(s, a)`` per pair, shape ``(B,)``."""
        return self.energy(torch.cat([states, actions], -1)).squeeze(-1)

    def fit(self, states, actions, steps, lr, batch_size=128, seed=0, progress=True):
        """InfoNCE against uniform counter-examples (initialized from ``seed``), then freeze."""
        torch.manual_seed(seed)
        self.energy = mlp(self.obs_dim + self.action_dim, 1, self.width, self.depth)
        low, high = actions.min(0).values, actions.max(0).values
        g = torch.Generator().manual_seed(seed)

        def info_nce(idx):
            s, a = states[idx], actions[idx]
            neg = low + (high - low) * torch.rand(
                (len(idx), self.n_negatives, self.action_dim), generator=g)
            cand = torch.cat([a[:, None], neg], 1)  # the expert's action is candidate 0
            e = self.energies(s[:, None].expand(-1, cand.shape[1], -1), cand)
            return F.cross_entropy(-e, torch.zeros(len(idx), dtype=torch.long))

        losses = _fit_loop(self.energy, info_nce, len(states), steps, lr, batch_size, g,
                           "energy model", progress)
        _freeze(self.energy)
        return losses

    def loss(self, states, agent_actions, expert_actions, generator=None):
        _check_pairs(states, agent_actions, expert_actions)
        with torch.no_grad():
            e_expert = self.energies(states, expert_actions)
        return (self.energies(states, agent_actions) - e_expert).abs().mean()

    def stacked_loss(self, states, agent_actions, expert_actions, generator=None):
        """:meth:`loss` for ``K`` stacked policies (``agent_actions``: ``(K, B, A)``)."""
        _check_pairs(states, agent_actions, expert_actions)
        k, b, _ = agent_actions.shape
        with torch.no_grad():
            e_expert = self.energies(states, expert_actions)
        e_agent = self.energy(_stacked_pairs(states, agent_actions)).view(k, b)
        return (e_agent - e_expert).abs().mean(1)

    def score(self, states, actions, generator=None) -> torch.Tensor:
        """``E(s, a)`` per pair (lower = more expert-like)."""
        with torch.no_grad():
            return self.energies(states, actions)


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
        z = mu + (0.5 * log_var).exp() * torch.randn(mu.shape, generator=generator)
        recon = (self.decoder(z) - x).pow(2).sum(-1)
        kl = 0.5 * (mu.pow(2) + log_var.exp() - 1.0 - log_var).sum(-1)
        return (recon + beta * kl).mean() / x.shape[1]


class VAEGuide:
    """A VAE of the joint ``[s, a]`` as the guide (Table 2, "VAE").

    After fitting, the reconstruction error ``recon(s, a)`` (decoding the posterior mean,
    so it is deterministic) plays the part of ``L_diff`` in Eq. 5:

        L_VAE = max( recon(s, â) − recon(s, a), 0 )    on batch means.

    Args:
        obs_dim: state size.
        action_dim: action size.
        latent_dim: size of z (smaller than ``obs_dim + action_dim``, so the VAE must
            learn the structure of expert pairs to reconstruct them).
        width: hidden width of encoder and decoder.
        depth: hidden layers of each.
        beta: weight of the KL term in training.
    """

    name = "VAE"

    def __init__(self, obs_dim: int, action_dim: int, latent_dim: int = 4, width: int = 128,
                 depth: int = 2, beta: float = 1.0):
        self.dim, self.latent_dim, self.width, self.depth = (
            obs_dim + action_dim, latent_dim, width, depth)
        self.beta = beta
        self.vae: VAE | None = None

    def fit(self, states, actions, steps, lr, batch_size=128, seed=0, progress=True):
        """Maximize the ELBO on expert pairs (initialized from ``seed``), then freeze."""
        torch.manual_seed(seed)
        self.vae = VAE(self.dim, self.latent_dim, self.width, self.depth)
        x = torch.cat([states, actions], 1)
        g = torch.Generator().manual_seed(seed)
        losses = _fit_loop(self.vae, lambda idx: self.vae.elbo_loss(x[idx], g, self.beta),
                           len(x), steps, lr, batch_size, g, "VAE", progress)
        _freeze(self.vae)
        return losses

    def loss(self, states, agent_actions, expert_actions, generator=None):
        _check_pairs(states, agent_actions, expert_actions)
        l_agent = self.vae.reconstruction(torch.cat([states, agent_actions], 1)).mean()
        with torch.no_grad():
            l_expert = self.vae.reconstruction(torch.cat([states, expert_actions], 1)).mean()
        return torch.clamp(l_agent - l_expert, min=0.0)

    def stacked_loss(self, states, agent_actions, expert_actions, generator=None):
        """:meth:`loss` for ``K`` stacked policies (``agent_actions``: ``(K, B, A)``)."""
        _check_pairs(states, agent_actions, expert_actions)
        k, b, _ = agent_actions.shape
        l_agent = self.vae.reconstruction(_stacked_pairs(states, agent_actions)).view(k, b)
        with torch.no_grad():
            l_expert = self.vae.reconstruction(torch.cat([states, expert_actions], 1)).mean()
        return torch.clamp(l_agent.mean(1) - l_expert, min=0.0)

    def score(self, states, actions, generator=None) -> torch.Tensor:
        """``recon(s, a)`` per pair (lower = more expert-like)."""
        with torch.no_grad():
            return self.vae.reconstruction(torch.cat([states, actions], 1))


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

    Args:
        obs_dim: state size.
        action_dim: action size.
        width: hidden width of the discriminator.
        depth: hidden layers.
        lr: the discriminator's Adam learning rate (betas 0.5, 0.999, as is usual for GANs).
    """

    name = "GAN"

    def __init__(self, obs_dim: int, action_dim: int, width: int = 128, depth: int = 2,
                 lr: float = 2e-4):
        self.dim, self.width, self.depth, self.lr = obs_dim + action_dim, width, depth, lr
        self.discriminator: nn.Module | None = None
        self.opt: torch.optim.Optimizer | None = None
        self.updates = 0

    def fit(self, states, actions, steps=0, lr=None, batch_size=128, seed=0, progress=True):
        """A fresh discriminator initialized from ``seed``; it has no policy to train
        against yet, so ``steps`` and ``lr`` are unused (training is online)."""
        torch.manual_seed(seed)
        self.discriminator = mlp(self.dim, 1, self.width, self.depth, nn.LeakyReLU)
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
        _check_pairs(states, agent_actions, expert_actions)
        return F.softplus(-self.logits(states, agent_actions)).mean()

    def observe(self, states: torch.Tensor, agent_actions: torch.Tensor,
                expert_actions: torch.Tensor) -> float:
        """One discriminator step: expert pairs -> 1, the policy's (detached) pairs -> 0.

        Returns:
            The discriminator's loss.
        """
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
        with torch.no_grad():
            return -self.logits(states, actions)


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
    g = torch.Generator().manual_seed(seed)
    idx = torch.randperm(len(states), generator=g)[:n_pairs]
    s, a = states[idx], actions[idx]
    if negatives == "shuffled":
        a_neg = a[torch.randperm(len(a), generator=g)]
    elif negatives == "perturbed":
        a_neg = a + 0.5 * torch.randn(a.shape, generator=g)
    else:
        raise ValueError(f"negatives must be 'shuffled' or 'perturbed', got {negatives!r}")
    pos = guide.score(s, a, generator=torch.Generator().manual_seed(seed + 1))
    neg = guide.score(s, a_neg, generator=torch.Generator().manual_seed(seed + 1))
    return float((pos < neg).double().mean() + 0.5 * (pos == neg).double().mean())
