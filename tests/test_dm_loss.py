"""The diffusion-model loss of DBC, L_DM = max(L_agent − L_expert, 0) (paper Eq. 3-5),
recomputed by hand with the same steps and noise that ``dm_loss`` draws."""

from __future__ import annotations

import pytest
import torch
from torch import nn

from dbc_lite.core.diffusion import antithetic_steps, DDPM
from dbc_lite.guides import DiffusionGuide, dm_loss
from dbc_lite.core.nets import freeze

OBS_DIM, ACT_DIM, B, T = 6, 2, 10, 100
SEED = 1234


@pytest.fixture(scope="module")
def ddpm() -> DDPM:
    """A small DDPM, briefly trained so that L_diff depends on the action."""
    g = torch.Generator().manual_seed(0)
    states = torch.randn((256, OBS_DIM), generator=g)
    actions = 0.5 * states[:, :ACT_DIM] + 0.1 * torch.randn((256, ACT_DIM), generator=g)
    torch.manual_seed(0)
    model = DDPM(OBS_DIM + ACT_DIM, n_steps=T, width=32, depth=2)
    model.fit(torch.cat([states, actions], 1), steps=50, batch_size=64, seed=0,
              progress=False)
    return freeze(model)


@pytest.fixture(scope="module")
def batch():
    g = torch.Generator().manual_seed(7)
    states = torch.randn((B, OBS_DIM), generator=g)
    expert = 0.5 * states[:, :ACT_DIM]
    far = expert + 3.0 * torch.randn((B, ACT_DIM), generator=g)
    return states, expert, far


def _by_hand(ddpm, states, agent, expert, seed):
    """L_agent and L_expert with the n and ε that dm_loss draws from a generator."""
    g = torch.Generator().manual_seed(seed)
    n = antithetic_steps(len(states), ddpm.n_steps, g)
    x_agent = torch.cat([states, agent], 1)
    x_expert = torch.cat([states, expert], 1)
    eps = torch.randn(x_agent.shape, generator=g)
    with torch.no_grad():
        l_agent = (ddpm.eps_net(ddpm.q_sample(x_agent, n, eps), n) - eps).pow(2).mean()
        l_expert = (ddpm.eps_net(ddpm.q_sample(x_expert, n, eps), n) - eps).pow(2).mean()
    return l_agent.item(), l_expert.item()


def _dm(ddpm, states, agent, expert, seed, **kwargs):
    return dm_loss(ddpm, states, agent, expert,
                   generator=torch.Generator().manual_seed(seed), **kwargs)


def test_dm_loss_equals_hinge_of_the_difference(ddpm, batch):
    states, expert, far = batch
    l_agent, l_expert = _by_hand(ddpm, states, far, expert, SEED)
    assert l_agent != pytest.approx(l_expert, abs=1e-4), "test inputs too close"
    got = _dm(ddpm, states, far, expert, SEED).item()
    assert got == pytest.approx(max(l_agent - l_expert, 0.0), rel=1e-5, abs=2e-6)
    # Swapping the roles flips the sign of the difference: one of the two is clamped.
    got_swapped = _dm(ddpm, states, expert, far, SEED).item()
    assert got_swapped == pytest.approx(max(l_expert - l_agent, 0.0), rel=1e-5, abs=2e-6)
    assert min(got, got_swapped) == 0.0
    assert max(got, got_swapped) == pytest.approx(abs(l_agent - l_expert), abs=2e-6)


