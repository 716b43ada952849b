"""DBC from scratch: one page of plain PyTorch, to read top to bottom (book page "For
instructors"). MAZE demonstrations in, a DDPM fit on expert (s, a) pairs (paper Eq. 2),
a policy trained with L = L_BC + λ · max(L_diff(s, â) − L_diff(s, a), 0) (Eq. 1, 5, 6),
success rate out. Only the demonstrations and the MAZE episodes come from the library.

It trains as the library does (:mod:`dbc_lite.core`): the same networks, the authors'
orthogonal initialization, Adam decayed linearly to 0, gradients clipped at 0.5, antithetic
diffusion steps, and from one seed the same weights, minibatches, n and ε:
``tests/test_from_scratch.py`` checks its weights against the library's after three steps.
It leaves out the library's argument checks, progress bars, devices and its ±10 clamp of
normalized values. The instructors' page gives what it scores and what each detail costs.

    python -m dbc_lite.from_scratch --seed 1          # the chapters' MAZE settings
    python -m dbc_lite.from_scratch --seed 1 --lam 0  # BC
"""

from __future__ import annotations

import argparse
import time
from dataclasses import dataclass

import torch
from torch import nn

from dbc_lite.core.nets import MAX_GRAD_NORM  # the authors' clip norm, 0.5
from dbc_lite.data import load_official  # the authors' maze.pt, in PointMaze's frame
from dbc_lite.evaluation import evaluate  # MAZE episodes stepped together; success in %
from dbc_lite.task_settings import MAZE  # the book's MAZE settings

_BOOK = MAZE.training


@dataclass
class Args:
    """Every setting; each is also a flag of the command line (``--dm-steps 500``)."""

    seed: int = 1
    dm_steps: int = _BOOK.dm_steps  # DDPM gradient steps on expert pairs
    dm_lr: float = _BOOK.dm_lr
    policy_steps: int = _BOOK.policy_steps  # policy gradient steps
    lr: float = _BOOK.policy_lr
    lam: float = MAZE.lam  # λ, the weight of L_DM; 0 is plain BC
    batch_size: int = _BOOK.batch_size
    n_steps: int = MAZE.diffusion_steps  # T, the diffusion steps
    eval_episodes: int = _BOOK.eval_episodes
    clip_norm: float = MAX_GRAD_NORM  # each gradient's norm is clipped at this

    def __post_init__(self):  # bad settings stop here, before any data is read
        positive = ("dm_steps", "dm_lr", "policy_steps", "lr", "batch_size", "n_steps",
                    "eval_episodes", "clip_norm")
        bad = [f"{k}={getattr(self, k)}" for k in positive if not getattr(self, k) > 0]
        if bad or not self.lam >= 0:
            raise ValueError(f"settings must be > 0 (λ >= 0): {', '.join(bad) or f'lam={self.lam}'}")


def normalize(obs, actions):
    """States and actions scaled to zero mean and unit spread, with (mean, std) of each."""
    obs, actions = torch.as_tensor(obs), torch.as_tensor(actions)
    stats = [(x.mean(0), x.std(0) + 1e-8) for x in (obs, actions)]
    return (obs - stats[0][0]) / stats[0][1], (actions - stats[1][0]) / stats[1][1], stats


def load_maze(data_dir=None):
    """Expert states and actions of the authors' maze.pt, normalized, with (mean, std) of each."""
    demos = load_official("maze", data_dir)
    return normalize(demos.obs, demos.actions)


def beta_schedule(n_steps: int) -> torch.Tensor:
    """β_n from 1e-4 to 0.02 along a sigmoid (the authors' schedule, stretched to [0, 1])."""
    s = torch.sigmoid(torch.linspace(-6.0, 6.0, n_steps, dtype=torch.float64))
    return ((s - s.min()) / (s.max() - s.min()) * (0.02 - 1e-4) + 1e-4).float()


