"""Where the networks train: one device setting for the whole library (book chapter
"Introduction", section on running the experiments).

The device is chosen by ``reproduce --device``, ``DBC_LITE_DEVICE``, or by default: CUDA
where available at the ``paper`` budget, else the CPU (the other budgets are sized for a
laptop CPU). :func:`using` sets it for a block. Every model builds its parameters on the
CPU from the seed, then moves them to :func:`current` (a seed gives the same initial
weights on every device), and draws its noise from a :func:`generator` there; on the CPU
every number is the one it was before the setting existed.
"""

from __future__ import annotations

import contextlib
import contextvars
import os

import torch

from dbc_lite.validate import InputError

ENV_VAR = "DBC_LITE_DEVICE"
# The budget a run is at (the book's machinery sets it: dbc_book.budget), for the default.
BUDGET_ENV_VAR = "DBC_LITE_BUDGET"
# The budget whose default device is CUDA where there is one: the authors' sizes.
GPU_BUDGET = "paper"
KINDS = ("cpu", "cuda")

# The device of the current block (:func:`using`); ``None``: resolved from the
# environment (:func:`resolve`) on each call of :func:`current`.
_CURRENT: contextvars.ContextVar[torch.device | None] = contextvars.ContextVar(
    "device", default=None)


def resolve(requested: str | torch.device | None = None, budget: str | None = None
            ) -> torch.device:
    """The device a run uses: ``requested`` (``"cpu"``, ``"cuda:1"``...; ``None`` or ``""``:
    none), else ``$DBC_LITE_DEVICE``, else CUDA where available at the ``paper`` budget
    (``budget``, default ``$DBC_LITE_BUDGET``), else the CPU.

    Raises:
        InputError: an unknown device, or CUDA where torch sees none, naming the source.
    """
    source = "--device"
    if requested in (None, ""):
        requested, source = os.environ.get(ENV_VAR) or None, ENV_VAR
    if requested is None:
        budget = budget or os.environ.get(BUDGET_ENV_VAR)
        cuda = budget == GPU_BUDGET and torch.cuda.is_available()
        return torch.device("cuda" if cuda else "cpu")
    try:
        device = torch.device(requested)
    except (RuntimeError, TypeError):
        raise InputError(f"unknown device {requested!r} (from {source}); use one of "
                         f"{', '.join(KINDS)} (or cuda:<index>)") from None
    if device.type not in KINDS:
        raise InputError(f"device {requested!r} (from {source}) is not supported; use one "
                         f"of {', '.join(KINDS)}")
    if device.type == "cuda":
        if not torch.cuda.is_available():
            raise InputError(
                f"device {requested!r} (from {source}) was requested, but torch "
                f"{torch.__version__} sees no CUDA GPU here (built with CUDA "
                f"{torch.version.cuda or 'none: a CPU wheel'}); use --device cpu, or "
                "install a CUDA build of torch on a machine with a GPU")
        if device.index is not None and device.index >= torch.cuda.device_count():
            raise InputError(f"device {requested!r} (from {source}): this machine has "
                             f"{torch.cuda.device_count()} CUDA device(s)")
    return device


def current() -> torch.device:
    """The device of the current block (:func:`using`), else the one :func:`resolve`
    gives from the environment."""
    device = _CURRENT.get()
    return device if device is not None else resolve()


@contextlib.contextmanager
def using(device: str | torch.device | None):
    """Inside the block, models, data and generators are placed on ``device`` (resolved
    and checked by :func:`resolve`; ``None``: the default)."""
    token = _CURRENT.set(resolve(device))
    try:
        yield _CURRENT.get()
    finally:
        _CURRENT.reset(token)


def generator(seed: int, device: torch.device | None = None) -> torch.Generator:
    """A random generator on ``device`` (default :func:`current`) seeded with ``seed``: on
    the CPU it draws what ``torch.Generator().manual_seed(seed)`` draws."""
    return torch.Generator(device=device or current()).manual_seed(seed)


def describe(device: torch.device) -> str:
    """The device in words for provenance: ``cpu``, or ``cuda:0 (NVIDIA H100 ...)``."""
    if device.type != "cuda":
        return str(device)
    index = device.index if device.index is not None else torch.cuda.current_device()
    return f"cuda:{index} ({torch.cuda.get_device_name(index)})"
