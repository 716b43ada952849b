"""The policy and its training loop (L_BC + λ L_DM, paper Eq. 1 and 6), evaluation, and
reproducibility from seeds."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dbc_lite import evaluation as ev
from dbc_lite.envs import get_task
from dbc_lite.core.policy import bc_loss, Policy, train_policy

TINY = {"width": 16, "depth": 1, "batch_size": 32, "progress": False}


# ------------------------------------------------------------------------ losses


def test_bc_loss_is_the_mse():
    a_hat = torch.tensor([[1.0, 2.0], [3.0, 4.0]])
    a = torch.zeros((2, 2))
    assert bc_loss(a_hat, a).item() == pytest.approx((1 + 4 + 9 + 16) / 4)
    g = torch.Generator().manual_seed(0)
    x, y = torch.randn((7, 3), generator=g), torch.randn((7, 3), generator=g)
    by_hand = sum((x[i, j] - y[i, j]) ** 2 for i in range(7) for j in range(3)) / 21
    assert bc_loss(x, y).item() == pytest.approx(by_hand.item(), rel=1e-6)
    assert bc_loss(x, x).item() == 0.0


def test_bc_loss_gradient():
    a_hat = torch.tensor([[1.0, -1.0]], requires_grad=True)
    bc_loss(a_hat, torch.zeros((1, 2))).backward()
    # d/dâ mean((â − a)²) = 2 (â − a) / numel
    torch.testing.assert_close(a_hat.grad, torch.tensor([[1.0, -1.0]]))


# ------------------------------------------------------------------ bad arguments


class _FakeGuide:
    """A guide whose loss pulls the agent's actions towards a fixed target."""

    def __init__(self, target: float = 2.0):
        self.target = target
        self.calls = 0

    def loss(self, states, agent_actions, expert_actions, generator=None):
        self.calls += 1
        assert agent_actions.requires_grad and not expert_actions.requires_grad
        return (agent_actions - self.target).pow(2).mean()


def test_train_policy_rejects_negative_lambda(maze_demos_20):
    with pytest.raises(ValueError, match=r"lam must be a finite number >= 0, got -1"):
        train_policy(maze_demos_20, 5, 1e-3, guide=_FakeGuide(), lam=-1.0, **TINY)


def test_train_policy_rejects_lambda_without_guide(maze_demos_20):
    with pytest.raises(ValueError, match="lam=5.0 needs a fitted guide"):
        train_policy(maze_demos_20, 5, 1e-3, guide=None, lam=5.0, **TINY)


@pytest.mark.parametrize("guide, lam", [(None, 0.0), (_FakeGuide(), 0.0)])
def test_train_policy_rejects_no_bc_without_guide_loss(maze_demos_20, guide, lam):
    with pytest.raises(ValueError, match="bc=False needs a guide and lam > 0"):
        train_policy(maze_demos_20, 5, 1e-3, guide=guide, lam=lam, bc=False, **TINY)


@pytest.mark.parametrize("steps, lr", [(0, 1e-3), (5, 0.0), (5, -1e-3)])
def test_train_policy_rejects_bad_steps_or_lr(maze_demos_20, steps, lr):
    with pytest.raises(ValueError, match=r"(steps must be an integer >= 1|lr must be a finite number > 0), got"):
        train_policy(maze_demos_20, steps, lr, **TINY)


# ---------------------------------------------------------------- training loop


def test_history_total_is_bc_plus_lambda_dm(maze_demos_20):
    guide = _FakeGuide()
    _, hist = train_policy(maze_demos_20, 10, 1e-3, guide=guide, lam=3.0, seed=0, **TINY)
    assert guide.calls == 10
    assert all(len(v) == 10 for v in hist.values())
    for b, d, t in zip(hist["bc_loss"], hist["dm_loss"], hist["total"]):
        assert t == pytest.approx(b + 3.0 * d, rel=1e-5)
    # Plain BC: the guide is not called and L_DM is recorded as 0.
    guide = _FakeGuide()
    _, hist = train_policy(maze_demos_20, 5, 1e-3, guide=guide, lam=0.0, **TINY)
    assert guide.calls == 0 and hist["dm_loss"] == [0.0] * 5
    assert hist["total"] == pytest.approx(hist["bc_loss"])


def test_guide_alone_drives_the_policy(maze_demos_20):
    """bc=False, λ > 0: only the guide's loss is minimized (π_DM of Section 5.4)."""
    policy, hist = train_policy(maze_demos_20, 200, 1e-2, guide=_FakeGuide(2.0), lam=1.0,
                                bc=False, seed=0, **TINY)
    assert hist["total"] == pytest.approx(hist["dm_loss"])
    assert hist["dm_loss"][-1] < 0.1 * hist["dm_loss"][0]
    states = policy.obs_normalizer.normalize(torch.as_tensor(maze_demos_20.obs[:50]))
    with torch.no_grad():
        assert (policy(states) - 2.0).abs().mean().item() < 0.3


