"""Generative models that score state-action pairs and guide the policy (paper Eq. 3-5;
book chapter "DBC: behavioral cloning plus a diffusion-model loss").

A guide is fit on expert pairs, then frozen; its :meth:`loss` compares the policy's pairs
``(s, â)`` with the expert's ``(s, a)`` and is differentiable in ``â`` only. Every
tensor here is normalized (see :class:`dbc_lite.data.Normalizer`).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np
import torch

from dbc_lite.diffusion import DDPM, antithetic_steps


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
