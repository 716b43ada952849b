"""DBC's own guide: the diffusion model of the joint ``p(s, a)`` and its loss L_DM (paper
Eq. 3-5; book chapters "A diffusion model of expert state-action pairs" and "DBC"), and
the :class:`Guide` protocol that the policy's training loop needs of any generative model.
"""

from __future__ import annotations

from typing import Protocol

import torch

from dbc_lite import device, validate
from dbc_lite.core.demonstrations import Demonstrations, Normalizer, normalized_pairs
from dbc_lite.core.diffusion import DDPM, antithetic_steps
from dbc_lite.core.nets import freeze
from dbc_lite.validate import InputError


class Guide(Protocol):
    """What the policy's training loop needs from a generative model."""

    def fit(self, states: torch.Tensor, actions: torch.Tensor, steps: int, lr: float,
            batch_size: int = 128, seed: int = 0, progress: bool = True) -> list[float]:
        ...

    def loss(self, states: torch.Tensor, agent_actions: torch.Tensor,
             expert_actions: torch.Tensor, generator: torch.Generator | None = None
             ) -> torch.Tensor:
        ...


def check_pairs(states: torch.Tensor, agent_actions: torch.Tensor,
                expert_actions: torch.Tensor, dim: int | None = None) -> None:
    """Raise :class:`~dbc_lite.validate.InputError` unless the agent's ``(B, A)`` or
    ``(K, B, A)`` actions match the expert's ``(B, A)``, the ``(B, S)`` states have as
    many rows, states and expert actions are finite, and ``S + A == dim`` (the size of
    the pairs the guide models). The agent's actions may be non-finite: the training
    loop stops on the loss they give, naming its step."""
    validate.tensor("states", states, 2)
    validate.tensor("expert_actions", expert_actions, 2, rows=len(states))
    if not isinstance(agent_actions, torch.Tensor) or agent_actions.ndim not in (2, 3) or (
            agent_actions.shape[-2:] != expert_actions.shape):
        shape = tuple(getattr(agent_actions, "shape", ()))
        raise InputError(
            f"agent_actions must have the shape of expert_actions "
            f"{tuple(expert_actions.shape)}, or (K, {expert_actions.shape[0]}, "
            f"{expert_actions.shape[1]}) for K stacked policies; got {shape}")
    if dim is not None and states.shape[1] + expert_actions.shape[1] != dim:
        raise InputError(f"the guide models pairs of size {dim}; states {tuple(states.shape)} "
                         f"and actions {tuple(expert_actions.shape)} make "
                         f"{states.shape[1] + expert_actions.shape[1]}")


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
            ``K`` stacked policies (:func:`dbc_lite.stacked_training.train_policies_batched`), which
            share the minibatch, the steps n and the noise ε, drawn once exactly as for
            one policy; then the ``(K,)`` losses.
    """
    if not isinstance(ddpm, DDPM):
        raise InputError(f"ddpm must be a fitted dbc_lite.core.diffusion.DDPM, got "
                         f"{type(ddpm).__name__}" + (
                             " (is its guide fitted? call fit first)" if ddpm is None else ""))
    check_pairs(states, agent_actions, expert_actions, ddpm.dim)
    stacked = agent_actions.ndim == 3
    k, b = (agent_actions.shape[0] if stacked else 1), states.shape[0]
    n = antithetic_steps(b, ddpm.n_steps, generator, states.device)
    eps = torch.randn((b, ddpm.dim), generator=generator, device=states.device)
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
        validate.integer("obs_dim", obs_dim, 1)
        validate.integer("action_dim", action_dim, 1)
        self.obs_dim, self.action_dim = obs_dim, action_dim
        self.dim, self.width, self.depth = obs_dim + action_dim, width, depth
        self.normalized = normalized
        self.ddpm: DDPM | None = None
        # The normalizers of the data it was fit on, when known (a checkpoint records them).
        self.obs_normalizer = self.action_normalizer = None

    @property
    def fitted(self) -> bool:
        return self.ddpm is not None

    def fit(self, states, actions, steps, lr, batch_size=128, seed=0, progress=True):
        """Train a fresh DDPM on expert pairs (initialized from ``seed``), then freeze it.

        Raises:
            InputError: states or actions not ``(N, obs_dim)`` and ``(N, action_dim)``
                finite tensors, or steps, lr, batch_size out of range.
        """
        validate.pairs(states, actions, self.obs_dim, self.action_dim)
        validate.training(steps, lr, batch_size)
        validate.integer("seed", seed, None)
        torch.manual_seed(seed)
        # Drawn on the CPU, then placed with the data: the same weights on every device.
        self.ddpm = DDPM(self.dim, width=self.width, depth=self.depth).to(states.device)
        losses = self.ddpm.fit(torch.cat([states, actions], 1), steps, lr, batch_size,
                               seed, progress)
        freeze(self.ddpm)
        return losses

    def loss(self, states, agent_actions, expert_actions, generator=None):
        validate.fitted(self)
        return dm_loss(self.ddpm, states, agent_actions, expert_actions, self.normalized,
                       generator)

    def stacked_loss(self, states, agent_actions, expert_actions, generator=None):
        """:func:`dm_loss` for ``K`` stacked policies: ``agent_actions`` is ``(K, B, A)``;
        returns the ``(K,)`` losses."""
        return self.loss(states, agent_actions, expert_actions, generator)

    def save(self, path, task: str | None = None, obs_normalizer=None, action_normalizer=None):
        """Save the fitted DDPM, the normalizers of the data it was fit on (its own, or
        those given) and a manifest to ``path`` atomically (:mod:`dbc_lite.checkpoint`).

        Raises:
            InputError: the guide is not fitted, or its normalizers are unknown.
        """
        validate.fitted(self)
        obs_normalizer = obs_normalizer or self.obs_normalizer
        action_normalizer = action_normalizer or self.action_normalizer
        if obs_normalizer is None or action_normalizer is None:
            raise InputError("DiffusionGuide.save needs the normalizers of the data it was "
                             "fit on: pass obs_normalizer and action_normalizer (from "
                             "dbc_lite.core.demonstrations.normalized_pairs)")
        settings = {"obs_dim": self.obs_dim, "action_dim": self.action_dim,
                    "width": self.width, "depth": self.depth, "normalized": self.normalized,
                    "n_steps": self.ddpm.n_steps}
        from dbc_lite import checkpoint  # saving sits beside the method, not in it
        return checkpoint.save(path, "diffusion_guide", self.ddpm.state_dict(), settings,
                               self.obs_dim, self.action_dim, task,
                               {"obs": obs_normalizer, "action": action_normalizer})

    @classmethod
    def load(cls, path, task: str | None = None) -> "DiffusionGuide":
        """A fitted, frozen guide saved by :meth:`save`, with the normalizers of its data
        (training a policy with it checks that they are the demonstrations' own).

        Raises:
            CheckpointError: not a diffusion guide's file, or saved for another task.
        """
        from dbc_lite import checkpoint  # saving sits beside the method, not in it
        c = checkpoint.load(path, "diffusion_guide", task)
        s = dict(c["settings"])
        n_steps = s.pop("n_steps")
        guide = cls(**s)
        guide.ddpm = checkpoint.build(DDPM, guide.dim, n_steps, guide.width, guide.depth)
        guide.ddpm.load_state_dict(c["state_dict"])
        freeze(guide.ddpm.to(device.current()))
        guide.obs_normalizer = Normalizer.from_saved(c["normalizers"]["obs"])
        guide.action_normalizer = Normalizer.from_saved(c["normalizers"]["action"])
        return guide

    def score(self, states, actions, n_draws: int = 8, generator=None) -> torch.Tensor:
        """Per-pair ``L_diff`` averaged over ``n_draws`` noise draws (lower = more expert-like)."""
        validate.fitted(self)
        check_pairs(states, actions, actions, self.dim)
        x = torch.cat([states, actions], 1)
        with torch.no_grad():
            return torch.stack([
                self.ddpm.diffusion_loss(x, reduction="none", generator=generator)
                for _ in range(n_draws)
            ]).mean(0)


def fit_guide(demos: Demonstrations, steps: int, lr: float, batch_size: int = 128,
              seed: int = 0, width: int = 128, depth: int = 4, normalized: bool = True,
              progress: bool = False) -> DiffusionGuide:
    """A :class:`DiffusionGuide` fit on the demonstrations' normalized pairs (book chapter
    "A diffusion model of expert state-action pairs"): a ``width`` × ``depth``
    ε-network trained for ``steps`` at ``lr``, then frozen. The guide keeps its per-step
    losses (``fit_losses``) and the normalizers of its data (for checkpoints)."""
    states, actions, obs_norm, act_norm = normalized_pairs(demos)
    guide = DiffusionGuide(states.shape[1], actions.shape[1], width, depth,
                           normalized=normalized)
    guide.fit_losses = guide.fit(states, actions, steps, lr, batch_size, seed, progress)
    guide.obs_normalizer, guide.action_normalizer = obs_norm, act_norm
    return guide