def test_bc_loss_decreases(maze_demos_20):
    _, hist = train_policy(maze_demos_20, 200, 1e-3, seed=0, **TINY)
    assert np.mean(hist["bc_loss"][-20:]) < 0.75 * np.mean(hist["bc_loss"][:20])


def test_policy_act_denormalizes(maze_demos_20):
    policy, _ = train_policy(maze_demos_20, 2, 1e-3, seed=0, **TINY)
    obs = maze_demos_20.obs[:4]
    with torch.no_grad():
        z = policy(policy.obs_normalizer.normalize(torch.as_tensor(obs)))
        expected = z * (policy.action_normalizer.std + 1e-8) + policy.action_normalizer.mean
    out = policy.act(obs)
    assert isinstance(out, np.ndarray) and out.shape == (4, 2)
    np.testing.assert_allclose(out, expected.numpy(), rtol=1e-6, atol=1e-7)
    assert not policy.training


def test_policy_architecture(maze_demos_20):
    """Tanh hidden layers, linear output, orthogonal weights and zero biases."""
    from dbc_lite.core.demonstrations import normalized_pairs

    _, _, on, an = normalized_pairs(maze_demos_20)
    torch.manual_seed(0)
    p = Policy(on, an, width=32, depth=3)
    layers = list(p.net)
    linears = [m for m in layers if isinstance(m, torch.nn.Linear)]
    assert [m.in_features for m in linears] == [6, 32, 32, 32]
    assert linears[-1].out_features == 2
    assert sum(isinstance(m, torch.nn.Tanh) for m in layers) == 3
    assert isinstance(layers[-1], torch.nn.Linear)
    w = linears[1].weight.detach()
    gain = 5.0 / 3  # calculate_gain('tanh')
    torch.testing.assert_close(w @ w.T / gain**2, torch.eye(32), atol=1e-4, rtol=0)
    assert all((m.bias == 0).all() for m in linears)


# --------------------------------------------------------------------- evaluation


def _goal_seeking(obs: np.ndarray) -> np.ndarray:
    """A batch-invariant deterministic controller (elementwise numpy)."""
    return np.clip(10.0 * (obs[:, 4:6] - obs[:, :2]) - obs[:, 2:4], -1.0, 1.0)


def test_evaluate_is_independent_of_the_number_of_slots():
    a = ev.evaluate(_goal_seeking, "maze", 6, seed=2, n_envs=6)
    b = ev.evaluate(_goal_seeking, "maze", 6, seed=2, n_envs=2)
    np.testing.assert_array_equal(a.success, b.success)
    np.testing.assert_array_equal(a.lengths, b.lengths)
    np.testing.assert_array_equal(a.final_distance, b.final_distance)
    assert a.success_rate == pytest.approx(100.0 * a.success.mean())


def test_evaluate_records_and_ends_episodes_correctly():
    r = ev.evaluate(_goal_seeking, "maze", 4, seed=0, n_envs=3, record=True)
    max_steps = get_task("maze").max_steps
    for k, (obs, actions) in enumerate(r.trajectories):
        assert len(actions) == r.lengths[k] and len(obs) == r.lengths[k] + 1
        dist = np.linalg.norm(obs[-1, :2] - obs[-1, 4:6])
        assert dist == pytest.approx(r.final_distance[k], rel=1e-5)
        if r.success[k]:
            assert dist <= 0.45
            # The episode ends at the first step within reach of the goal.
            assert (np.linalg.norm(obs[:-1, :2] - obs[:-1, 4:6], axis=1) > 0.45).all()
        else:
            assert r.lengths[k] == max_steps
    with pytest.raises(ValueError, match="n_episodes must be an integer >= 1"):
        ev.evaluate(_goal_seeking, "maze", 0)


def test_evaluation_episodes_are_disjoint_from_expert_seeds():
    assert ev.episode_seed(1, 0) != ev.episode_seed(2, 0)
    expert_seeds = {s * 100_003 + k for s in range(10) for k in range(1000)}
    assert not expert_seeds & {ev.episode_seed(s, k) for s in (1, 2, 3) for k in range(100)}


def test_evaluate_resets_with_the_evaluation_seeds_not_the_experts(monkeypatch):
    """The seeds that evaluate() hands to resets are episode_seed(seed, k), episode by
    episode, and none of them is a seed the expert's demonstrations were collected with."""
    from dbc_lite import envs, experts
    from dbc_lite.experts import maze as maze_experts  # where collect() finds run_episode

    evaluated, collected = [], []
    real_reset_slot, real_run_episode = envs.PointMazeBatch.reset_slot, maze_experts.run_episode

    def spy_reset_slot(self, i, seed, options=None):
        evaluated.append(seed)
        return real_reset_slot(self, i, seed, options)

    def spy_run_episode(env, expert, seed, *args, **kwargs):
        collected.append(seed)
        return real_run_episode(env, expert, seed, *args, **kwargs)

    monkeypatch.setattr(envs.PointMazeBatch, "reset_slot", spy_reset_slot)
    monkeypatch.setattr(maze_experts, "run_episode", spy_run_episode)
    # 5 episodes through 2 slots: slots are refilled as episodes end.
    ev.evaluate(_goal_seeking, "maze", 5, seed=1, n_envs=2)
    assert sorted(evaluated) == sorted(ev.episode_seed(1, k) for k in range(5))
    assert evaluated[:2] == [ev.episode_seed(1, 0), ev.episode_seed(1, 1)]
    for seed in (0, 1):  # the demonstrations' seed, and the evaluation's
        experts.collect("maze", 3, seed=seed, progress=False)
    assert collected and not set(collected) & set(evaluated), "evaluation reuses expert seeds"
    # and the other way round: evaluation seeds 0..3 miss every expert seed 0..9.
    evaluated.clear()
    for seed in range(4):
        ev.evaluate(_goal_seeking, "maze", 2, seed=seed)
    assert not {s * 100_003 + k for s in range(10) for k in range(1000)} & set(evaluated)


