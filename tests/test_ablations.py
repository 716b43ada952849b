"""The generative-model guides of Table 2 (EBM, VAE, GAN beside DM) and the stacked
training of many policies (chapters "Which generative model?" and "Ablations")."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from dbc_book import results
from dbc_book.experiments import generative_models
from dbc_lite.core.demonstrations import normalized_pairs
from dbc_lite.guides import (DiffusionGuide, EBMGuide, GANGuide, VAEGuide,
                             expert_preference)
from dbc_lite.stacked_training import Member, train_policies_batched
from dbc_lite.core.policy import train_policy

FIT_STEPS = 300
# The DDPM scores each pair by its L_diff over a few noise draws, a noisy score: 300
# steps leave its preference for expert pairs at 0.53 to 0.58 (chance 0.5), 2000 at 0.59
# to 0.62, with a standard error of 0.01 on a test's 2488 pairs.
DM_FIT_STEPS = 2000
# A preference counts when it is this many standard errors above chance.
CHANCE_MARGIN_SE = 5.0


def _guide(name: str, states: torch.Tensor, actions: torch.Tensor):
    """A guide after a short fit; the GAN's discriminator trains online against a
    stand-in policy that outputs shuffled expert actions."""
    obs_dim, action_dim = states.shape[1], actions.shape[1]
    guide = {"DM": lambda: DiffusionGuide(obs_dim, action_dim, width=64, depth=3),
             "EBM": lambda: EBMGuide(obs_dim, action_dim, width=64, depth=2, n_negatives=16),
             "VAE": lambda: VAEGuide(obs_dim, action_dim, latent_dim=3, width=64),
             "GAN": lambda: GANGuide(obs_dim, action_dim, width=64, lr=1e-3)}[name]()
    guide.fit(states, actions, DM_FIT_STEPS if name == "DM" else FIT_STEPS, 3e-3,
              batch_size=128, seed=0, progress=False)
    if name == "GAN":
        g = torch.Generator().manual_seed(0)
        for _ in range(FIT_STEPS):
            idx = torch.randint(0, len(states), (128,), generator=g)
            fake = actions[torch.randint(0, len(states), (128,), generator=g)]
            guide.observe(states[idx], fake, actions[idx])
    return guide


@pytest.fixture(scope="module")
def pairs(maze_demos_20):
    states, actions, _, _ = normalized_pairs(maze_demos_20)
    return states, actions


@pytest.fixture(scope="module")
def fitted(pairs):
    return {name: _guide(name, *pairs) for name in generative_models.GUIDES}


def _chance_threshold(n_pairs: int) -> float:
    """Chance (0.5) plus CHANCE_MARGIN_SE standard errors of a share of n_pairs coin
    flips (sqrt(0.25 / n)): a guide that cannot tell the pairs apart stays below it."""
    return 0.5 + CHANCE_MARGIN_SE * math.sqrt(0.25 / n_pairs)


@pytest.mark.parametrize("name", generative_models.GUIDES)
def test_guide_scores_expert_pairs_better_than_shuffled(fitted, pairs, name):
    states, actions = pairs
    n = len(states)
    pref = expert_preference(fitted[name], states, actions, "shuffled", n_pairs=n)
    assert pref > _chance_threshold(n), (
        f"{name}: preference {pref:.3f} of expert against shuffled pairs, not "
        f"{CHANCE_MARGIN_SE:g} standard errors above chance ({_chance_threshold(n):.3f})")


def test_a_diffusion_model_of_shuffled_pairs_prefers_nothing(pairs):
    """The check above fails for a broken guide: a DDPM fit on pairs whose actions were
    shuffled learns no link between state and action, and stays below the threshold."""
    states, actions = pairs
    perm = torch.randperm(len(actions), generator=torch.Generator().manual_seed(0))
    broken = DiffusionGuide(states.shape[1], actions.shape[1], width=64, depth=3)
    broken.fit(states, actions[perm], DM_FIT_STEPS, 3e-3, batch_size=128, seed=0,
               progress=False)
    pref = expert_preference(broken, states, actions, "shuffled", n_pairs=len(states))
    assert abs(pref - 0.5) < _chance_threshold(len(states)) - 0.5, pref


@pytest.mark.parametrize("name", generative_models.GUIDES)
def test_guide_loss_has_gradients_toward_the_actions_only(fitted, pairs, name):
    states, actions = pairs
    guide = fitted[name]
    g = torch.Generator().manual_seed(1)
    s, a = states[:64], actions[:64]
    a_hat = (a[torch.randperm(64, generator=g)] + 1.0).requires_grad_()  # far from expert
    before = [p.detach().clone() for p in _params(guide)]
    loss = guide.loss(s, a_hat, a, generator=g)
    assert loss.ndim == 0 and torch.isfinite(loss)
    loss.backward()
    assert a_hat.grad is not None and a_hat.grad.abs().sum() > 0
    for p, b in zip(_params(guide), before):
        assert p.grad is None, f"{name}: the guide loss reached the model's parameters"
        assert torch.equal(p, b)


def _params(guide):
    module = {"DM": lambda: guide.ddpm, "EBM": lambda: guide.energy,
              "VAE": lambda: guide.vae, "GAN": lambda: guide.discriminator}[guide.name]()
    return list(module.parameters())


def test_ebm_and_gan_losses_follow_their_equations():
    """L_EBM = mean |E(s, â) − E(s, a)| and L_GAN = mean softplus(−D(s, â)), on an energy
    E(s, a) = s + a and a discriminator D(s, a) = a; descending L_GAN raises D(s, â)."""
    s = torch.tensor([[0.0], [1.0], [2.0]])
    a = torch.full((3, 1), 0.5)
    a_hat = torch.tensor([[1.5], [-0.5], [0.5]], requires_grad=True)  # â − a = 1, −1, 0
    ebm = EBMGuide(1, 1)
    ebm.energy = lambda x: x.sum(-1, keepdim=True)
    assert ebm.loss(s, a_hat, a).item() == pytest.approx(2 / 3)
    gan = GANGuide(1, 1)
    gan.discriminator = torch.nn.Linear(2, 1)
    with torch.no_grad():
        gan.discriminator.weight.copy_(torch.tensor([[0.0, 1.0]]))
        gan.discriminator.bias.zero_()
    loss = gan.loss(s, a_hat, a)
    expected = torch.nn.functional.softplus(-a_hat.detach()).mean()
    assert loss.item() == pytest.approx(expected.item(), rel=1e-6)
    loss.backward()
    assert (a_hat.grad < 0).all(), "a gradient step on L_GAN must raise D(s, â)"


def test_gan_discriminator_updates_only_in_observe(pairs):
    states, actions = pairs
    guide = GANGuide(states.shape[1], actions.shape[1], width=32)
    guide.fit(states, actions, seed=0)
    before = [p.detach().clone() for p in guide.discriminator.parameters()]
    a_hat = actions[:32].flip(0).clone().requires_grad_()
    guide.loss(states[:32], a_hat, actions[:32]).backward()
    assert all(torch.equal(p, b) for p, b in zip(guide.discriminator.parameters(), before))
    guide.observe(states[:32], a_hat, actions[:32])
    assert a_hat.grad is not None  # observe works on detached actions: grad unchanged
    assert any(not torch.equal(p, b) for p, b in zip(guide.discriminator.parameters(), before))
    assert guide.updates == 1


def test_train_policy_calls_observe_each_step(maze_demos_20):
    states, actions, _, _ = normalized_pairs(maze_demos_20)
    guide = GANGuide(states.shape[1], actions.shape[1], width=16)
    guide.fit(states, actions, seed=0)
    train_policy(maze_demos_20, 7, 1e-3, guide=guide, lam=1.0, width=16, depth=1,
                 batch_size=32, progress=False)
    assert guide.updates == 7


@pytest.mark.parametrize("name", ["DM", "EBM", "VAE"])
def test_stacked_loss_equals_per_policy_loss(fitted, pairs, name):
    states, actions = pairs
    guide = fitted[name]
    s, a = states[:50], actions[:50]
    a_hat = a + 0.3 * torch.randn((3, 50, a.shape[1]), generator=torch.Generator().manual_seed(2))
    stacked = guide.stacked_loss(s, a_hat, a, generator=torch.Generator().manual_seed(3))
    one_by_one = torch.stack([guide.loss(s, a_hat[k], a, generator=torch.Generator().manual_seed(3))
                              for k in range(3)])
    torch.testing.assert_close(stacked, one_by_one, rtol=1e-5, atol=1e-6)


def test_batched_training_equals_one_by_one(maze_demos_20, fitted):
    """Same seeds, same result: stacked BC across seeds, and DBC / guide-only policies
    sharing one seed's random stream, against train_policy one at a time."""
    guide = fitted["DM"]
    kw = {"batch_size": 32, "width": 32, "depth": 2, "progress": False}
    members = [Member(1), Member(2), Member(1, 5.0), Member(1, 2.0, bc=False),
               Member(2, 20.0)]
    policies, history = train_policies_batched(maze_demos_20, 30, 1e-3, members, guide, **kw)
    assert history["total"].shape == (30, len(members))
    for k, m in enumerate(members):
        ref, ref_history = train_policy(maze_demos_20, 30, 1e-3,
                                        guide=guide if m.lam > 0 else None, lam=m.lam,
                                        bc=m.bc, seed=m.seed, **kw)
        for p, q in zip(policies[k].parameters(), ref.parameters()):
            torch.testing.assert_close(p, q, rtol=1e-4, atol=1e-5)
        np.testing.assert_allclose(history["total"][:, k], ref_history["total"],
                                   rtol=1e-4, atol=1e-6)