def test_dm_loss_is_taken_on_batch_means_not_per_sample(ddpm, batch):
    """The hinge is applied once to the difference of batch means (REFERENCE §3)."""
    states, expert, far = batch
    # Half the batch far from the expert actions, half slightly off them.
    mixed = torch.cat([far[: B // 2], expert[B // 2:] - 0.5])
    g = torch.Generator().manual_seed(SEED)
    n = antithetic_steps(B, T, g)
    eps = torch.randn((B, OBS_DIM + ACT_DIM), generator=g)
    with torch.no_grad():
        per_agent = ddpm.diffusion_loss(torch.cat([states, mixed], 1), n, eps, "none")
        per_expert = ddpm.diffusion_loss(torch.cat([states, expert], 1), n, eps, "none")
    on_means = max((per_agent.mean() - per_expert.mean()).item(), 0.0)
    got = _dm(ddpm, states, mixed, expert, SEED).item()
    assert got == pytest.approx(on_means, rel=1e-5, abs=2e-6)
    # The inputs are chosen so that a per-sample hinge would give another value.
    per_sample = (per_agent - per_expert).clamp(min=0).mean().item()
    assert abs(per_sample - on_means) > 1e-3
    assert got != pytest.approx(per_sample, abs=1e-4)


def test_dm_loss_is_zero_when_agent_equals_expert(ddpm, batch):
    states, expert, _ = batch
    assert _dm(ddpm, states, expert.clone(), expert, SEED).item() == 0.0
    # Also without a generator (global RNG) and for a single-pair batch.
    assert dm_loss(ddpm, states, expert.clone(), expert).item() == 0.0
    assert dm_loss(ddpm, states[:1], expert[:1].clone(), expert[:1]).item() == 0.0


def test_dm_loss_unnormalized_is_l_agent(ddpm, batch):
    states, expert, far = batch
    l_agent, _ = _by_hand(ddpm, states, far, expert, SEED)
    got = _dm(ddpm, states, far, expert, SEED, normalized=False).item()
    assert got == pytest.approx(l_agent, rel=1e-5)
    # ... which is positive even when â = a, unlike L_DM.
    l_same, _ = _by_hand(ddpm, states, expert, expert, SEED)
    assert _dm(ddpm, states, expert, expert, SEED, normalized=False).item() == pytest.approx(
        l_same, rel=1e-5)
    assert l_same > 0


def test_gradients_reach_the_policy_and_not_the_frozen_ddpm(ddpm, batch):
    states, expert, far = batch
    l_agent, l_expert = _by_hand(ddpm, states, far, expert, SEED)
    agent, other = (far, expert) if l_agent > l_expert else (expert, far)
    assert all(not p.requires_grad for p in ddpm.parameters())

    # A tiny "policy" whose output is the agent's action: a fixed offset it can learn.
    # Whatever .grad the DDPM's parameters hold (freeze drops the last training step's),
    # the policy's backward pass must leave it exactly as it was.
    stale = [None if p.grad is None else p.grad.clone() for p in ddpm.parameters()]
    offset = nn.Parameter(torch.zeros(ACT_DIM))
    agent_actions = agent + offset
    agent_actions.retain_grad()
    loss = _dm(ddpm, states, agent_actions, other, SEED)
    assert loss.item() > 0
    loss.backward()
    assert agent_actions.grad is not None and agent_actions.grad.abs().sum() > 0
    assert offset.grad is not None and offset.grad.abs().sum() > 0
    for p, before in zip(ddpm.parameters(), stale):
        assert (p.grad is None) if before is None else torch.equal(p.grad, before)

    # A small step against the gradient lowers the loss (same n and ε).
    with torch.no_grad():
        lower = _dm(ddpm, states, agent - 1e-2 * agent_actions.grad / agent_actions.grad.norm(),
                    other, SEED)
    assert lower.item() < loss.item()


def test_freshly_frozen_ddpm_gets_no_gradient(batch):
    states, expert, far = batch
    torch.manual_seed(3)
    fresh = freeze(DDPM(OBS_DIM + ACT_DIM, n_steps=T, width=16, depth=1))
    assert all(not p.requires_grad for p in fresh.parameters())
    agent_actions = far.clone().requires_grad_(True)
    loss = dm_loss(fresh, states, agent_actions, expert, normalized=False,
                   generator=torch.Generator().manual_seed(SEED))
    loss.backward()
    assert agent_actions.grad.abs().sum() > 0
    assert all(p.grad is None for p in fresh.parameters())


def test_no_gradient_when_clamped(ddpm, batch):
    states, expert, far = batch
    l_agent, l_expert = _by_hand(ddpm, states, far, expert, SEED)
    agent, other = (expert, far) if l_agent > l_expert else (far, expert)
    agent_actions = agent.clone().requires_grad_(True)
    loss = _dm(ddpm, states, agent_actions, other, SEED)
    assert loss.item() == 0.0
    loss.backward()
    assert agent_actions.grad is None or agent_actions.grad.abs().sum() == 0


def test_dm_loss_rejects_mismatched_shapes(ddpm, batch):
    states, expert, _ = batch
    with pytest.raises(ValueError, match=r"agent_actions must have the shape of expert_actions"):
        dm_loss(ddpm, states, expert[:, :1], expert)
    with pytest.raises(ValueError, match=f"expert_actions must have {B - 1} rows"):
        dm_loss(ddpm, states[:-1], expert, expert)


def test_diffusion_guide_fit_freezes_and_loss_matches_dm_loss(batch):
    states, expert, far = batch
    guide = DiffusionGuide(OBS_DIM, ACT_DIM, width=16, depth=1)
    losses = guide.fit(states, expert, steps=5, lr=1e-3, batch_size=4, seed=0,
                       progress=False)
    assert len(losses) == 5
    assert all(not p.requires_grad for p in guide.ddpm.parameters())
    got = guide.loss(states, far, expert, generator=torch.Generator().manual_seed(SEED))
    assert got.item() == pytest.approx(_dm(guide.ddpm, states, far, expert, SEED).item())
    scores = guide.score(states, expert, n_draws=2,
                         generator=torch.Generator().manual_seed(0))
    assert scores.shape == (B,) and (scores > 0).all()

    unnormalized = DiffusionGuide(OBS_DIM, ACT_DIM, width=16, depth=1, normalized=False)
    unnormalized.ddpm = guide.ddpm
    l_agent, _ = _by_hand(guide.ddpm, states, far, expert, SEED)
    got = unnormalized.loss(states, far, expert, generator=torch.Generator().manual_seed(SEED))
    assert got.item() == pytest.approx(l_agent, rel=1e-5)
