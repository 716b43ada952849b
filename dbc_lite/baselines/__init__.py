"""The baselines of Table 1 (book chapter "The benchmark"): :mod:`~dbc_lite.baselines.ibc`,
Implicit BC (Florence et al. 2022), and :mod:`~dbc_lite.baselines.diffusion_policy`,
Diffusion Policy after Pearce et al. 2023; their seeded training and checkpoints in
:mod:`~dbc_lite.baselines.common`. Each acts as :class:`dbc_lite.core.policy.Policy`
does, ``act(obs (B, obs_dim)) -> (B, action_dim)``.
"""

from dbc_lite.baselines.diffusion_policy import DiffusionPolicy, train_diffusion_policy
from dbc_lite.baselines.ibc import ImplicitBC, dfo_argmin, info_nce_loss, train_ibc

__all__ = ["DiffusionPolicy", "ImplicitBC", "dfo_argmin", "info_nce_loss",
           "train_diffusion_policy", "train_ibc"]
