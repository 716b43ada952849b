"""Generative models that score state-action pairs and guide the policy (paper Eq. 3-5;
book chapter "DBC: behavioral cloning plus a diffusion-model loss").

A guide is fit on expert pairs, then frozen; its :meth:`loss` compares the policy's pairs
``(s, â)`` with the expert's ``(s, a)`` and is differentiable in ``â`` only. Every
tensor here is normalized (see :class:`dbc_lite.core.demonstrations.Normalizer`).

DBC's diffusion model is the teaching core's (:mod:`dbc_lite.core.guide`). Besides it,
the chapter "Which generative model?" (paper Table 2) uses an energy-based model
(:class:`EBMGuide`), a variational autoencoder (:class:`VAEGuide`) and a GAN
discriminator (:class:`GANGuide`) behind the same interface. Each guide also has

* ``stacked_loss(states, agent_actions, expert_actions, generator)``: the same loss for
  ``K`` policies at once (``agent_actions`` of shape ``(K, B, action_dim)``, the same
  minibatch and the same noise for all), returning ``(K,)`` losses; used by
  :func:`dbc_lite.stacked_training.train_policies_batched`;
* ``score(states, actions)``: one number per pair, lower = more expert-like, used to
  measure how well a fitted model separates expert pairs from shuffled ones.

The GAN is the one guide that is not frozen after :meth:`GANGuide.fit`: its discriminator
trains online against the policy through the optional ``observe`` hook, which
:func:`dbc_lite.core.policy.train_policy` calls after each policy step.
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
