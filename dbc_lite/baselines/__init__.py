"""The baselines of Table 1 (book chapter "The benchmark").

* :mod:`dbc_lite.baselines.ibc`: Implicit BC (Florence et al. 2022), an energy model
  ``E(s, a)`` trained with InfoNCE, acting by derivative-free optimization.
* :mod:`dbc_lite.baselines.diffusion_policy`: Diffusion Policy after Pearce et al. 2023,
  a conditional DDPM over the action given the state, acting by ancestral sampling.

* :mod:`dbc_lite.baselines.common`: their seeded training and their checkpoints.

BC and DBC live in :mod:`dbc_lite.core.policy`. Every baseline acts on a batch of raw
observations, ``act(obs (B, obs_dim)) -> (B, action_dim)``, like
:class:`dbc_lite.core.policy.Policy`.
"""

from dbc_lite.baselines.diffusion_policy import DiffusionPolicy, train_diffusion_policy
from dbc_lite.baselines.ibc import ImplicitBC, dfo_argmin, info_nce_loss, train_ibc

__all__ = ["DiffusionPolicy", "ImplicitBC", "dfo_argmin", "info_nce_loss",
           "train_diffusion_policy", "train_ibc"]
