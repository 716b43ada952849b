"""Denoising diffusion probabilistic model of expert state-action pairs (paper Eq. 2;
book chapter "A diffusion model of expert state-action pairs").

The DDPM models the joint ``x = concat(s, a)`` of *normalized* states and actions. It is
trained with the ε-prediction loss

    L_diff(s, a) = || ε̂(x_n, n) − ε ||²,   x_n = sqrt(ᾱ_n) x + sqrt(1 − ᾱ_n) ε,

and then frozen. How large ``L_diff`` is for a pair says how expert-like the pair is:
this is what DBC uses to guide the policy.
"""

from __future__ import annotations

import torch
from torch import nn

from dbc_lite import device, validate
from dbc_lite.core.nets import StepCallback, StepConditionedMLP, fit_loop
from dbc_lite.validate import InputError


def sigmoid_beta_schedule(
    n_steps: int = 1000, beta_start: float = 1e-4, beta_end: float = 0.02,
    rescaled: bool = True,
) -> torch.Tensor:
    """β_n = sigmoid(linspace(−6, 6, T)) mapped onto [beta_start, beta_end].

    ``rescaled`` (the book's DDPM): the sigmoid is first stretched to [0, 1], so that β
    runs from exactly ``beta_start`` to ``beta_end``. ``rescaled=False``: the authors'
    ``dbc/ddpm.py``, ``sigmoid(·) · (beta_end − beta_start) + beta_start`` in float32, whose
    β runs from about 1.49e-4 to 0.01995 (sigmoid(±6) is not 0 or 1); their trained
    ``maze_ddpm.pt`` is scored with it (:mod:`dbc_book.authors_ddpm`).
    """
    if not rescaled:
        s = torch.sigmoid(torch.linspace(-6.0, 6.0, n_steps))
        return (s * (beta_end - beta_start) + beta_start).clamp(1e-4, 0.9999)
    s = torch.sigmoid(torch.linspace(-6.0, 6.0, n_steps, dtype=torch.float64))
    s = (s - s.min()) / (s.max() - s.min())
    return (s * (beta_end - beta_start) + beta_start).float()


