"""Networks shared by every model: MLPs, an MLP with a learned embedding of the diffusion
step, and the one minibatch fit loop of the generative models and the baselines (book
chapter "A diffusion model of expert state-action pairs").
"""

from __future__ import annotations

import contextlib
import contextvars
from typing import Callable, Iterator

import torch
from torch import nn
from tqdm.auto import tqdm

from dbc_lite import validate

# The authors' MLPs, for every task: three hidden layers of 256 units (the policy, Implicit
# BC's energy, Diffusion Policy's noise network). What the MLPs default to.
WIDTH, DEPTH = 256, 3

StepCallback = Callable[[int, float], None]  # (step, loss), after each gradient step
# Whoever runs code that trains without calling the loop itself (the book's machinery keeps
# every loop's losses as a run's fingerprint) watches the loops: :func:`watching`.
_WATCHERS: contextvars.ContextVar[tuple[Callable[[str], StepCallback], ...]] = (
    contextvars.ContextVar("watchers", default=()))


@contextlib.contextmanager
def watching(watcher: Callable[[str], StepCallback]) -> Iterator[None]:
    """Inside the block, each training loop that starts calls ``watcher(what)`` (what it
    trains: ``"policy"``, ``"policy with a guide"`` or a model's name) and then, after
    every step, the callback that returned."""
    token = _WATCHERS.set(_WATCHERS.get() + (watcher,))
    try:
        yield
    finally:
        _WATCHERS.reset(token)


def step_callbacks(what: str, on_step: StepCallback | None = None) -> list[StepCallback]:
    """The callbacks of a loop that starts training ``what``: its caller's ``on_step``,
    then those of the watchers (:func:`watching`)."""
    return [on_step] * (on_step is not None) + [watch(what) for watch in _WATCHERS.get()]


def mlp(in_dim: int, out_dim: int, width: int, depth: int,
        activation: type[nn.Module] = nn.ReLU, orthogonal: bool = False) -> nn.Sequential:
    """``depth`` hidden layers of ``width`` units, then a linear output layer.

    Args:
        orthogonal: orthogonal initialization with zero biases (the authors' policy).
    """
    layers: list[nn.Module] = []
    d = in_dim
    for _ in range(depth):
        layers += [nn.Linear(d, width), activation()]
        d = width
    layers.append(nn.Linear(d, out_dim))
    net = nn.Sequential(*layers)
    if orthogonal:
        for m in net:
            if isinstance(m, nn.Linear):
                nn.init.orthogonal_(m.weight, gain=nn.init.calculate_gain("tanh"))
                nn.init.zeros_(m.bias)
    return net


class StepConditionedMLP(nn.Module):
    """ε-network of the DDPM: an MLP whose hidden layers each add a learned embedding
    of the diffusion step ``n`` (``nn.Embedding(T, width)``), then apply ReLU.

    This is the authors' design (their DDPM's ε-network).
    """

    def __init__(self, dim: int, n_steps: int, width: int = 128, depth: int = 4):
        super().__init__()
        self.inputs = nn.ModuleList(
            [nn.Linear(dim if i == 0 else width, width) for i in range(depth)]
        )
        self.step_embeddings = nn.ModuleList([nn.Embedding(n_steps, width) for _ in range(depth)])
        self.output = nn.Linear(width, dim)

    def forward(self, x: torch.Tensor, n: torch.Tensor) -> torch.Tensor:
        h = x
        for linear, embed in zip(self.inputs, self.step_embeddings):
            h = torch.relu(linear(h) + embed(n))
        return self.output(h)


def freeze(module: nn.Module) -> nn.Module:
    """Stop gradients into ``module``, drop its last training step's gradients and put it
    in eval mode; returns it. A guide is frozen once fit (the DDPM, the EBM, the VAE): DBC
    optimizes the policy only (book chapter "DBC")."""
    for p in module.parameters():
        p.requires_grad_(False)
        p.grad = None
    return module.eval()


