"""DBC from scratch (``dbc_lite.from_scratch``, the one-page re-implementation of the
Instructors page): its loss and its training steps are the library's, and it learns MAZE
as the library does."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dbc_lite import from_scratch as fs
from dbc_lite.core.demonstrations import Demonstrations
from dbc_lite.core.diffusion import antithetic_steps, DDPM
from dbc_lite.core.guide import fit_guide
from dbc_lite.core.policy import train_policy
from dbc_lite.data import load_official
from dbc_lite.evaluation import evaluate
from dbc_lite.guides import dm_loss
from dbc_lite.core.nets import freeze

OBS_DIM, ACT_DIM, B = 6, 2, 64


def test_dm_loss_equals_the_librarys():
    """Same ε-network weights, same steps n and noise ε: the page's ε-network, schedule and
    L_DM give the library's ``dm_loss`` and its gradient in the agent's actions, in the case
    the hinge clamps and the case it does not."""
    g = torch.Generator().manual_seed(7)
    states = torch.randn((B, OBS_DIM), generator=g)
    expert = 0.5 * states[:, :ACT_DIM]
    torch.manual_seed(0)
    ddpm = DDPM(OBS_DIM + ACT_DIM)  # the book's ε-network, T = 1000
    # Briefly fit, so that L_diff tells the expert's actions from far ones.
    ddpm.fit(torch.cat([states, expert], 1), steps=100, batch_size=B, progress=False)
    eps_net = fs.EpsNet(OBS_DIM + ACT_DIM, ddpm.n_steps)
    eps_net.load_state_dict(freeze(ddpm).eps_net.state_dict())
    alpha_bars = torch.cumprod(1 - fs.beta_schedule(ddpm.n_steps), 0)
    far = expert + 3.0 * torch.randn((B, ACT_DIM), generator=g)
    values = []
    for agent, target in ((far, expert), (expert, far)):
        ours_a = agent.clone().requires_grad_(True)
        theirs_a = agent.clone().requires_grad_(True)
        draws = torch.Generator().manual_seed(1234)  # the n and ε that dm_loss draws
        n = antithetic_steps(B, ddpm.n_steps, draws)
        eps = torch.randn((B, OBS_DIM + ACT_DIM), generator=draws)
        ours = fs.dm_loss(eps_net, alpha_bars, states, ours_a, target, n, eps)
        theirs = dm_loss(ddpm, states, theirs_a, target,
                         generator=torch.Generator().manual_seed(1234))
        assert ours.item() == pytest.approx(theirs.item(), rel=1e-5, abs=1e-6)  # float32 rounding
        if theirs.item() > 0:
            ours.backward(), theirs.backward()
            torch.testing.assert_close(ours_a.grad, theirs_a.grad, rtol=1e-5, atol=1e-8)
        values.append(theirs.item())
    # One case is clamped to 0 and the other is not: both sides of the hinge are compared.
    assert min(values) == 0.0 and max(values) > 1e-3, values


def library_models(demos: Demonstrations, args: fs.Args):
    """The library's DDPM (``None`` for BC) and policy, trained as the book's MAZE
    experiment trains them (:mod:`dbc_book.experiments.maze`) at the settings ``args``."""
    guide = (fit_guide(demos, args.dm_steps, args.dm_lr, args.batch_size, args.seed)
             if args.lam > 0 else None)
    policy, _ = train_policy(demos, args.policy_steps, args.lr, guide=guide, lam=args.lam,
                             batch_size=args.batch_size, seed=args.seed, progress=False)
    return guide, policy


@pytest.mark.parametrize("lam", [0.0, 5.0])
def test_training_steps_are_the_librarys(lam):
    """Three DDPM steps and three policy steps from the same seed (so the same
    initialization, minibatches, steps n and noise ε) leave the page's ε-network and policy
    with exactly the library's weights: its gradient clipping, fused Adam, learning-rate
    decay (1, 2/3, 1/3 of lr here), antithetic steps and the authors' initialization are
    the library's, for BC (λ = 0) and DBC."""
    g = np.random.default_rng(0)
    obs = g.normal(size=(300, OBS_DIM)).astype(np.float32)
    actions = (0.5 * obs[:, :ACT_DIM] + 0.1 * g.normal(size=(300, ACT_DIM))).astype(np.float32)
    args = fs.Args(seed=3, dm_steps=3, policy_steps=3, lam=lam, batch_size=B)
    states, expert, _ = fs.normalize(obs, actions)
    guide, policy = library_models(Demonstrations(obs, actions, np.array([150, 300])), args)
    if lam > 0:
        eps_net, alpha_bars = fs.fit_ddpm(args, torch.cat([states, expert], 1))
        for name, theirs in guide.ddpm.eps_net.state_dict().items():
            torch.testing.assert_close(eps_net.state_dict()[name], theirs, rtol=0, atol=0,
                                       msg=f"ε-network {name} after {args.dm_steps} steps")
        ours = fs.train_policy(args, states, expert, eps_net, alpha_bars)
    else:
        ours = fs.train_policy(args, states, expert)
    for name, theirs in policy.net.state_dict().items():
        torch.testing.assert_close(ours.state_dict()[name], theirs, rtol=0, atol=0,
                                   msg=f"policy {name} after {args.policy_steps} steps")


@pytest.mark.slow
def test_it_learns_maze_as_the_library_does(official_dir):
    """A short DBC training (λ = 5; 300 DDPM steps, 500 policy steps) reaches the goal far
    more often than an untrained policy, evaluated on the same 50 episodes, and exactly as
    often as the library's DBC trained at the same settings, for 2 seeds.

    Measured on the project's 2-core machine: untrained 4% and 4% (seeds 1 and 2; a start
    near its goal succeeds by chance), trained 72% and 60% (the page and the library
    alike), about 5 s of one core per training."""
    states, actions, stats = fs.load_maze(official_dir)
    demos = load_official("maze", official_dir)
    untrained, trained, library = [], [], []
    for seed in (1, 2):
        args = fs.Args(seed=seed, dm_steps=300, policy_steps=500, eval_episodes=50)
        torch.manual_seed(seed)
        untrained.append(fs.success_rate(fs.policy_net(OBS_DIM, ACT_DIM).eval(), stats, args))
        trained.append(fs.success_rate(fs.train(args, states, actions), stats, args))
        _, policy = library_models(demos, args)
        library.append(evaluate(policy.act, "maze", args.eval_episodes, seed=seed).success_rate)
    assert trained == library, (trained, library)
    assert sum(trained) / 2 >= sum(untrained) / 2 + 20, (untrained, trained)
    assert min(trained) >= 20, (untrained, trained)


@pytest.mark.parametrize("bad", [{"policy_steps": 0}, {"dm_lr": -1.0}, {"lam": -0.5}])
def test_bad_settings_are_refused_naming_them(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        fs.Args(**bad)


def test_dbc_without_a_fitted_ddpm_is_refused():
    with pytest.raises(ValueError, match="eps_net"):
        fs.train_policy(fs.Args(lam=5.0), torch.zeros((4, OBS_DIM)), torch.zeros((4, ACT_DIM)))
