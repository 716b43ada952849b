"""The DDPM of expert pairs: β schedule, forward noising, ε-prediction loss, antithetic
steps, and that a trained model scores expert pairs as more likely than shuffled ones."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch
from torch import nn

from dbc_lite.core import demonstrations
from dbc_lite.core.demonstrations import Normalizer
from dbc_lite.core.guide import DiffusionGuide
from dbc_lite.core.diffusion import antithetic_steps, DDPM, sigmoid_beta_schedule
from dbc_lite.core.nets import freeze
from dbc_lite.guides.landscape import score_action_grid


# ----------------------------------------------------------------------- β schedule


def _sigmoid(x: float) -> float:
    return 1.0 / (1.0 + math.exp(-x))


@pytest.mark.parametrize("T", [10, 1000])
def test_sigmoid_beta_schedule_endpoints_and_monotonic(T):
    betas = sigmoid_beta_schedule(T)
    assert betas.shape == (T,)
    assert betas.dtype == torch.float32
    assert betas[0].item() == pytest.approx(1e-4, rel=1e-6)
    assert betas[-1].item() == pytest.approx(0.02, rel=1e-6)
    assert (torch.diff(betas) > 0).all(), "β must increase strictly"


@pytest.mark.parametrize("T, index", [(1000, 250), (1000, 500), (1000, 900), (11, 5)])
def test_sigmoid_beta_schedule_middle_value(T, index):
    """β_i = 1e-4 + (0.02 − 1e-4) (σ(x_i) − σ(−6)) / (σ(6) − σ(−6)), x_i = −6 + 12 i/(T−1)."""
    x = -6.0 + 12.0 * index / (T - 1)
    expected = 1e-4 + (0.02 - 1e-4) * (_sigmoid(x) - _sigmoid(-6.0)) / (
        _sigmoid(6.0) - _sigmoid(-6.0))
    assert sigmoid_beta_schedule(T)[index].item() == pytest.approx(expected, rel=1e-5)


def test_sigmoid_beta_schedule_custom_range():
    betas = sigmoid_beta_schedule(50, beta_start=0.001, beta_end=0.5)
    assert betas[0].item() == pytest.approx(0.001, rel=1e-6)
    assert betas[-1].item() == pytest.approx(0.5, rel=1e-6)


def test_ddpm_buffers_follow_the_schedule():
    ddpm = DDPM(3, n_steps=100, width=8, depth=1)
    betas = sigmoid_beta_schedule(100)
    torch.testing.assert_close(ddpm.betas, betas)
    torch.testing.assert_close(ddpm.alphas, 1 - betas)
    expected_ab = torch.tensor([math.prod(1 - b for b in betas[: i + 1].tolist())
                                for i in range(100)])
    torch.testing.assert_close(ddpm.alpha_bars, expected_ab, rtol=1e-5, atol=1e-7)
    # ᾱ decreases from ≈ 1 towards 0: the last step is almost pure noise.
    assert ddpm.alpha_bars[0].item() == pytest.approx(1 - 1e-4, rel=1e-6)
    assert (torch.diff(ddpm.alpha_bars) < 0).all()


# ------------------------------------------------------------------ forward noising


@pytest.mark.parametrize("step", [0, 100, 500, 999])
def test_q_sample_mean_and_variance(step):
    """x_n | x_0 ~ N(sqrt(ᾱ_n) x_0, (1 − ᾱ_n) I), checked over many ε draws."""
    ddpm = DDPM(3, n_steps=1000, width=8, depth=1)
    g = torch.Generator().manual_seed(step)
    m = 200_000
    x0 = torch.tensor([1.5, -2.0, 0.3]).expand(m, 3)
    n = torch.full((m,), step, dtype=torch.long)
    eps = torch.randn((m, 3), generator=g)
    xn = ddpm.q_sample(x0, n, eps)
    ab = ddpm.alpha_bars[step].item()
    var = 1 - ab
    # Standard error of the mean is sqrt(var / m); allow 5 of them (plus float slack).
    tol = 5 * math.sqrt(var / m) + 1e-6
    torch.testing.assert_close(xn.mean(0), math.sqrt(ab) * x0[0], atol=tol, rtol=0)
    torch.testing.assert_close(xn.var(0), torch.full((3,), var), rtol=0.02, atol=1e-7)


def test_q_sample_per_sample_steps():
    """Each row uses its own step's ᾱ."""
    ddpm = DDPM(2, n_steps=10, width=8, depth=1)
    x0 = torch.tensor([[1.0, 2.0], [1.0, 2.0]])
    eps = torch.tensor([[0.5, -1.0], [0.5, -1.0]])
    n = torch.tensor([0, 9])
    xn = ddpm.q_sample(x0, n, eps)
    for i in range(2):
        ab = ddpm.alpha_bars[n[i]]
        torch.testing.assert_close(xn[i], ab.sqrt() * x0[i] + (1 - ab).sqrt() * eps[i])
    assert not torch.allclose(xn[0], xn[1])


