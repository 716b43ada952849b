"""The deterministic policy and its training: BC and DBC in one loop (paper Eq. 1 and 6;
book chapters "Behavioral cloning on MAZE" and "DBC").

    L_total = L_BC + λ · L_DM                                              (Eq. 6)

with ``L_BC = ||â − a||²`` (Eq. 1) and ``L_DM`` from a frozen guide (Eq. 5). ``lam = 0``
is plain BC; ``bc=False`` drops L_BC and trains on ``λ · L_DM`` alone (π_DM of Section
5.4 and the "without BC" rows of Table 2).

Stacked training (:func:`train_policies_batched`; chapters "Which generative model?" and
"Ablations", whose grids are many small trainings of the same network): the ``K``
policies' parameters are stacked (``torch.func.stack_module_state``) and run with ``vmap``
over ``torch.func.functional_call``; one fused Adam steps all of them (Adam is
elementwise, so this equals ``K`` optimizers), and gradients are clipped at 0.5 per
member. Each member is initialized as ``train_policy(seed=member.seed)`` does and draws
the same minibatches and guide noise: members with the same seed that use the guide share
one random stream (``train_policy`` would draw the same numbers for each), so their
minibatch is drawn once and the guide is evaluated once on all of them with
``stacked_loss`` (the same noise for all, as one-by-one training gives each). The result
equals one-by-one training up to floating-point rounding (batched matrix products round
differently); over thousands of steps these differences grow, as between two machines, so
long trainings agree in distribution, not bit for bit.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import torch
from torch import nn
from tqdm.auto import tqdm

from dbc_lite import checkpoint, device, loss_traces, validate
from dbc_lite.data import Demonstrations, Normalizer, normalized_pairs
from dbc_lite.guides import Guide
from dbc_lite.nets import adam, gradient_step, linear_decay, mlp
from dbc_lite.validate import InputError


class Policy(nn.Module):
    """An MLP with Tanh hidden layers, orthogonal init and a linear output (the authors' policy).

    It maps normalized observations to normalized actions; :meth:`act` wraps it with the
    normalizers for use in an environment. Its weights are drawn on the CPU and then placed
    on the current device (:mod:`dbc_lite.device`), the same weights on every device.
    """

    def __init__(self, obs_normalizer: Normalizer, action_normalizer: Normalizer,
                 width: int = 256, depth: int = 3):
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
        c = checkpoint.load(path, "policy", task)
        policy = checkpoint.build(cls, c["normalizers"]["obs"], c["normalizers"]["action"],
                                  **c["settings"])
        policy.net.load_state_dict(c["state_dict"])
        return policy.eval()


def bc_loss(agent_actions: torch.Tensor, expert_actions: torch.Tensor) -> torch.Tensor:
    """``L_BC = d(a, â)``, the mean squared error (Eq. 1)."""
    return (agent_actions - expert_actions).pow(2).mean()


def _check_training(lam: float, bc: bool, has_guide: bool, name: str = "lam") -> None:
    """Raise :class:`~dbc_lite.validate.InputError` for a λ that is not finite and
    non-negative, or a training with nothing to train on."""
    validate.number(name, lam, 0.0)
    if lam > 0 and not has_guide:
        raise InputError(f"{name}={lam} needs a fitted guide (pass guide=...)")
    if not bc and (lam == 0 or not has_guide):
        raise InputError("bc=False needs a guide and lam > 0: there would be no loss")


def _check_inputs(demos: Demonstrations, steps: int, lr: float, batch_size: int,
                  width: int, depth: int, guide: Guide | None, members: Sequence,
                  stacked: bool = False) -> None:
    """The arguments of :func:`train_policy` (one member) and
    :func:`train_policies_batched` (``stacked``)."""
    validate.demonstrations(demos)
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
    if stacked:
        _check_stackable(members, guide)
    else:
        _check_training(members[0].lam, members[0].bc, guide is not None)
        validate.integer("seed", members[0].seed, None)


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
    width: int = 256,
    depth: int = 3,
    seed: int = 0,
    progress: bool = True,
    min_std: float | None = None,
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

    A guide with an ``observe(states, agent_actions, expert_actions)`` method (the GAN
    of Table 2) is shown each step's detached pairs after the policy's update.

    Returns:
        The trained policy and the per-step history of ``bc_loss``, ``dm_loss``, ``total``.

    Raises ``InputError`` (a ``ValueError``) for a bad argument (a λ that is negative or
    not finite...) and for a loss that became NaN or infinite (naming the step and terms).
    """
    _check_inputs(demos, steps, lr, batch_size, width, depth, guide, [Member(seed, lam, bc)])
    states, actions, obs_norm, act_norm = normalized_pairs(demos, min_std)
    torch.manual_seed(seed)
    policy = Policy(obs_norm, act_norm, width, depth)
    g = device.generator(seed, states.device)
    opt = adam(policy.parameters(), lr)
    sched = linear_decay(opt, steps)
    history: dict[str, list[float]] = {"bc_loss": [], "dm_loss": [], "total": []}
    use_guide = guide is not None and lam > 0
    for _ in tqdm(range(steps), desc="policy", disable=not progress):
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
    policy.eval()
    loss_traces.record(loss_traces.GUIDED_POLICY if use_guide else loss_traces.POLICY,
                       history["total"])
    return policy, history


@dataclass(frozen=True)
class Member:
    """One policy of a batched training: its seed, λ and whether L_BC is included."""

    seed: int
    lam: float = 0.0
    bc: bool = True


def train_policies_batched(demos: Demonstrations, steps: int, lr: float,
                           members: Sequence[Member], guide: Guide | None = None,
                           batch_size: int = 128, width: int = 256, depth: int = 3,
                           progress: bool = True
                           ) -> tuple[list[Policy], dict[str, np.ndarray]]:
    """Train ``K`` policies in one loop, each as :func:`train_policy` would (Eq. 6), by
    stacking them (see the module's docstring); equal to one-by-one training up to
    floating-point rounding.

    Args:
        members: the policies to train.
        guide: one fitted, frozen guide shared by every member with ``lam > 0``; it needs
            ``stacked_loss``. Guides that learn online (``observe``, the GAN) are not
            supported: each policy needs its own discriminator; use :func:`train_policy`.
        demos, steps, lr, batch_size, width, depth, progress: as in :func:`train_policy`.

    Returns:
        The policies in the order of ``members``; ``(steps, K)`` histories as
        :func:`train_policy`'s. Raises ``InputError`` as it does, or for a guide that
        cannot be shared.
    """
    _check_inputs(demos, steps, lr, batch_size, width, depth, guide, members, stacked=True)
    states, actions, obs_norm, act_norm = normalized_pairs(demos)
    policies = []
    for m in members:
        torch.manual_seed(m.seed)
        policies.append(Policy(obs_norm, act_norm, width, depth))
    params, buffers, stacked_forward = _stack(policies)
    opt = adam(list(params.values()), lr)
    sched = linear_decay(opt, steps)
    on = states.device
    streams, gens, inverse = _random_streams(members, on)
    lam = torch.tensor([m.lam for m in members], device=on)
    bc_weight = torch.tensor([1.0 if m.bc else 0.0 for m in members], device=on)
    hist_bc, hist_dm, hist_total = [], [], []
    for _ in tqdm(range(steps), desc=f"{len(members)} policies", disable=not progress):
        # One minibatch per random stream, as each member's train_policy would draw it.
        batches = [(key, ks, *_minibatch(states, actions, batch_size, gens[key]))
                   for key, ks in streams.items()]
        s_all = torch.cat([s.expand(len(ks), -1, -1) for _, ks, s, _ in batches])[inverse]
        a_all = torch.cat([a.expand(len(ks), -1, -1) for _, ks, _, a in batches])[inverse]
        a_hat = stacked_forward(params, buffers, s_all)
        l_bc = (a_hat - a_all).pow(2).mean((1, 2))
        l_dm = torch.cat([guide.stacked_loss(s, a_hat[ks], a, generator=gens[key]) if key[1]
                          else torch.zeros(len(ks), device=on)
                          for key, ks, s, a in batches])[inverse]
        total = bc_weight * l_bc + lam * l_dm
        validate.finite_loss(len(hist_total), total, bc_loss=l_bc, dm_loss=l_dm)
        opt.zero_grad()
        total.sum().backward()  # members share no parameters: each gets its own gradient
        _clip_per_member(params)
        opt.step()
        sched.step()
        hist_bc.append(l_bc.detach())
        hist_dm.append(l_dm.detach())
        hist_total.append(total.detach())
    for k, pol in enumerate(policies):
        pol.net.load_state_dict({name: p[k].detach().clone() for name, p in params.items()})
        pol.eval()
    history = {name: torch.stack(h).cpu().numpy() for name, h in
               (("bc_loss", hist_bc), ("dm_loss", hist_dm), ("total", hist_total))}
    for k, m in enumerate(members):  # as each member's train_policy records it
        guided = guide is not None and m.lam > 0
        loss_traces.record(loss_traces.GUIDED_POLICY if guided else loss_traces.POLICY,
                           history["total"][:, k])
    return policies, history


def _check_stackable(members: Sequence[Member], guide: Guide | None) -> None:
    if len(members) == 0:
        raise InputError("members is empty: nothing to train")
    for k, m in enumerate(members):
        if not isinstance(m, Member):
            raise InputError(f"members[{k}] must be a Member, got {type(m).__name__}")
        _check_training(m.lam, m.bc, guide is not None, f"members[{k}].lam")
        validate.integer(f"members[{k}].seed", m.seed, None)
    if guide is not None and any(m.lam > 0 for m in members):
        if hasattr(guide, "observe") or not hasattr(guide, "stacked_loss"):
            raise InputError(f"{type(guide).__name__} cannot be shared by stacked policies "
                             "(it learns online or has no stacked_loss); use train_policy")


def _minibatch(states: torch.Tensor, actions: torch.Tensor, batch_size: int,
               generator: torch.Generator) -> tuple[torch.Tensor, torch.Tensor]:
    idx = torch.randint(0, len(states), (batch_size,), generator=generator,
                        device=generator.device)
    return states[idx], actions[idx]


def _stack(policies: list[Policy]):
    """The policies' parameters and buffers stacked, and their networks as one
    ``vmap``-ed function ``(params, buffers, states (K, B, S)) -> actions (K, B, A)``."""
    params, buffers = torch.func.stack_module_state([p.net for p in policies])
    base = copy.deepcopy(policies[0].net).to("meta")

    def forward(p, b, x):
        return torch.func.functional_call(base, (p, b), (x,))

    return params, buffers, torch.vmap(forward)


def _random_streams(members: Sequence[Member], on: torch.device):
    """One random stream per (seed, uses the guide), in the order of first appearance:
    the members of each stream, its generator (on the device ``on``), and the permutation
    back to members."""
    streams: dict[tuple[int, bool], list[int]] = {}
    for k, m in enumerate(members):
        streams.setdefault((m.seed, m.lam > 0), []).append(k)
    gens = {key: device.generator(key[0], on) for key in streams}
    order = torch.tensor([k for ks in streams.values() for k in ks], device=on)
    inverse = torch.empty_like(order)
    inverse[order] = torch.arange(len(order), device=on)
    return streams, gens, inverse


@torch.no_grad()
def _clip_per_member(params: dict, max_norm: float = 0.5) -> None:
    """Clip each member's gradient norm at ``max_norm``, as ``clip_grad_norm_`` does for
    one policy."""
    grads = [p.grad for p in params.values()]
    norms = torch.stack([g.pow(2).flatten(1).sum(1) for g in grads]).sum(0).sqrt()
    coef = torch.clamp(max_norm / (norms + 1e-6), max=1.0)
    for g in grads:
        g.mul_(coef.view(-1, *([1] * (g.ndim - 1))))