def test_batched_training_rejects_online_guides(maze_demos_20, pairs):
    states, actions = pairs
    gan = GANGuide(states.shape[1], actions.shape[1], width=16)
    gan.fit(states, actions)
    with pytest.raises(ValueError, match="learns online"):
        train_policies_batched(maze_demos_20, 2, 1e-3, [Member(1, 1.0)], gan, progress=False)
    with pytest.raises(ValueError, match=r"members\[0\].lam must be a finite number >= 0"):
        train_policies_batched(maze_demos_20, 2, 1e-3, [Member(1, -1.0)], gan, progress=False)


def test_ablation_experiments_are_registered():
    from dbc_book.budget import get_budget

    for name in ("generative_models", "lambda", "normalization"):
        config_type = results.get_experiment(name).config
        config = config_type.from_budget(get_budget("smoke"))
        assert config.budget.name == "smoke"
        assert results.config_hash(config) != results.config_hash(
            config_type.from_budget(get_budget("book")))


@pytest.mark.parametrize("name", ["generative_models", "lambda", "normalization", "spiral",
                                  "generalization"])
def test_ablations_and_fig4_studies_run_five_seeds_at_book_and_keep_the_smoke_seeds(name):
    # Every ablation with at least 5 paired seeds at the book budget (3 cannot tell a gain
    # of a few points from zero), while the smoke budget's stored references keep their
    # one seed.
    from dbc_book.budget import get_budget

    experiment = results.get_experiment(name)
    book = experiment.config.from_budget(get_budget("book"))
    assert book.budget.seeds == (1, 2, 3, 4, 5)
    # the run's pieces: one per seed (after the stacked BC of every seed, for λ)
    assert [p for p in experiment.pieces(book) if isinstance(p, int)] == [1, 2, 3, 4, 5]
    smoke = experiment.config.from_budget(get_budget("smoke"))
    assert smoke.budget == get_budget("smoke")