# -------------------------------------------------------------------------- L_diff


class _ConstantNet(nn.Module):
    """A fake ε-network that returns a fixed tensor, whatever its input."""

    def __init__(self, out: torch.Tensor):
        super().__init__()
        self.out = out
        self.calls = []

    def forward(self, x, n):
        self.calls.append((x.clone(), n.clone()))
        return self.out


class _OracleNet(nn.Module):
    """The perfect ε-predictor for known clean samples: ε = (x_n − sqrt(ᾱ) x_0)/sqrt(1−ᾱ)."""

    def __init__(self, x0: torch.Tensor, alpha_bars: torch.Tensor):
        super().__init__()
        self.x0, self.alpha_bars = x0, alpha_bars

    def forward(self, x, n):
        ab = self.alpha_bars[n].unsqueeze(-1)
        return (x - ab.sqrt() * self.x0) / (1 - ab).sqrt()


def test_diffusion_loss_is_zero_for_the_true_noise():
    ddpm = DDPM(4, n_steps=50, width=8, depth=1)
    g = torch.Generator().manual_seed(0)
    x0 = torch.randn((16, 4), generator=g)
    eps = torch.randn((16, 4), generator=g)
    n = torch.randint(0, 50, (16,), generator=g)
    ddpm.eps_net = _ConstantNet(eps)
    assert ddpm.diffusion_loss(x0, n, eps).item() == 0.0
    # The network saw x_n = q_sample(x0, n, eps) and the steps n.
    seen_x, seen_n = ddpm.eps_net.calls[0]
    torch.testing.assert_close(seen_x, ddpm.q_sample(x0, n, eps))
    assert torch.equal(seen_n, n)


def test_diffusion_loss_is_zero_for_an_oracle_with_random_steps_and_noise():
    """With n and ε drawn inside diffusion_loss, the analytic oracle still gives ≈ 0."""
    ddpm = DDPM(4, n_steps=1000, width=8, depth=1)
    g = torch.Generator().manual_seed(1)
    x0 = torch.randn((64, 4), generator=g)
    ddpm.eps_net = _OracleNet(x0, ddpm.alpha_bars)
    per_sample = ddpm.diffusion_loss(x0, reduction="none", generator=g)
    assert per_sample.shape == (64,)
    assert per_sample.max().item() < 1e-6


def test_diffusion_loss_equation_and_reductions():
    """L_diff = ||ε̂ − ε||² averaged over dimensions; 'mean' also averages the batch."""
    ddpm = DDPM(2, n_steps=10, width=8, depth=1)
    x0 = torch.zeros((3, 2))
    eps = torch.tensor([[1.0, 0.0], [0.0, 2.0], [1.0, 1.0]])
    pred = torch.tensor([[0.0, 0.0], [0.0, 0.0], [2.0, 3.0]])
    ddpm.eps_net = _ConstantNet(pred)
    n = torch.tensor([0, 5, 9])
    per_sample = ddpm.diffusion_loss(x0, n, eps, reduction="none")
    torch.testing.assert_close(per_sample, torch.tensor([0.5, 2.0, 2.5]))
    assert ddpm.diffusion_loss(x0, n, eps).item() == pytest.approx(5.0 / 3)
    with pytest.raises(ValueError, match="reduction must be 'mean' or 'none'"):
        ddpm.diffusion_loss(x0, n, eps, reduction="sum")


@pytest.mark.parametrize("bad_shape", [(5, 3), (5, 5), (4,), (2, 4, 4)])
def test_diffusion_loss_rejects_wrong_dimension(bad_shape):
    ddpm = DDPM(4, n_steps=10, width=8, depth=1)
    with pytest.raises(ValueError, match=r"x0 must have shape \(B, 4\)"):
        ddpm.diffusion_loss(torch.zeros(bad_shape))


# -------------------------------------------------------------- antithetic steps


@pytest.mark.parametrize("batch", [2, 8, 128])
def test_antithetic_steps_pair_n_with_T_minus_1_minus_n(batch):
    T = 1000
    n = antithetic_steps(batch, T, torch.Generator().manual_seed(3))
    assert n.shape == (batch,)
    assert n.dtype == torch.long
    assert ((n >= 0) & (n < T)).all()
    half = batch // 2
    assert torch.equal(n[:half] + n[half:], torch.full((half,), T - 1))


