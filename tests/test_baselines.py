"""Implicit BC and Diffusion Policy (dbc_lite.baselines; chapter "The benchmark")."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dbc_lite.baselines import dfo_argmin, info_nce_loss, train_diffusion_policy, train_ibc
from dbc_lite.baselines.diffusion_policy import linear_beta_schedule
from dbc_lite.core.demonstrations import Demonstrations


@pytest.mark.parametrize("action_dim", [1, 2])
def test_dfo_finds_the_minimum_of_a_quadratic_energy(action_dim):
    """E(s, a) = ||a − c(s)||², minimum at c(s) = 0.3 + 0.2 s inside the box [−2, 2]."""
    torch.manual_seed(0)
    states = torch.randn(16, action_dim)
    target = 0.3 + 0.2 * states

    def energy(s, a):
        return (a - 0.3 - 0.2 * s).pow(2).sum(-1)

    low, high = -2.0 * torch.ones(action_dim), 2.0 * torch.ones(action_dim)
    best = dfo_argmin(energy, states, low, high, n_samples=1000,
                      generator=torch.Generator().manual_seed(0))
    assert best.shape == (16, action_dim)
    assert (best - target).abs().max() < 0.08


def test_dfo_stays_in_the_box_when_the_minimum_is_outside():
    low, high = torch.tensor([-1.0]), torch.tensor([1.0])
    best = dfo_argmin(lambda s, a: (a - 3.0).pow(2).sum(-1), torch.zeros(4, 1), low, high,
                      generator=torch.Generator().manual_seed(0))
    assert (best <= 1.0).all() and (best > 0.9).all()


def _bimodal_demos(n: int = 4000, seed: int = 0) -> Demonstrations:
    """Actions ±1 (std 0.1) with equal odds, whatever the (random, 1-D) state."""
    rng = np.random.default_rng(seed)
    actions = np.where(rng.random(n) < 0.5, -1.0, 1.0) + 0.1 * rng.standard_normal(n)
    return Demonstrations(rng.standard_normal((n, 1)), actions[:, None], [n])


def test_diffusion_policy_reproduces_a_bimodal_action_distribution():
    demos = _bimodal_demos()
    model, losses = train_diffusion_policy(demos, 1000, 1e-3, batch_size=256, width=128,
                                           depth=2, progress=False)
    assert np.isfinite(losses).all()
    samples = model.act(np.random.default_rng(1).standard_normal((2000, 1)))[:, 0]
    near_minus, near_plus = np.mean(np.abs(samples + 1) < 0.3), np.mean(np.abs(samples - 1) < 0.3)
    between = np.mean(np.abs(samples) < 0.5)
    assert near_minus > 0.3 and near_plus > 0.3, (near_minus, near_plus)
    assert between < 0.1, between


def test_diffusion_policy_schedule_is_pearce_et_al():
    betas = linear_beta_schedule()
    assert len(betas) == 50
    assert betas[0].item() == pytest.approx(1e-4) and betas[-1].item() == pytest.approx(0.02)
    # Linear: every step adds the same (0.02 − 1e-4) / 49.
    torch.testing.assert_close(torch.diff(betas), torch.full((49,), (0.02 - 1e-4) / 49),
                               rtol=1e-4, atol=1e-8)


def test_ibc_learns_a_state_dependent_action():
    """With a = sin(2 s), the energy's minimum must track the expert's action."""
    rng = np.random.default_rng(0)
    s = rng.uniform(-1.5, 1.5, (3000, 1))
    demos = Demonstrations(s, np.sin(2 * s), [3000])
    model, losses = train_ibc(demos, 600, 1e-3, n_counter=64, width=64, depth=2,
                              n_samples=256, progress=False)
    assert np.mean(losses[-50:]) < np.mean(losses[:50])
    probe = np.linspace(-1.2, 1.2, 25)[:, None].astype(np.float32)
    actions = model.act(probe)
    assert actions.shape == (25, 1)
    assert np.abs(actions - np.sin(2 * probe)).mean() < 0.25


def test_info_nce_is_low_when_the_expert_action_has_the_lowest_energy():
    demos = Demonstrations(np.zeros((10, 1)) + np.arange(10)[:, None], np.ones((10, 1)), [10])
    model, _ = train_ibc(demos, 1, 1e-3, n_counter=8, width=8, depth=1, progress=False)
    with torch.no_grad():
        for p in model.net.parameters():
            p.zero_()
    states, actions = torch.zeros(4, 1), torch.zeros(4, 1)
    # Constant energy: the expert is one of 1 + K equally likely candidates.
    assert info_nce_loss(model, states, actions, 8).item() == pytest.approx(np.log(9), rel=1e-5)


def test_baselines_reject_bad_settings():
    demos = _bimodal_demos(100)
    with pytest.raises(ValueError, match="steps"):
        train_ibc(demos, 0, 1e-3, progress=False)
    with pytest.raises(ValueError, match="lr"):
        train_diffusion_policy(demos, 10, 0.0, progress=False)


def test_flush_denormals_zeroes_subnormals_inside_only():
    from dbc_lite.core.nets import flush_denormals

    subnormal = torch.tensor(1e-40)  # below float32's smallest normal, ~1.2e-38
    with flush_denormals():
        assert (subnormal * 1.0).item() == 0.0
    assert (subnormal * 1.0).item() > 0.0  # PyTorch's default again
    # and Implicit BC leaves the mode as it found it
    rng = np.random.default_rng(0)
    s = rng.uniform(-1, 1, (200, 1))
    model, _ = train_ibc(Demonstrations(s, s, [200]), 5, 1e-3, n_counter=8, width=16,
                         depth=1, n_samples=16, progress=False)
    model.act(s[:3].astype(np.float32))
    assert (subnormal * 1.0).item() > 0.0
