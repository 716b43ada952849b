"""The loss landscape of a fitted diffusion guide over a grid of actions (book chapter "A
diffusion model of expert state-action pairs", the figure of three states)."""

from __future__ import annotations

import numpy as np
import torch

from dbc_lite import device, validate
from dbc_lite.core.guide import DiffusionGuide


def score_action_grid(guide: DiffusionGuide, obs_normalizer, action_normalizer,
                      obs: np.ndarray, low: float = -1.0, high: float = 1.0,
                      resolution: int = 41, n_draws: int = 16,
                      seed: int = 0) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``L_diff(s, a)`` over a grid of 2-D actions for one raw observation ``obs``.

    Used by the chapter "A diffusion model of expert state-action pairs" to show that
    the loss is lowest near the expert's action. The same noise draws are used at every
    grid point, so differences between points come from the action alone.

    Returns:
        ``(grid_x, grid_y, values)`` with actions in raw units.
    """
    validate.fitted(guide)
    axis = np.linspace(low, high, resolution, dtype=np.float32)
    gx, gy = np.meshgrid(axis, axis)
    actions = torch.as_tensor(np.stack([gx.ravel(), gy.ravel()], 1))
    states = obs_normalizer.normalize(torch.as_tensor(obs, dtype=torch.float32)).expand(
        len(actions), -1)
    on = guide.ddpm.betas.device
    x = torch.cat([states, action_normalizer.normalize(actions)], 1).to(on)
    g = device.generator(seed, on)
    total = torch.zeros(len(x), device=on)
    with torch.no_grad():
        for _ in range(n_draws):
            n = torch.randint(0, guide.ddpm.n_steps, (1,), generator=g, device=on).expand(len(x))
            eps = torch.randn((1, x.shape[1]), generator=g, device=on).expand(len(x), -1)
            total += guide.ddpm.diffusion_loss(x, n, eps, reduction="none")
    return gx, gy, (total / n_draws).reshape(gx.shape).cpu().numpy()