def adam(params, lr: float) -> torch.optim.Adam:
    """Adam with the fused kernel: on a CPU it is several times faster per step than the
    default for the ~0.5M parameters of the DDPM (its step embeddings dominate)."""
    return torch.optim.Adam(params, lr=lr, fused=True)


def linear_decay(opt: torch.optim.Optimizer, steps: int):
    """Learning rate decayed linearly to 0 over ``steps`` (the authors' schedule)."""
    return torch.optim.lr_scheduler.LambdaLR(opt, lambda i: max(0.0, 1.0 - i / steps))


# The authors clip every gradient's norm at 0.5 (the policy's and the generative models').
MAX_GRAD_NORM = 0.5


def gradient_step(loss: torch.Tensor, opt: torch.optim.Optimizer, params,
                  sched=None, max_norm: float = MAX_GRAD_NORM) -> None:
    """One training step as the authors take it: backward, clip the gradient norm at
    :data:`MAX_GRAD_NORM`, Adam step, then the learning-rate schedule (when there is one)."""
    opt.zero_grad()
    loss.backward()
    nn.utils.clip_grad_norm_(params, max_norm)
    opt.step()
    if sched is not None:
        sched.step()


def fit_loop(module: nn.Module, loss_fn, n_data: int, steps: int, lr: float,
             batch_size: int, generator: torch.Generator, desc: str,
             progress: bool = True, on_step: StepCallback | None = None) -> list[float]:
    """The fit loop of every generative model and baseline (the policy's own loop,
    :func:`dbc_lite.core.policy.train_policy`, is written out for teaching): ``steps``
    minibatches of ``batch_size`` indices into ``n_data`` pairs drawn from ``generator``,
    ``loss_fn(idx)`` on each, then :func:`gradient_step` with Adam and the linear decay
    of the authors' code (book chapter "A diffusion model of expert state-action pairs").

    ``on_step(step, loss)`` is called after every step (a live plot of the loss, say).

    Returns:
        The loss of every step. The module is left in eval mode.

    Raises:
        InputError: steps, lr or batch_size out of range, or a loss that became NaN or
            infinite (naming the step).
    """
    validate.training(steps, lr, batch_size)
    opt = adam(module.parameters(), lr)
    sched = linear_decay(opt, steps)
    losses = []
    callbacks = step_callbacks(desc, on_step)
    module.train()
    bar = tqdm(range(steps), desc=desc, disable=not progress)
    for step in bar:
        idx = torch.randint(0, n_data, (batch_size,), generator=generator,
                            device=generator.device)
        loss = loss_fn(idx)
        validate.finite_loss(step, loss, f"training of the {desc}")
        gradient_step(loss, opt, module.parameters(), sched)
        losses.append(loss.item())
        for callback in callbacks:
            callback(step, losses[-1])
        if progress and (step + 1) % LOSS_SHOWN_EVERY == 0:
            bar.set_postfix(loss=f"{mean_of_last(losses):.4f}")
    module.eval()
    return losses


# A progress bar shows the mean loss of the last steps, renewed every so many steps.
LOSS_SHOWN_EVERY = 200


def mean_of_last(losses: list[float], n: int = LOSS_SHOWN_EVERY) -> float:
    """The mean of the last ``n`` losses (what a progress bar shows)."""
    tail = losses[-n:]
    return sum(tail) / len(tail)


@contextlib.contextmanager
def flush_denormals():
    """Inside the block, the CPU treats subnormal floats (below ~1.2e-38) as zero.

    Implicit BC needs it: InfoNCE pushes the softmax probabilities of its counter-examples
    towards zero, into the subnormal range, where x86 arithmetic is many times slower. On
    WALKER's data its training step went from 120 to 268 ms between steps 500 and 1500
    without this, and stayed near 125 ms with it, with the same losses. The mode is
    switched off again on exit (PyTorch's default).
    """
    torch.set_flush_denormal(True)
    try:
        yield
    finally:
        torch.set_flush_denormal(False)