def test_antithetic_steps_odd_batch():
    T = 50
    n = antithetic_steps(7, T, torch.Generator().manual_seed(0))
    assert n.shape == (7,)
    # The first 4 are drawn; the last 3 mirror the first 3.
    assert torch.equal(n[4:], T - 1 - n[:3])


def test_antithetic_steps_reproducible_and_cover_the_range():
    a = antithetic_steps(4000, 10, torch.Generator().manual_seed(5))
    b = antithetic_steps(4000, 10, torch.Generator().manual_seed(5))
    c = antithetic_steps(4000, 10, torch.Generator().manual_seed(6))
    assert torch.equal(a, b)
    assert not torch.equal(a, c)
    assert set(a.tolist()) == set(range(10))
    # Antithetic pairs make the mean step exactly (T − 1)/2.
    assert a.double().mean().item() == pytest.approx(4.5)


# ------------------------------------------------------------------------ training


def test_fit_rejects_nan_before_training():
    ddpm = DDPM(3, n_steps=10, width=8, depth=1)
    before = {k: v.clone() for k, v in ddpm.state_dict().items()}
    x = torch.zeros((20, 3))
    x[4, 1] = float("nan")
    with pytest.raises(ValueError, match="NaN or infinite"):
        ddpm.fit(x, steps=5, progress=False)
    x[4, 1] = float("inf")
    with pytest.raises(ValueError, match="NaN or infinite"):
        ddpm.fit(x, steps=5, progress=False)
    after = ddpm.state_dict()
    assert all(torch.equal(before[k], after[k]) for k in before), "parameters changed"


def test_fit_rejects_wrong_shape():
    ddpm = DDPM(3, n_steps=10, width=8, depth=1)
    with pytest.raises(ValueError, match=r"data must have shape \(N, 3\)"):
        ddpm.fit(torch.zeros((20, 4)), steps=5, progress=False)


def test_fit_is_reproducible_and_freeze_stops_gradients():
    x = torch.randn((64, 3), generator=torch.Generator().manual_seed(0))
    runs = []
    for _ in range(2):
        torch.manual_seed(0)
        ddpm = DDPM(3, n_steps=20, width=16, depth=2)
        losses = ddpm.fit(x, steps=20, batch_size=16, seed=4, progress=False)
        runs.append((losses, ddpm))
    assert len(runs[0][0]) == 20
    assert runs[0][0] == runs[1][0]
    sd0, sd1 = runs[0][1].state_dict(), runs[1][1].state_dict()
    assert all(torch.equal(sd0[k], sd1[k]) for k in sd0)
    ddpm = freeze(runs[0][1])
    assert not ddpm.training
    assert all(not p.requires_grad for p in ddpm.parameters())


class _GaussianEpsNet(nn.Module):
    """The exact ε-predictor for data x_0 ~ N(μ, diag σ²): E[ε | x_n] =
    sqrt(1 − ᾱ_n) (x_n − sqrt(ᾱ_n) μ) / (ᾱ_n σ² + 1 − ᾱ_n)."""

    def __init__(self, mu: torch.Tensor, sigma: torch.Tensor, alpha_bars: torch.Tensor):
        super().__init__()
        self.mu, self.var, self.alpha_bars = mu, sigma**2, alpha_bars

    def forward(self, x, n):
        ab = self.alpha_bars[n].unsqueeze(-1)
        return (1 - ab).sqrt() * (x - ab.sqrt() * self.mu) / (ab * self.var + 1 - ab)


def test_sample_recovers_a_gaussian_through_the_analytic_eps_network():
    """Ancestral sampling with the exact ε of N(μ, σ²) returns samples of N(μ, σ²)."""
    ddpm = DDPM(2, n_steps=1000, width=8, depth=1)
    mu, sigma = torch.tensor([1.5, -0.5]), torch.tensor([0.5, 2.0])
    ddpm.eps_net = _GaussianEpsNet(mu, sigma, ddpm.alpha_bars)
    m = 10_000
    s = ddpm.sample(m, generator=torch.Generator().manual_seed(0))
    assert s.shape == (m, 2)
    # 5 standard errors of the mean; the standard deviation within 4 %.
    torch.testing.assert_close(s.mean(0), mu, atol=(5 * sigma / math.sqrt(m)).max().item(),
                               rtol=0)
    torch.testing.assert_close(s.std(0), sigma, rtol=0.04, atol=0)


