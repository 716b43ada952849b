"""Networks shared by every model: MLPs, and an MLP with a learned embedding of the
diffusion step (book chapter "A diffusion model of expert state-action pairs").
"""

from __future__ import annotations

import contextlib

import torch
from torch import nn


def mlp(
    in_dim: int,
    out_dim: int,
    width: int,
    depth: int,
    activation: type[nn.Module] = nn.ReLU,
    orthogonal: bool = False,
) -> nn.Sequential:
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

    This is the authors' design (REFERENCE §3).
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


def adam(params, lr: float) -> torch.optim.Adam:
    """Adam with the fused kernel: on a CPU it is several times faster per step than the
    default for the ~0.5M parameters of the DDPM (its step embeddings dominate)."""
    return torch.optim.Adam(params, lr=lr, fused=True)


def linear_decay(opt: torch.optim.Optimizer, steps: int):
    """Learning rate decayed linearly to 0 over ``steps`` (the authors' schedule)."""
    return torch.optim.lr_scheduler.LambdaLR(opt, lambda i: max(0.0, 1.0 - i / steps))


def gradient_step(loss: torch.Tensor, opt: torch.optim.Optimizer, params,
                  sched=None, max_norm: float = 0.5) -> None:
    """One training step as the authors take it: backward, clip the gradient norm at 0.5,
    Adam step, then the learning-rate schedule (when there is one)."""
    opt.zero_grad()
    loss.backward()
    nn.utils.clip_grad_norm_(params, max_norm)
    opt.step()
    if sched is not None:
        sched.step()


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
