"""Generative models that score state-action pairs and guide the policy (paper Eq. 3-5;
book chapter "DBC: behavioral cloning plus a diffusion-model loss").

A guide is fit on normalized expert pairs, then frozen; its ``loss`` compares the policy's
pairs ``(s, â)`` with the expert's ``(s, a)``, differentiable in ``â`` only. Besides DBC's
diffusion model (:mod:`dbc_lite.core.guide`), chapter "Which generative model?" (Table 2)
puts an EBM, a VAE and a GAN discriminator behind the same interface, with
``stacked_loss`` (``K`` policies' actions ``(K, B, action_dim)``, the same minibatch and
noise for all: ``(K,)`` losses, for :mod:`dbc_lite.stacked_training`) and ``score`` (one
number per pair, lower is more expert-like). The GAN alone is not frozen: its
discriminator trains against the policy in ``observe``, which ``train_policy`` calls
after each policy step.
"""

from dbc_lite.core.guide import DiffusionGuide, Guide, dm_loss
from dbc_lite.guides.common import expert_preference
from dbc_lite.guides.landscape import score_action_grid
from dbc_lite.guides.ebm import EBMGuide
from dbc_lite.guides.gan import GANGuide
from dbc_lite.guides.vae import VAE, VAEGuide

# The guides of Table 2 by the paper's name (chapter "Which generative model?").
GUIDES = {"EBM": EBMGuide, "VAE": VAEGuide, "GAN": GANGuide, "DM": DiffusionGuide}

__all__ = ["GUIDES", "DiffusionGuide", "EBMGuide", "GANGuide", "Guide", "VAE", "VAEGuide",
           "dm_loss", "expert_preference", "score_action_grid"]
