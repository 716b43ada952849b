"""The deterministic policy and its training: BC and DBC in one loop (paper Eq. 1 and 6;
book chapters "Behavioral cloning on MAZE" and "DBC").

    L_total = L_BC + λ · L_DM                                              (Eq. 6)

with ``L_BC = ||â − a||²`` (Eq. 1) and ``L_DM`` from a frozen guide (Eq. 5). ``lam = 0``
is plain BC; ``bc=False`` drops L_BC and trains on ``λ · L_DM`` alone (π_DM of Section
5.4 and the "without BC" rows of Table 2). Many policies of one network at once:
:mod:`dbc_lite.stacked_training`.
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn
from tqdm.auto import tqdm

from dbc_lite import device, validate
from dbc_lite.core.demonstrations import (Demonstrations, Normalizer, check_demonstrations,
                                          normalized_pairs)
from dbc_lite.core.guide import Guide
from dbc_lite.core.nets import (DEPTH, LOSS_SHOWN_EVERY, WIDTH, StepCallback, adam,
                                gradient_step, linear_decay, mean_of_last, mlp,
                                step_callbacks)
from dbc_lite.validate import InputError

# What the policy's loops say they train (:func:`dbc_lite.core.nets.watching`): a policy
# without a guide (BC) or with one (DBC, π_DM).
POLICY, GUIDED_POLICY = "policy", "policy with a guide"


class Policy(nn.Module):
    """An MLP with Tanh hidden layers, orthogonal init and a linear output (the authors' policy).

    It maps normalized observations to normalized actions; :meth:`act` wraps it with the
    normalizers for use in an environment. Its weights are drawn on the CPU and then placed
    on the current device (:mod:`dbc_lite.device`), the same weights on every device.
    """

    def __init__(self, obs_normalizer: Normalizer, action_normalizer: Normalizer,
                 width: int = WIDTH, depth: int = DEPTH):
        super().__init__()
        self.obs_normalizer, self.action_normalizer = obs_normalizer, action_normalizer
        obs_dim, action_dim = len(obs_normalizer.mean), len(action_normalizer.mean)
        self.width, self.depth = width, depth
        self.net = mlp(obs_dim, action_dim, width, depth, nn.Tanh, orthogonal=True)
        self.to(device.current())

    def forward(self, states: torch.Tensor) -> torch.Tensor:
        return self.net(states)

    @torch.no_grad()
    def act(self, obs: np.ndarray) -> np.ndarray:
        """Actions for a batch of raw observations ``(B, obs_dim)``."""
        states = self.obs_normalizer.normalize(torch.as_tensor(obs, dtype=torch.float32))
        on = self.net[0].weight.device  # NumPy and the normalizers are on the CPU
        return self.action_normalizer.denormalize(self.net(states.to(on)).cpu()).numpy()

    def save(self, path, task: str | None = None):
        """Save the network, its normalizers and a manifest to ``path`` atomically
        (:mod:`dbc_lite.checkpoint`); ``task`` is recorded and checked on load."""
        from dbc_lite import checkpoint  # saving sits beside the method, not in it
        return checkpoint.save(path, "policy", self.net.state_dict(),
                               {"width": self.width, "depth": self.depth},
                               len(self.obs_normalizer.mean), len(self.action_normalizer.mean),
                               task, {"obs": self.obs_normalizer,
                                      "action": self.action_normalizer})

    @classmethod
    def load(cls, path, task: str | None = None) -> "Policy":
        """A policy saved by :meth:`save`; it acts exactly as the saved one.

        Raises:
            CheckpointError: not a policy's file, or saved for another task.
        """
        from dbc_lite import checkpoint  # saving sits beside the method, not in it
        c = checkpoint.load(path, "policy", task)
        policy = checkpoint.build(cls, Normalizer.from_saved(c["normalizers"]["obs"]),
                                  Normalizer.from_saved(c["normalizers"]["action"]),
                                  **c["settings"])
        policy.net.load_state_dict(c["state_dict"])
        return policy.eval()


def bc_loss(agent_actions: torch.Tensor, expert_actions: torch.Tensor) -> torch.Tensor:
    """``L_BC = d(a, â)``, the mean squared error (Eq. 1)."""
    return (agent_actions - expert_actions).pow(2).mean()


def check_training(lam: float, bc: bool, has_guide: bool, name: str = "lam") -> None:
    """Raise :class:`~dbc_lite.validate.InputError` for a λ that is not finite and
    non-negative, or a training with nothing to train on."""
    validate.number(name, lam, 0.0)
    if lam > 0 and not has_guide:
        raise InputError(f"{name}={lam} needs a fitted guide (pass guide=...)")
    if not bc and (lam == 0 or not has_guide):
        raise InputError("bc=False needs a guide and lam > 0: there would be no loss")


def check_inputs(demos: Demonstrations, steps: int, lr: float, batch_size: int,
                 width: int, depth: int, guide: Guide | None) -> None:
    """The arguments that :func:`train_policy` and the stacked trainer share."""
    check_demonstrations(demos)
    validate.training(steps, lr, batch_size)
    validate.integer("width", width, 1)
    validate.integer("depth", depth, 0)
    if guide is not None:
        validate.fitted(guide)
        dim = getattr(guide, "dim", None)
        if dim is not None and dim != demos.obs.shape[1] + demos.actions.shape[1]:
            raise InputError(
                f"guide models pairs of size {dim}, but the demonstrations' pairs have "
                f"{demos.obs.shape[1]} + {demos.actions.shape[1]} numbers")
        _check_normalizers(guide, demos)


def _check_normalizers(guide, demos: Demonstrations) -> None:
    """A guide that knows the normalizers of its data (a loaded checkpoint) must have been
    fit on data normalized as these demonstrations are."""
    norms = (getattr(guide, "obs_normalizer", None), getattr(guide, "action_normalizer", None))
    if None in norms:
        return
    for name, norm, x in (("obs", norms[0], demos.obs), ("action", norms[1], demos.actions)):
        ours = Normalizer(x)
        if not (torch.allclose(norm.mean, ours.mean, atol=1e-5)
                and torch.allclose(norm.std, ours.std, atol=1e-5)):
            raise InputError(
                f"guide was fit on data with another {name} normalizer (mean "
                f"{[round(x, 3) for x in norm.mean.tolist()]}) than these demonstrations' "
                f"({[round(x, 3) for x in ours.mean.tolist()]}): its loss would compare "
                "pairs in different units; fit it on these demonstrations")


def train_policy(
    demos: Demonstrations,
    steps: int,
    lr: float,
    guide: Guide | None = None,
    lam: float = 0.0,
    bc: bool = True,
    batch_size: int = 128,
    width: int = WIDTH,
    depth: int = DEPTH,
    seed: int = 0,
    progress: bool = True,
    min_std: float | None = None,
    on_step: StepCallback | None = None,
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
        min_std: zero the states' dimensions of smaller spread (:class:`Normalizer`).
        on_step: called as ``on_step(step, total_loss)`` after every step.

    A guide with an ``observe(states, agent_actions, expert_actions)`` method (the GAN
    of Table 2) is shown each step's detached pairs after the policy's update.

    Returns:
        The trained policy and the per-step history of ``bc_loss``, ``dm_loss``, ``total``.

    Raises ``InputError`` (a ``ValueError``) for a bad argument (a λ that is negative or
    not finite...) and for a loss that became NaN or infinite (naming the step and terms).
    """
    check_inputs(demos, steps, lr, batch_size, width, depth, guide)
    check_training(lam, bc, guide is not None)
    validate.integer("seed", seed, None)
    states, actions, obs_norm, act_norm = normalized_pairs(demos, min_std)
    torch.manual_seed(seed)
    policy = Policy(obs_norm, act_norm, width, depth)
    g = device.generator(seed, states.device)
    opt = adam(policy.parameters(), lr)
    sched = linear_decay(opt, steps)
    history: dict[str, list[float]] = {"bc_loss": [], "dm_loss": [], "total": []}
    use_guide = guide is not None and lam > 0
    callbacks = step_callbacks(GUIDED_POLICY if use_guide else POLICY, on_step)
    bar = tqdm(range(steps), desc="policy", disable=not progress)
    for step in bar:
        idx = torch.randint(0, len(states), (batch_size,), generator=g, device=g.device)
        s, a = states[idx], actions[idx]
        a_hat = policy(s)
        l_bc = bc_loss(a_hat, a)
        l_dm = (guide.loss(s, a_hat, a, generator=g) if use_guide
                else torch.zeros((), device=s.device))
        total = (l_bc if bc else 0.0) + lam * l_dm
        validate.finite_loss(len(history["total"]), total, bc_loss=l_bc, dm_loss=l_dm)
        gradient_step(total, opt, policy.parameters(), sched)
        if use_guide and hasattr(guide, "observe"):
            # Optional hook of guides that learn online (the GAN's discriminator step,
            # chapter "Which generative model?"), on the detached actions of this step.
            guide.observe(s, a_hat.detach(), a)
        history["bc_loss"].append(l_bc.item())
        history["dm_loss"].append(l_dm.item())
        history["total"].append(total.item())
        for callback in callbacks:
            callback(step, history["total"][-1])
        if progress and (step + 1) % LOSS_SHOWN_EVERY == 0:  # the losses of the last steps
            shown = {"L_BC": history["bc_loss"]} | ({"L_DM": history["dm_loss"]}
                                                    if use_guide else {})
            bar.set_postfix({k: f"{mean_of_last(v):.4f}" for k, v in shown.items()})
    policy.eval()
    return policy, history