def antithetic_steps(batch: int, n_steps: int, generator: torch.Generator | None = None,
                     device: torch.device | None = None):
    """Diffusion steps for a batch: half drawn from U{0..T−1}, the other half ``T−1−n``.

    Antithetic pairs lower the variance of the batch-mean loss (the authors' choice).
    ``device``: where the steps are drawn (default: the generator's, else the CPU).
    """
    device = device or (generator.device if generator is not None else None)
    half = torch.randint(0, n_steps, ((batch + 1) // 2,), generator=generator, device=device)
    return torch.cat([half, n_steps - 1 - half])[:batch]


def register_schedule(module: nn.Module, betas: torch.Tensor) -> None:
    """Give ``module`` the buffers ``betas``, ``alphas`` and ``alpha_bars`` (ᾱ_n) of a
    noise schedule; shared by DBC's DDPM and Diffusion Policy."""
    module.register_buffer("betas", betas)
    module.register_buffer("alphas", 1.0 - betas)
    module.register_buffer("alpha_bars", torch.cumprod(1.0 - betas, 0))


@torch.no_grad()
def ancestral_sample(eps_fn, shape: tuple[int, int], schedule: nn.Module,
                     generator: torch.Generator | None = None) -> torch.Tensor:
    """Ancestral sampling (Ho et al. 2020, Algorithm 2) from x_T ~ N(0, I) down to x_0,
    with σ_n² = β_n: the one sampler of DBC's DDPM (chapter "A diffusion model") and of
    Diffusion Policy (chapter "The benchmark").

    Args:
        eps_fn: ``(x_n, n) -> ε̂``, with ``n`` a ``(B,)`` tensor of steps.
        shape: ``(B, dim)`` of the samples.
        schedule: a module with the buffers of :func:`register_schedule`.
    """
    on = schedule.betas.device  # the noise is drawn where the model is
    x = torch.randn(shape, generator=generator, device=on)
    for n in reversed(range(len(schedule.betas))):
        eps_hat = eps_fn(x, torch.full((shape[0],), n, dtype=torch.long, device=on))
        a, ab, b = schedule.alphas[n], schedule.alpha_bars[n], schedule.betas[n]
        x = (x - b / (1.0 - ab).sqrt() * eps_hat) / a.sqrt()
        if n > 0:
            x = x + b.sqrt() * torch.randn(x.shape, generator=generator, device=on)
    return x


# The ε-networks: the book's own (None) and the authors' (their dbc/ddpm.py MLPDiffusion).
AUTHORS_ARCHITECTURE = "authors"
ARCHITECTURES = (None, AUTHORS_ARCHITECTURE)


def embedded_layers(depth: int, architecture: str | None = None) -> int:
    """Hidden layers with a step embedding of an ε-network of ``depth``.

    ``None``, the book's own convention: ``depth`` hidden layers, each with its embedding.
    ``"authors"``: their ``MLPDiffusion(depth=d)`` (``dbc/ddpm.py`` in
    NTURobotLearningLab/DBC) builds ``d`` hidden linear layers and ``d − 1`` embeddings,
    and its forward pass uses the first ``d − 1`` layers with their embeddings only (the
    ``d``-th is never called): ``d − 1`` step-conditioned hidden layers, then the output
    layer, which is :class:`~dbc_lite.core.nets.StepConditionedMLP` of depth ``d − 1``.

    Raises:
        ValueError: an unknown architecture, or fewer than one embedded layer.
    """
    if architecture not in ARCHITECTURES:
        raise ValueError(f"unknown ε-network architecture {architecture!r}; "
                         f"choose from {ARCHITECTURES}")
    layers = depth - 1 if architecture == AUTHORS_ARCHITECTURE else depth
    if layers < 1:
        raise ValueError(f"depth {depth} under {architecture!r} leaves no hidden layer")
    return layers


class DDPM(nn.Module):
    """A DDPM over vectors of size ``dim``.

    Args:
        dim: size of ``x`` (state size + action size for DBC).
        n_steps: number of diffusion steps T.
        width: hidden width of the ε-network.
        depth: hidden layers of the ε-network.
    """

    def __init__(self, dim: int, n_steps: int = 1000, width: int = 128, depth: int = 4):
        super().__init__()
        self.dim, self.n_steps = dim, n_steps
        self.eps_net = StepConditionedMLP(dim, n_steps, width, depth)
        register_schedule(self, sigmoid_beta_schedule(n_steps))

    def q_sample(self, x0: torch.Tensor, n: torch.Tensor, eps: torch.Tensor) -> torch.Tensor:
        """Forward noising: ``x_n = sqrt(ᾱ_n) x_0 + sqrt(1 − ᾱ_n) ε``."""
        ab = self.alpha_bars[n].unsqueeze(-1)
        return ab.sqrt() * x0 + (1.0 - ab).sqrt() * eps

    def diffusion_loss(
        self,
        x0: torch.Tensor,
        n: torch.Tensor | None = None,
        eps: torch.Tensor | None = None,
        reduction: str = "mean",
        generator: torch.Generator | None = None,
    ) -> torch.Tensor:
        """``L_diff = ||ε̂(x_n, n) − ε||²`` averaged over dimensions (Eq. 2).

        Args:
            x0: ``(B, dim)`` clean samples.
            n: ``(B,)`` steps; antithetic random steps when ``None``.
            eps: ``(B, dim)`` noise; standard normal when ``None``.
            reduction: ``"mean"`` (a scalar, mean over batch and dimensions) or
                ``"none"`` (one value per sample).
        """
        if x0.ndim != 2 or x0.shape[1] != self.dim:
            raise ValueError(f"x0 must have shape (B, {self.dim}), got {tuple(x0.shape)}")
        if n is None:
            n = antithetic_steps(len(x0), self.n_steps, generator, x0.device)
        if eps is None:
            eps = torch.randn(x0.shape, generator=generator, device=x0.device)
        per_sample = (self.eps_net(self.q_sample(x0, n, eps), n) - eps).pow(2).mean(-1)
        if reduction == "none":
            return per_sample
        if reduction == "mean":
            return per_sample.mean()
        raise ValueError(f"reduction must be 'mean' or 'none', got {reduction!r}")

    def sample(self, n_samples: int, generator: torch.Generator | None = None) -> torch.Tensor:
        """Joint samples ``(n_samples, dim)`` by :func:`ancestral_sample`."""
        return ancestral_sample(self.eps_net, (n_samples, self.dim), self, generator)

    def fit(self, data: torch.Tensor, steps: int, lr: float = 1e-3, batch_size: int = 128,
            seed: int = 0, progress: bool = True,
            on_step: StepCallback | None = None) -> list[float]:
        """Train on ``data`` (``(N, dim)``, already normalized) by :func:`dbc_lite.core.nets.fit_loop`
        (``on_step(step, loss)`` after every step).

        Returns:
            The loss of every step.
        """
        validate.tensor("data", data)
        if data.ndim != 2 or data.shape[1] != self.dim:
            raise InputError(f"data must have shape (N, {self.dim}), got {tuple(data.shape)}")
        validate.training(steps, lr, batch_size)
        data = data.to(self.betas.device)  # the pairs go where the model is
        g = device.generator(seed, self.betas.device)
        # Linear decay to 0, as the authors do for the policy: the last steps refine.
        return fit_loop(self, lambda idx: self.diffusion_loss(data[idx], generator=g),
                        len(data), steps, lr, batch_size, g, "diffusion model", progress,
                        on_step)
