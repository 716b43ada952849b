"""BC and DBC as the authors' code trains them (dbc_book.authors_training): their Adam eps,
their initialization, their epoch-shuffled minibatches; and part d of authors_settings,
which trains through it."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from dbc_book import authors_training
from dbc_book.authors_training import (ADAM_EPS, authors_init, epoch_batches,
                                       train_policy_as_authors)
from dbc_lite.core.demonstrations import Demonstrations, normalized_pairs
from dbc_lite.core.guide import DiffusionGuide
from dbc_lite.core.policy import Policy, train_policy
from dbc_lite.validate import InputError


def _demos(n: int = 300, seed: int = 0) -> Demonstrations:
    """States in 4-D, actions a smooth function of them: a policy can learn it."""
    rng = np.random.default_rng(seed)
    obs = rng.normal(size=(n, 4)).astype(np.float32)
    actions = np.tanh(obs[:, :2] - 0.5 * obs[:, 2:]).astype(np.float32)
    return Demonstrations(obs, actions, np.array([n // 2, n]))


def test_epoch_batches_are_a_permutation_per_epoch_without_the_remainder():
    g = torch.Generator().manual_seed(0)
    batches = list(epoch_batches(10, 4, 5, g))  # 2 full minibatches an epoch, 5 steps
    assert [len(b) for b in batches] == [4] * 5
    for epoch in (batches[0:2], batches[2:4]):
        seen = torch.cat(epoch)
        assert len(set(seen.tolist())) == 8  # no pair twice within an epoch
    assert not torch.equal(torch.cat(batches[0:2]), torch.cat(batches[2:4]))  # reshuffled
    with pytest.raises(InputError, match="exceeds the 3 pairs"):
        next(epoch_batches(3, 4, 1, g))


def test_the_authors_initialization():
    demos = _demos()
    _, _, obs_norm, act_norm = normalized_pairs(demos)
    torch.manual_seed(0)
    policy = authors_init(Policy(obs_norm, act_norm, width=32, depth=3))
    linears = [m for m in policy.net if isinstance(m, torch.nn.Linear)]
    first, hidden, out = linears[0], linears[1], linears[-1]
    # orthogonal with gain √2: orthonormal columns (32 × 4) or rows (32 × 32), times 2
    torch.testing.assert_close(first.weight.T @ first.weight, 2 * torch.eye(4), atol=1e-5,
                               rtol=0)
    torch.testing.assert_close(hidden.weight @ hidden.weight.T, 2 * torch.eye(32),
                               atol=1e-5, rtol=0)
    assert all(float(m.bias.detach().abs().max()) == 0 for m in linears[:-1])
    # the output layer keeps nn.Linear's own: uniform within 1/√fan_in, biases too
    bound = 1 / math.sqrt(32)
    w, b = out.weight.detach(), out.bias.detach()
    assert float(w.abs().max()) <= bound and 0 < float(b.abs().max()) <= bound


def test_the_optimizer_is_adam_with_the_authors_eps(monkeypatch):
    made = []
    real = torch.optim.Adam

    def spy(params, **kwargs):
        made.append(kwargs)
        return real(params, **kwargs)

    monkeypatch.setattr(authors_training.torch.optim, "Adam", spy)
    train_policy_as_authors(_demos(), 5, 1e-3, width=16, depth=2, progress=False)
    assert made == [{"lr": 1e-3, "eps": ADAM_EPS, "fused": True}] and ADAM_EPS == 1e-12


def test_bc_learns_and_the_same_seed_gives_the_same_numbers():
    demos = _demos()
    policy, history = train_policy_as_authors(demos, 400, 3e-3, width=64, depth=2,
                                              batch_size=32, seed=3, progress=False)
    again = train_policy_as_authors(demos, 400, 3e-3, width=64, depth=2, batch_size=32,
                                    seed=3, progress=False)[1]
    assert history == again
    # Standardized actions: predicting their mean (0) scores about 1; the policy, far less.
    tail = np.mean(history["bc_loss"][-20:])
    assert tail < 0.2 < np.mean(history["bc_loss"][:5])
    assert np.abs(policy.act(demos.obs) - demos.actions).mean() < 0.2
    # Not the book's loop: the same seed there trains another policy.
    book = train_policy(demos, 400, 3e-3, width=64, depth=2, batch_size=32, seed=3,
                        progress=False)[1]
    assert book["bc_loss"] != history["bc_loss"]


def test_dbc_adds_lambda_times_the_guides_loss():
    demos = _demos()
    states, actions, _, _ = normalized_pairs(demos)
    guide = DiffusionGuide(4, 2, width=32, depth=2)
    guide.fit(states, actions, 50, 1e-3, 64, seed=0, progress=False)
    _, h = train_policy_as_authors(demos, 30, 1e-3, guide=guide, lam=2.0, width=16,
                                   depth=2, batch_size=32, seed=1, progress=False)
    assert any(v > 0 for v in h["dm_loss"])
    np.testing.assert_allclose(h["total"], np.add(h["bc_loss"], np.multiply(2.0, h["dm_loss"])),
                               rtol=1e-5)
    bc = train_policy_as_authors(demos, 30, 1e-3, width=16, depth=2, batch_size=32, seed=1,
                                 progress=False)[1]
    assert bc["bc_loss"][0] == h["bc_loss"][0]  # the same start and first minibatch
    assert bc["bc_loss"][-1] != h["bc_loss"][-1]  # then L_DM moves the policy


def test_bad_input_is_refused_before_training():
    with pytest.raises(InputError, match="lam"):
        train_policy_as_authors(_demos(), 10, 1e-3, lam=-1.0, progress=False)
    with pytest.raises(InputError, match="needs a fitted guide"):
        train_policy_as_authors(_demos(), 10, 1e-3, lam=1.0, progress=False)


def test_part_d_trains_both_methods_through_the_authors_loop(monkeypatch):
    """Part d of authors_settings (paper budget) trains BC and DBC with their loop; parts
    b and c keep the book's (their stored rows are the book loop's)."""
    import dataclasses

    from dbc_book.budget import get_budget
    from dbc_book.experiments import authors_settings as A

    calls = []
    monkeypatch.setattr(A, "train_policy_as_authors",
                        lambda *a, **k: calls.append(("authors", k["lam"])) or (None, None))
    monkeypatch.setattr(A, "train_policy",
                        lambda *a, **k: calls.append(("book", k["lam"])) or (None, None))
    monkeypatch.setattr(A, "authors_maze_guide", lambda *a, **k: "guide")
    monkeypatch.setattr(A, "evaluate_method", lambda *a, **k: {"success_rate": 0.0})
    paper = A.AuthorsSettingsConfig.from_budget(get_budget("paper"))
    parts = {p.name: p for p in paper.points()}
    assert parts["d"].seeds == tuple(range(1, 11)) and "their optimizer" in parts["d"].variant
    smoke = get_budget("smoke")
    for name in ("d", "c"):
        part = dataclasses.replace(parts[name], budget=smoke)
        for method in ("BC", "DBC"):
            if name == "c" and method == "BC":
                continue  # c's BC is Table 1's (registry.train_and_evaluate)
            A._train_theirs(part, method, None, 1, "standardized", False)
    assert calls == [("authors", 0.0), ("authors", 30.0), ("book", 30.0)]
    book = A.AuthorsSettingsConfig.from_budget(get_budget("book"))
    b2 = next(p for p in book.points() if p.name == "b2")
    assert b2.extra == {"lr": 5e-5} and "learning rate (5e-05)" in b2.variant
