"""Checks of the arguments of the library's public entry points (book chapter
"Introduction"): bad input gets an :class:`InputError` naming the parameter, the value and
what is allowed, before any work is done. A check only looks, never changes a value; the
module imports nothing of the library, so that every module can raise its errors.
"""

from __future__ import annotations

import math
import numbers

import numpy as np
import torch



class InputError(ValueError):
    """A bad argument of a public entry point, or a training that diverged; the message
    names the parameter (or the step), the value and what is allowed."""


class DatasetError(ValueError):
    """A dataset file is missing, corrupt, or not what it claims to be."""


def number(name: str, value, low: float | None = None, high: float | None = None,
           low_open: bool = False) -> None:
    """``value`` is a finite real number in ``[low, high]`` (``(low, high]`` with
    ``low_open``)."""
    allowed = "a finite number" + (f" {'>' if low_open else '>='} {low:g}" if low is not None
                                   else "") + (f" and <= {high:g}" if high is not None else "")
    if isinstance(value, bool) or not isinstance(value, (numbers.Real, np.floating,
                                                         np.integer)):
        raise InputError(f"{name} must be {allowed}, got {value!r} "
                         f"({type(value).__name__})")
    v = float(value)
    if not math.isfinite(v) or (low is not None and (v <= low if low_open else v < low)) or (
            high is not None and v > high):
        raise InputError(f"{name} must be {allowed}, got {value!r}")


def integer(name: str, value, low: int | None = 1) -> None:
    """``value`` is an integer (Python or numpy), at least ``low``."""
    allowed = "an integer" + (f" >= {low}" if low is not None else "")
    if isinstance(value, bool) or not isinstance(value, (numbers.Integral, np.integer)):
        raise InputError(f"{name} must be {allowed}, got {value!r} "
                         f"({type(value).__name__})")
    if low is not None and value < low:
        raise InputError(f"{name} must be {allowed}, got {value}")


def training(steps, lr, batch_size) -> None:
    """The settings every training loop shares: ``steps >= 1``, ``lr > 0`` finite,
    ``batch_size >= 1``."""
    integer("steps", steps, 1)
    number("lr", lr, 0.0, low_open=True)
    integer("batch_size", batch_size, 1)


def integers(name: str, values, low: int, distinct: bool = False) -> None:
    """``values`` is a non-empty tuple of integers >= ``low`` (``distinct``: no repeats)."""
    if not values or any(isinstance(v, bool) or not isinstance(v, int) or v < low
                         for v in values) or (distinct and len(set(values)) != len(values)):
        raise InputError(f"{name} must be {'distinct ' if distinct else ''}integers >= {low}, "
                         f"at least one, got {values!r}")


def seeds(seeds: tuple[int, ...] | None, name: str) -> None:
    """``seeds`` is ``None`` (the budget's) or distinct integers >= 0, at least one."""
    if seeds is not None:  # None: the budget's
        integers(name, seeds, 0, distinct=True)


def tensor(name: str, x, ndim: int | None = None, dims: dict[int, int] | None = None,
           rows: int | None = None, finite: bool = True) -> None:
    """``x`` is a torch tensor with ``ndim`` dimensions, size ``dims[i]`` along axis
    ``i``, ``rows`` along its first axis, at least one element, and (``finite``) no NaN
    or infinite value."""
    if not isinstance(x, torch.Tensor):
        raise InputError(f"{name} must be a torch.Tensor, got {type(x).__name__}")
    shape = tuple(x.shape)
    if ndim is not None and x.ndim != ndim:
        raise InputError(f"{name} must have {ndim} dimensions, got shape {shape}")
    for axis, size in (dims or {}).items():
        if shape[axis] != size:
            raise InputError(f"{name} must have size {size} along axis {axis}, got shape "
                             f"{shape}")
    if rows is not None and shape[0] != rows:
        raise InputError(f"{name} must have {rows} rows (as many as the states), got "
                         f"shape {shape}")
    if x.numel() == 0:
        raise InputError(f"{name} is empty (shape {shape})")
    if finite and not torch.isfinite(x).all():
        raise InputError(f"{name} contains {int((~torch.isfinite(x)).sum())} NaN or "
                         "infinite values")


def pairs(states, actions, obs_dim: int | None = None, action_dim: int | None = None
          ) -> None:
    """Normalized expert pairs for a ``fit``: ``(N, obs_dim)`` states and ``(N,
    action_dim)`` actions, N >= 1, finite (see :func:`dbc_lite.core.demonstrations.normalized_pairs`)."""
    tensor("states", states, 2, {1: obs_dim} if obs_dim is not None else None)
    tensor("actions", actions, 2, {1: action_dim} if action_dim is not None else None,
           rows=len(states))


def fitted(model, what: str = "fit(states, actions, steps, lr)") -> None:
    """``model`` has been fit (its ``fitted`` property), else an error saying what to
    call first."""
    if not getattr(model, "fitted", True):
        raise InputError(f"{type(model).__name__} is not fitted: call {what} before using "
                         "it (or load a saved one)")


def finite_loss(step: int, total: torch.Tensor, what: str = "training",
                **terms: torch.Tensor) -> None:
    """Stop a training whose loss became NaN or infinite, naming the step and the loss
    terms (``total`` may hold one loss per stacked policy)."""
    if bool(torch.isfinite(total).all()):
        return
    shown = ", ".join(f"{k}={_values(v)}" for k, v in {**terms, "total": total}.items())
    raise InputError(f"{what} diverged at step {step}: the loss is not finite ({shown}); "
                     "lower lr (or lam), or check the data for extreme values")


def _values(v) -> str:
    v = torch.as_tensor(v).detach().flatten()
    return f"{v.item():.4g}" if v.numel() == 1 else "[" + ", ".join(
        f"{x:.4g}" for x in v.tolist()) + "]"


def actions(value, n: int, action_dim: int, episodes, steps) -> np.ndarray:
    """A policy's actions for ``n`` episodes at once: exactly ``(n, action_dim)`` (no
    broadcasting of ``(n,)`` or ``(n, 1)``) and finite; a non-finite action names its
    episode and step. Returns them as an array."""
    a = np.asarray(value)
    if a.shape != (n, action_dim):
        raise InputError(f"act returned actions of shape {a.shape}; expected ({n}, "
                         f"{action_dim}): one row per episode stepped, {action_dim} "
                         "numbers per action (the task's action size)")
    if not np.issubdtype(a.dtype, np.number):
        raise InputError(f"act returned actions of dtype {a.dtype}; expected numbers")
    bad = ~np.isfinite(a).all(axis=1)
    if bad.any():
        j = int(np.flatnonzero(bad)[0])
        raise InputError(f"act returned a non-finite action {a[j].tolist()} in episode "
                         f"{int(episodes[j])} at step {int(steps[j])}")
    return a