def test_table2_under_the_authors_protocol_changes_only_the_data_and_the_evaluation(
        official_dir, monkeypatch):
    """generative_models_authors_protocol: Table 2's guides, λ, sizes and training, on
    maze.pt, each policy evaluated as Table 1's MAZE cell is (its task entry, its
    episodes, the seed), recording the rows the chapter's tables read."""
    from dataclasses import fields

    from dbc_book.budget import get_budget
    from dbc_book.experiments import get_experiment
    from dbc_book.experiments.base import Recorder
    from dbc_book.registry import MAZE

    monkeypatch.setenv("DBC_LITE_DATA_DIR", str(official_dir))
    book = get_budget("book")
    ours = generative_models.GenerativeModelsConfig.from_budget(book)
    theirs = generative_models.GenerativeModelsAuthorsConfig.from_budget(book)
    same = {f.name for f in fields(ours)} - {"data_seed"}
    assert all(getattr(ours, n) == getattr(theirs, n) for n in same)
    table1 = get_experiment("benchmark").config.from_budget(book)
    assert theirs.task == next(t for t in table1.tasks if t.id == "maze")
    assert theirs.task.rules.name == "authors" and theirs.task.official_dataset == "maze"
    rec = Recorder("generative_models_authors_protocol")
    demos, cell = theirs.demonstrations(rec), theirs.task.load_demonstrations(book)
    assert len(demos.actions) == 18_525  # maze.pt's pairs, in the protocol's frame
    assert np.array_equal(demos.obs, cell.obs) and np.array_equal(demos.actions, cell.actions)
    plain = MAZE.load_demonstrations(book)  # the same file without the protocol's frame
    assert not np.array_equal(plain.obs, cell.obs)
    seen = []
    monkeypatch.setattr(generative_models, "evaluate_method", lambda policy, task, n, seed: (
        seen.append((task, n, seed)) or {"success_rate": 50.0, "mean_episode_length": 9.0,
                                         "episodes_per_second": 1.0, "eval_seconds": 0.5}))
    # at smoke, Table 1's MAZE episodes (2) are not the chapters' (5)
    smoke = generative_models.GenerativeModelsAuthorsConfig.from_budget(get_budget("smoke"))
    smoke.record_eval(rec, "DM", "with BC (λ=5)", 3, None, 2.0)
    cell_episodes = smoke.task.episodes(smoke.budget)
    assert seen == [(smoke.task, cell_episodes, 3)]
    assert cell_episodes != smoke.budget.eval_episodes
    df, runs = rec.result()
    assert dict(zip(df.metric, df.value)) == {"success_rate": 50.0,
                                              "mean_episode_length": 9.0,
                                              "train_seconds": 2.0}
    assert runs[0]["eval_seconds"] == 0.5
