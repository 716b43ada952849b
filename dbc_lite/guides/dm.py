"""DBC's own guide: the diffusion model of the joint ``p(s, a)`` and its loss L_DM (paper
Eq. 3-5; book chapters "A diffusion model of expert state-action pairs" and "DBC").
"""

from __future__ import annotations

import numpy as np
import torch

from dbc_lite.diffusion import DDPM, antithetic_steps
from dbc_lite.guides.common import check_pairs


def dm_loss(
    ddpm: DDPM,
    states: torch.Tensor,
    agent_actions: torch.Tensor,
    expert_actions: torch.Tensor,
    normalized: bool = True,
    generator: torch.Generator | None = None,
) -> torch.Tensor:
    """The diffusion-model loss of DBC, for one policy or ``K`` stacked ones.

    ``L_agent = L_diff(s, â)`` (Eq. 3) and ``L_expert = L_diff(s, a)`` (Eq. 4) use the
    same noise ε and the same steps n; both are batch means, and

        L_DM = max(L_agent − L_expert, 0)                                   (Eq. 5)

    is taken once on the means, as in the authors' code. ``L_expert`` is a constant for
    the policy, so it is computed without a graph. With ``normalized=False`` the loss is
    ``L_agent`` alone (the ablation of Section 5.6.2).

    Args:
        agent_actions: ``(B, A)`` for one policy (a scalar loss), or ``(K, B, A)`` for
            ``K`` stacked policies (:func:`dbc_lite.policy.train_policies_batched`), which
            share the minibatch, the steps n and the noise ε, drawn once exactly as for
            one policy; then the ``(K,)`` losses.
    """
    check_pairs(states, agent_actions, expert_actions)
    stacked = agent_actions.ndim == 3
    k, b = (agent_actions.shape[0] if stacked else 1), states.shape[0]
    n = antithetic_steps(b, ddpm.n_steps, generator)
    eps = torch.randn((b, ddpm.dim), generator=generator)
    if stacked:
        x_agent = torch.cat([states.expand(k, -1, -1), agent_actions], -1).reshape(k * b, -1)
        l_agent = ddpm.diffusion_loss(x_agent, n.repeat(k), eps.repeat(k, 1),
                                      reduction="none").view(k, b).mean(1)
    else:
        l_agent = ddpm.diffusion_loss(torch.cat([states, agent_actions], 1), n, eps)
    if not normalized:
        return l_agent
    with torch.no_grad():
        l_expert = ddpm.diffusion_loss(torch.cat([states, expert_actions], 1), n, eps)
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
        """:func:`dm_loss` for ``K`` stacked policies: ``agent_actions`` is ``(K, B, A)``;
        returns the ``(K,)`` losses."""
        return self.loss(states, agent_actions, expert_actions, generator)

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