def antithetic_steps(b: int, n_steps: int, g: torch.Generator) -> torch.Tensor:
    """Diffusion steps n for a batch: half uniform, the other half T − 1 − n (antithetic
    pairs, the authors' choice: a batch-mean loss of lower variance)."""
    half = torch.randint(0, n_steps, ((b + 1) // 2,), generator=g)
    return torch.cat([half, n_steps - 1 - half])[:b]


class EpsNet(nn.Module):
    """ε̂(x_n, n): an MLP whose hidden layers each add an embedding of the step n."""

    def __init__(self, dim: int, n_steps: int, width: int = 128, depth: int = 4):
        super().__init__()
        self.inputs = nn.ModuleList(nn.Linear(dim if i == 0 else width, width)
                                    for i in range(depth))
        self.step_embeddings = nn.ModuleList(nn.Embedding(n_steps, width) for _ in range(depth))
        self.output = nn.Linear(width, dim)

    def forward(self, x, n):
        for linear, embed in zip(self.inputs, self.step_embeddings):
            x = torch.relu(linear(x) + embed(n))
        return self.output(x)


def diffusion_loss(eps_net, alpha_bars, x, n, eps):
    """L_diff = ||ε̂(x_n, n) − ε||² (Eq. 2), batch mean; x_n = sqrt(ᾱ_n) x + sqrt(1 − ᾱ_n) ε."""
    ab = alpha_bars[n].unsqueeze(-1)
    return (eps_net(ab.sqrt() * x + (1 - ab).sqrt() * eps, n) - eps).pow(2).mean(-1).mean()


def dm_loss(eps_net, alpha_bars, s, a_hat, a, n, eps):
    """L_DM = max(L_diff(s, â) − L_diff(s, a), 0), same n and ε for both (Eq. 3-5)."""
    l_agent = diffusion_loss(eps_net, alpha_bars, torch.cat([s, a_hat], 1), n, eps)
    with torch.no_grad():  # the expert's term is a constant for the policy
        l_expert = diffusion_loss(eps_net, alpha_bars, torch.cat([s, a], 1), n, eps)
    return torch.clamp(l_agent - l_expert, min=0.0)


def policy_net(obs_dim: int, action_dim: int, width: int = 256) -> nn.Sequential:
    """The deterministic policy π(s) = â: three Tanh hidden layers (normalized units),
    orthogonal weights and zero biases (the authors' initialization)."""
    net = nn.Sequential(nn.Linear(obs_dim, width), nn.Tanh(), nn.Linear(width, width),
                        nn.Tanh(), nn.Linear(width, width), nn.Tanh(),
                        nn.Linear(width, action_dim))
    for linear in net[::2]:
        nn.init.orthogonal_(linear.weight, gain=nn.init.calculate_gain("tanh"))
        nn.init.zeros_(linear.bias)
    return net


def optimizer(net: nn.Module, lr: float, steps: int):
    """Adam (fused: several times faster on a CPU) whose learning rate falls linearly to 0
    over the training, as in the authors' code: the last steps refine."""
    opt = torch.optim.Adam(net.parameters(), lr=lr, fused=True)
    return opt, torch.optim.lr_scheduler.LambdaLR(opt, lambda i: 1 - i / steps)


def gradient_step(loss, net: nn.Module, opt, decay, clip_norm: float) -> None:
    """Backward, the gradient's norm clipped at ``clip_norm`` (the authors'), Adam, decay."""
    opt.zero_grad()
    loss.backward()
    nn.utils.clip_grad_norm_(net.parameters(), clip_norm)
    opt.step(), decay.step()


def fit_ddpm(args: Args, pairs):
    """The ε-network fit on expert pairs (Eq. 2), then frozen; returns it and ᾱ_n."""
    torch.manual_seed(args.seed)  # the initialization; then the batches, n and ε
    g = torch.Generator().manual_seed(args.seed)
    alpha_bars = torch.cumprod(1 - beta_schedule(args.n_steps), 0)
    eps_net = EpsNet(pairs.shape[1], args.n_steps)
    opt, decay = optimizer(eps_net, args.dm_lr, args.dm_steps)
    for _ in range(args.dm_steps):
        x = pairs[torch.randint(0, len(pairs), (args.batch_size,), generator=g)]
        n = antithetic_steps(args.batch_size, args.n_steps, g)
        loss = diffusion_loss(eps_net, alpha_bars, x, n, torch.randn(x.shape, generator=g))
        gradient_step(loss, eps_net, opt, decay, args.clip_norm)
    return eps_net.requires_grad_(False).eval(), alpha_bars  # DBC trains the policy only


def train_policy(args: Args, states, actions, eps_net=None, alpha_bars=None):
    """The policy trained with L_BC + λ · L_DM (Eq. 6); ``eps_net`` is needed when λ > 0."""
    if args.lam > 0 and eps_net is None:
        raise ValueError(f"lam={args.lam} needs the fitted eps_net and alpha_bars of fit_ddpm")
    torch.manual_seed(args.seed)
    g = torch.Generator().manual_seed(args.seed)
    b, dim = args.batch_size, states.shape[1] + actions.shape[1]
    policy = policy_net(states.shape[1], actions.shape[1])
    opt, decay = optimizer(policy, args.lr, args.policy_steps)
    for _ in range(args.policy_steps):
        idx = torch.randint(0, len(states), (b,), generator=g)
        s, a = states[idx], actions[idx]
        a_hat = policy(s)
        bc_loss = (a_hat - a).pow(2).mean()  # L_BC (Eq. 1)
        loss = bc_loss
        if args.lam > 0:
            n = antithetic_steps(b, args.n_steps, g)
            eps = torch.randn((b, dim), generator=g)
            loss = bc_loss + args.lam * dm_loss(eps_net, alpha_bars, s, a_hat, a, n, eps)
        gradient_step(loss, policy, opt, decay, args.clip_norm)
    return policy.eval()


def train(args: Args, states, actions):
    """Fit the DDPM on the expert pairs (not needed for BC, λ = 0), then train the policy."""
    guide = fit_ddpm(args, torch.cat([states, actions], 1)) if args.lam > 0 else (None, None)
    return train_policy(args, states, actions, *guide)


def success_rate(policy, stats, args: Args) -> float:
    """Percentage of MAZE episodes that reach their goal within 0.45 in 600 steps (the
    book's evaluation: ``args.seed`` picks the episodes' starts and goals)."""
    (s_mean, s_std), (a_mean, a_std) = stats

    @torch.no_grad()
    def act(obs):  # raw observations in, raw actions out
        s = (torch.as_tensor(obs, dtype=torch.float32) - s_mean) / s_std
        return (policy(s) * a_std + a_mean).numpy()

    return evaluate(act, "maze", args.eval_episodes, seed=args.seed).success_rate


def main(args: Args) -> float:
    """Demonstrations in, success rate out (printed with the wall time, and returned)."""
    states, actions, stats = load_maze()
    start = time.perf_counter()
    rate = success_rate(train(args, states, actions), stats, args)
    print(f"λ={args.lam}, seed {args.seed}: success {rate:.0f}% in "
          f"{time.perf_counter() - start:.0f} s")
    return rate


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    for name, value in vars(Args()).items():
        parser.add_argument("--" + name.replace("_", "-"), type=type(value), default=value)
    try:
        settings = Args(**vars(parser.parse_args()))
    except ValueError as e:
        parser.error(str(e))  # one line and exit status 2
    main(settings)