# -------------------------------------------------------------- reproducibility


def test_same_seed_same_weights_different_seed_different_weights(maze_demos_20):
    def weights(seed):
        policy, hist = train_policy(maze_demos_20, 20, 1e-3, seed=seed, **TINY)
        return policy, policy.state_dict(), hist

    p1, w1, h1 = weights(3)
    p2, w2, h2 = weights(3)
    _, w3, _ = weights(4)
    assert w1.keys() == w2.keys()
    assert all(torch.equal(w1[k], w2[k]) for k in w1)
    assert h1 == h2
    assert not all(torch.equal(w1[k], w3[k]) for k in w1)

    r1 = ev.evaluate(p1.act, "maze", 8, seed=1)
    r2 = ev.evaluate(p2.act, "maze", 8, seed=1)
    np.testing.assert_array_equal(r1.success, r2.success)
    np.testing.assert_array_equal(r1.lengths, r2.lengths)
    np.testing.assert_array_equal(r1.final_distance, r2.final_distance)


def test_same_seed_same_dbc_policy(maze_demos_20):
    """With a diffusion guide the noise is drawn from the seeded generator too."""
    from dbc_lite.core.demonstrations import normalized_pairs
    from dbc_lite.guides import DiffusionGuide

    s, a, _, _ = normalized_pairs(maze_demos_20)
    guide = DiffusionGuide(6, 2, width=16, depth=1)
    guide.fit(s, a, steps=5, lr=1e-3, batch_size=32, seed=0, progress=False)
    w = [train_policy(maze_demos_20, 10, 1e-3, guide=guide, lam=5.0, seed=seed, **TINY)
         for seed in (1, 1, 2)]
    sd = [p.state_dict() for p, _ in w]
    assert all(torch.equal(sd[0][k], sd[1][k]) for k in sd[0])
    assert w[0][1]["dm_loss"] == w[1][1]["dm_loss"]
    assert w[0][1]["dm_loss"] != w[2][1]["dm_loss"]


# ----------------------------------------------------------- BC on MAZE, end to end


@pytest.mark.slow
def test_bc_beats_a_random_policy_on_maze(maze_demos_50):
    policy, _ = train_policy(maze_demos_50, 1500, 1e-3, seed=1, progress=False)
    bc = ev.evaluate(policy.act, "maze", 30, seed=1)

    rng = np.random.default_rng(0)
    rand = ev.evaluate(lambda obs: rng.uniform(-1.0, 1.0, size=(len(obs), 2)), "maze", 30,
                       seed=1)
    assert bc.success_rate >= rand.success_rate + 30, (bc.success_rate, rand.success_rate)
    assert bc.lengths.mean() < rand.lengths.mean()


def test_on_step_sees_every_step_and_watchers_see_what_trains(maze_demos_20):
    """The loops' per-step callback gets (step, loss) after each step, the loss the history
    keeps; a watcher (how the book's machinery keeps a run's losses) gets the same, under
    the name of what trains."""
    from dbc_lite.core.diffusion import DDPM
    from dbc_lite.core.nets import watching

    seen, watched = [], {}

    def watcher(what):
        watched[what] = []
        return lambda step, loss: watched[what].append((step, loss))

    with watching(watcher):
        _, history = train_policy(maze_demos_20, 7, 1e-3, seed=1, progress=False,
                                  on_step=lambda step, loss: seen.append((step, loss)))
        ddpm = DDPM(maze_demos_20.obs.shape[1] + maze_demos_20.actions.shape[1], 10, 16, 1)
        data = torch.from_numpy(np.concatenate([maze_demos_20.obs, maze_demos_20.actions], 1))
        fitted = []
        losses = ddpm.fit(data, steps=5, lr=1e-3, batch_size=8, progress=False,
                          on_step=lambda step, loss: fitted.append((step, loss)))
    assert seen == list(enumerate(history["total"])) and fitted == list(enumerate(losses))
    assert watched["policy"] == seen
    assert watched.pop("diffusion model") == fitted and list(watched) == ["policy"]
    _, again = train_policy(maze_demos_20, 3, 1e-3, seed=1, progress=False)  # not watched
    assert list(watched) == ["policy"] and len(watched["policy"]) == 7
