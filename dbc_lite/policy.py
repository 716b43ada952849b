"""The deterministic policy and its training: BC and DBC in one loop (paper Eq. 1 and 6;
book chapters "Behavioral cloning on MAZE" and "DBC").

    L_total = L_BC + λ · L_DM                                              (Eq. 6)

with ``L_BC = ||â − a||²`` (Eq. 1) and ``L_DM`` from a frozen guide (Eq. 5). ``lam = 0``
is plain BC; ``bc=False`` drops L_BC and trains on ``λ · L_DM`` alone (π_DM of Section
5.4 and the "without BC" rows of Table 2).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn
from tqdm.auto import tqdm

from dbc_lite.data import Demonstrations, Normalizer, normalized_pairs
from dbc_lite.guides import Guide
from dbc_lite.nets import adam, linear_decay, mlp


class Policy(nn.Module):
    """An MLP with Tanh hidden layers, orthogonal init and a linear output (REFERENCE §3).

    It maps normalized observations to normalized actions; :meth:`act` wraps it with the
    normalizers for use in an environment.
    """

    def __init__(self, obs_normalizer: Normalizer, action_normalizer: Normalizer,
                 width: int = 256, depth: int = 3):
        super().__init__()
        self.obs_normalizer, self.action_normalizer = obs_normalizer, action_normalizer
        obs_dim, action_dim = len(obs_normalizer.mean), len(action_normalizer.mean)
        self.net = mlp(obs_dim, action_dim, width, depth, nn.Tanh, orthogonal=True)

    def forward(self, states: torch.Tensor) -> torch.Tensor:
        return self.net(states)

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        """Actions for a batch of raw observations ``(B, obs_dim)``."""
        states = self.obs_normalizer.normalize(torch.as_tensor(obs, dtype=torch.float32))
        return self.action_normalizer.denormalize(self.net(states)).numpy()


def bc_loss(agent_actions: torch.Tensor, expert_actions: torch.Tensor) -> torch.Tensor:
    """``L_BC = d(a, â)``, the mean squared error (Eq. 1)."""
    return (agent_actions - expert_actions).pow(2).mean()


def train_policy(
    demos: Demonstrations,
    steps: int,
    lr: float,
    guide: Guide | None = None,
    lam: float = 0.0,
    bc: bool = True,
    batch_size: int = 128,
    width: int = 256,
    depth: int = 3,
    seed: int = 0,
    progress: bool = True,
) -> tuple[Policy, dict[str, list[float]]]:
    """Train a policy with ``L_BC + λ · guide.loss`` (Eq. 6).

    Args:
        demos: expert demonstrations.
        steps: gradient steps.
        lr: initial Adam learning rate, decayed linearly to 0; gradients clipped at 0.5.
        guide: a fitted, frozen guide; required when ``lam > 0``.
        lam: λ, the weight of the guide's loss; 0 is BC.
        bc: include L_BC; ``False`` trains on the guide's loss alone.
        seed: seeds the initialization, the minibatches and the diffusion noise.

    Returns:
        The trained policy and the per-step history of ``bc_loss``, ``dm_loss``, ``total``.

    Raises:
        ValueError: negative λ, a missing guide, or nothing to train on.
    """
    if lam < 0:
        raise ValueError(f"lam (λ) must be >= 0, got {lam}")
    if lam > 0 and guide is None:
        raise ValueError(f"lam={lam} needs a fitted guide")
    if not bc and (lam == 0 or guide is None):
        raise ValueError("bc=False needs a guide and lam > 0: there would be no loss")
    if steps < 1 or lr <= 0:
        raise ValueError(f"steps must be >= 1 and lr > 0; got steps={steps}, lr={lr}")
    states, actions, obs_norm, act_norm = normalized_pairs(demos)
    torch.manual_seed(seed)
    policy = Policy(obs_norm, act_norm, width, depth)
    g = torch.Generator().manual_seed(seed)
    opt = adam(policy.parameters(), lr)
    sched = linear_decay(opt, steps)
    history: dict[str, list[float]] = {"bc_loss": [], "dm_loss": [], "total": []}
    use_guide = guide is not None and lam > 0
    for _ in tqdm(range(steps), desc="policy", disable=not progress):
        idx = torch.randint(0, len(states), (batch_size,), generator=g)
        s, a = states[idx], actions[idx]
        a_hat = policy(s)
        l_bc = bc_loss(a_hat, a)
        l_dm = guide.loss(s, a_hat, a, generator=g) if use_guide else torch.zeros(())
        total = (l_bc if bc else 0.0) + lam * l_dm
        opt.zero_grad()
        total.backward()
        nn.utils.clip_grad_norm_(policy.parameters(), 0.5)
        opt.step()
        sched.step()
        history["bc_loss"].append(l_bc.item())
        history["dm_loss"].append(l_dm.item())
        history["total"].append(total.item())
    policy.eval()
    return policy, history