def test_sample_shape_and_finite():
    ddpm = DDPM(3, n_steps=20, width=8, depth=1)
    s = ddpm.sample(5, generator=torch.Generator().manual_seed(0))
    assert s.shape == (5, 3)
    assert torch.isfinite(s).all()


@pytest.mark.slow
def test_trained_ddpm_prefers_expert_pairs_over_shuffled(maze_demos_20):
    """After training on expert (s, a), L_diff is lower on them than on (s, a_shuffled),
    with the same steps and noise for both, in every one of several draws."""
    states, actions, _, _ = demonstrations.normalized_pairs(maze_demos_20)
    x = torch.cat([states, actions], 1)
    torch.manual_seed(0)
    ddpm = DDPM(x.shape[1], n_steps=1000, width=64, depth=4)
    losses = ddpm.fit(x, steps=2000, lr=1e-3, batch_size=128, seed=0, progress=False)
    assert sum(losses[-100:]) / 100 < sum(losses[:100]) / 100
    freeze(ddpm)

    g = torch.Generator().manual_seed(1)
    perm = torch.randperm(len(x), generator=g)
    x_shuffled = torch.cat([states, actions[perm]], 1)
    expert, shuffled = [], []
    with torch.no_grad():
        for _ in range(8):
            n = antithetic_steps(len(x), ddpm.n_steps, g)
            eps = torch.randn(x.shape, generator=g)
            expert.append(ddpm.diffusion_loss(x, n, eps).item())
            shuffled.append(ddpm.diffusion_loss(x_shuffled, n, eps).item())
    diffs = torch.tensor(shuffled) - torch.tensor(expert)
    assert (diffs > 0).all(), f"expert pairs not preferred in every draw: {diffs.tolist()}"
    assert sum(shuffled) / 8 > sum(expert) / 8

    # An untrained model of the same size does not tell them apart this clearly.
    torch.manual_seed(0)
    untrained = freeze(DDPM(x.shape[1], n_steps=1000, width=64, depth=4))
    with torch.no_grad():
        n = antithetic_steps(len(x), 1000, g)
        eps = torch.randn(x.shape, generator=g)
        gap_untrained = (untrained.diffusion_loss(x_shuffled, n, eps)
                         - untrained.diffusion_loss(x, n, eps)).item()
    assert abs(gap_untrained) < diffs.mean().item()


# ----------------------------------------------------------- loss landscape


def test_score_action_grid_is_the_squared_distance_to_the_experts_action():
    rng = np.random.default_rng(0)
    obs_norm = Normalizer(rng.normal([1.0, -2.0], [0.5, 2.0], size=(500, 2)))
    act_norm = Normalizer(rng.normal([0.2, -0.1], [0.4, 0.3], size=(500, 2)))
    obs, expert_action = np.array([1.2, -1.0], np.float32), torch.tensor([0.3, -0.5])
    x_star = torch.cat([obs_norm.normalize(torch.as_tensor(obs)), act_norm.normalize(expert_action)])
    guide = DiffusionGuide(2, 2)
    guide.ddpm = DDPM(4, n_steps=100, width=8, depth=1)
    guide.ddpm.eps_net = _OracleNet(x_star, guide.ddpm.alpha_bars)  # every expert pair is x*

    gx, gy, values = score_action_grid(guide, obs_norm, act_norm, obs, resolution=21, n_draws=4)
    axis = np.linspace(-1, 1, 21, dtype=np.float32)
    np.testing.assert_array_equal(gx[0], axis)
    np.testing.assert_array_equal(gy[:, 0], axis)
    grid = torch.as_tensor(np.stack([gx.ravel(), gy.ravel()], 1))
    dist2 = (act_norm.normalize(grid) - x_star[2:]).pow(2).sum(1).numpy().reshape(gx.shape)
    # One constant for the whole grid: the draws (steps n) are shared by all its points.
    scale = values.sum() / dist2.sum()
    assert scale > 0
    np.testing.assert_allclose(values, scale * dist2, rtol=1e-4, atol=1e-7)
    i, j = np.unravel_index(values.argmin(), values.shape)
    assert (gx[i, j], gy[i, j]) == pytest.approx((0.3, -0.5), abs=1e-6)
    # Another state: every action scores worse, by the same amount.
    _, _, elsewhere = score_action_grid(guide, obs_norm, act_norm, obs + 1.0, resolution=21,
                                        n_draws=4)
    gap = elsewhere - values
    assert gap.min() > 0
    np.testing.assert_allclose(gap, gap.mean(), rtol=1e-3)
