"""Many policies of one network trained at once, each as
:func:`dbc_lite.core.policy.train_policy` trains it (the grids of chapters "Which
generative model?" and "Ablations").

The ``K`` policies' parameters are stacked and run with ``vmap``; one fused Adam steps
them all (Adam is elementwise: ``K`` optimizers), gradients clipped at 0.5 per member.
Members with the same seed share one random stream, so their minibatch is drawn once and
the guide's ``stacked_loss`` gives them the same noise, as one-by-one training would. The
result equals one-by-one training up to floating-point rounding, which grows over
thousands of steps as between two machines: long trainings agree in distribution.
"""

from __future__ import annotations

import copy
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import torch
from tqdm.auto import tqdm

from dbc_lite import device, validate
from dbc_lite.core.demonstrations import Demonstrations, normalized_pairs
from dbc_lite.core.guide import Guide
from dbc_lite.core.nets import (DEPTH, MAX_GRAD_NORM, WIDTH, adam, linear_decay,
                                step_callbacks)
from dbc_lite.core.policy import (GUIDED_POLICY, POLICY, Policy, check_inputs,
                                  check_training)
from dbc_lite.validate import InputError


@dataclass(frozen=True)
class Member:
    """One policy of a batched training: its seed, λ and whether L_BC is included."""

    seed: int
    lam: float = 0.0
    bc: bool = True


def train_policies_batched(demos: Demonstrations, steps: int, lr: float,
                           members: Sequence[Member], guide: Guide | None = None,
                           batch_size: int = 128, width: int = WIDTH, depth: int = DEPTH,
                           progress: bool = True
                           ) -> tuple[list[Policy], dict[str, np.ndarray]]:
    """Train the ``K`` ``members`` in one loop, each as :func:`train_policy` would (Eq. 6;
    the other arguments are its). ``guide``: one fitted, frozen guide with
    ``stacked_loss``, shared by every member with ``lam > 0`` (not one that learns online,
    the GAN: each policy needs its own). Returns the policies in the order of ``members``
    and ``(steps, K)`` histories; raises ``InputError`` as :func:`train_policy` does, or
    for a guide that cannot be shared."""
    check_inputs(demos, steps, lr, batch_size, width, depth, guide)
    _check_stackable(members, guide)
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
    # the watchers' callbacks of each member, as its own train_policy would call them
    callbacks = [step_callbacks(GUIDED_POLICY if guide is not None and m.lam > 0 else POLICY)
                 for m in members]
    for step in tqdm(range(steps), desc=f"{len(members)} policies", disable=not progress):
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
        if any(callbacks):
            for member_callbacks, loss in zip(callbacks, total.tolist()):
                for callback in member_callbacks:
                    callback(step, loss)
    for k, pol in enumerate(policies):
        pol.net.load_state_dict({name: p[k].detach().clone() for name, p in params.items()})
        pol.eval()
    history = {name: torch.stack(h).cpu().numpy() for name, h in
               (("bc_loss", hist_bc), ("dm_loss", hist_dm), ("total", hist_total))}
    return policies, history


def _check_stackable(members: Sequence[Member], guide: Guide | None) -> None:
    if len(members) == 0:
        raise InputError("members is empty: nothing to train")
    for k, m in enumerate(members):
        if not isinstance(m, Member):
            raise InputError(f"members[{k}] must be a Member, got {type(m).__name__}")
        check_training(m.lam, m.bc, guide is not None, f"members[{k}].lam")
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
def _clip_per_member(params: dict, max_norm: float = MAX_GRAD_NORM) -> None:
    """Clip each member's gradient norm at ``max_norm``, as ``clip_grad_norm_`` does for
    one policy."""
    grads = [p.grad for p in params.values()]
    norms = torch.stack([g.pow(2).flatten(1).sum(1) for g in grads]).sum(0).sqrt()
    coef = torch.clamp(max_norm / (norms + 1e-6), max=1.0)
    for g in grads:
        g.mul_(coef.view(-1, *([1] * (g.ndim - 1))))
