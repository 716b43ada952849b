"""What the two baselines share (book chapter "The benchmark"): their training, a seeded
fit of a sampling model on normalized expert pairs, and their checkpoints, which carry
the sampler's random state so that a loaded model draws what the saved one would have.
"""

from __future__ import annotations

import contextlib
from pathlib import Path
from typing import Callable

import torch

from dbc_lite import checkpoint, device, validate
from dbc_lite.core.demonstrations import (Demonstrations, Normalizer, check_demonstrations,
                                          normalized_pairs)
from dbc_lite.core.nets import fit_loop, flush_denormals


def check_arguments(demos, steps, lr, batch_size, **integers: tuple) -> None:
    """A baseline's training arguments: the demonstrations, the shared
    :func:`dbc_lite.validate.training` settings, and each ``name=(value, low)`` an
    :func:`dbc_lite.validate.integer`."""
    check_demonstrations(demos)
    validate.training(steps, lr, batch_size)
    for name, (value, low) in integers.items():
        validate.integer(name, value, low)


def fit_sampler(demos: Demonstrations, build: Callable, loss: Callable, steps: int, lr: float,
                batch_size: int, seed: int, name: str, progress: bool,
                min_std: float | None = None, flush: bool = False):
    """Fit a baseline: ``build(obs_normalizer, action_normalizer, actions)`` makes the model
    from ``seed`` (its weights, then its sampler's generator), and ``loss(model, states,
    actions, generator)`` is minimized on minibatches of the normalized pairs (Adam, linear
    decay, clip 0.5: :func:`dbc_lite.core.nets.fit_loop`). ``flush`` flushes subnormal
    floats to zero while training (:func:`~dbc_lite.core.nets.flush_denormals`).

    Returns:
        The model and its per-step loss.
    """
    states, actions, obs_norm, act_norm = normalized_pairs(demos, min_std)
    torch.manual_seed(seed)
    model = build(obs_norm, act_norm, actions)
    model.generator.manual_seed(seed)
    g = device.generator(seed, states.device)
    with flush_denormals() if flush else contextlib.nullcontext():
        losses = fit_loop(model, lambda idx: loss(model, states[idx], actions[idx], g),
                          len(states), steps, lr, batch_size, g, name, progress)
    return model, losses


def save(model, path: str | Path, kind: str, settings: dict, obs_dim: int, action_dim: int,
         task: str | None = None) -> Path:
    """:func:`dbc_lite.checkpoint.save` for a model that acts by sampling: its normalizers
    and its generator's state go with the network."""
    return checkpoint.save(path, kind, model.state_dict(), settings, obs_dim, action_dim,
                           task, {"obs": model.obs_normalizer,
                                  "action": model.action_normalizer},
                           {"generator": model.generator.get_state(),
                            "generator_device": model.generator.device.type})


def load(cls, path: str | Path, kind: str, task: str | None = None, positional=lambda c: ()):
    """The model :func:`save` wrote, in eval mode; ``positional(c)`` gives the
    constructor's arguments after the normalizers, read from the checkpoint ``c``."""
    c = checkpoint.load(path, kind, task)
    model = checkpoint.build(cls, Normalizer.from_saved(c["normalizers"]["obs"]),
                             Normalizer.from_saved(c["normalizers"]["action"]),
                             *positional(c), **c["settings"])
    model.load_state_dict(c["state_dict"])
    # A CPU generator's state and a CUDA one's are different things: one cannot be the other.
    saved_on = c["extra"].get("generator_device", "cpu")
    if saved_on != model.generator.device.type:
        raise checkpoint.CheckpointError(
            f"{path} holds the random state of a {saved_on} sampler; load it on a "
            f"{saved_on} device (dbc_lite.device.using({saved_on!r}) or "
            f"DBC_LITE_DEVICE={saved_on})")
    model.generator.set_state(c["extra"]["generator"])
    return model.eval()
