"""The training losses of a run, as its smoke reference's fingerprint (book chapter
"Introduction", section on stored results).

Inside :func:`recording`, every training loop's per-step losses are kept
(:func:`dbc_lite.core.nets.fit_loop`, :func:`dbc_lite.core.policy.train_policy` and its
stacked form, which a block of :func:`dbc_lite.core.nets.watching` watches), with the piece
of the experiment that trained them (:func:`piece`), and outside nothing is. A smoke run's losses are what another kind of CPU
reproduces: its float rounding moves them by about 1e-6 of their size over the smoke
budget's few hundred steps, while a change of method (a loss term removed, a model trained
differently) moves them by percents from the first steps on. Its outcome metrics do not
survive so well: one rounding difference can flip an evaluation episode.
"""

from __future__ import annotations

import contextlib
import contextvars
from typing import Hashable, Iterator, Sequence

from dbc_lite.core.nets import StepCallback, watching
# What the policy's training loops say they train: a policy without a guide (BC) or with
# one (DBC, π_DM); every other label is a model (a guide, a baseline), which the guided
# policies trained after it in a piece may use.
from dbc_lite.core.policy import GUIDED_POLICY, POLICY  # noqa: F401  (read from here)

Trace = tuple[str | None, str, list[float]]  # (piece, what was trained, losses)
_ACTIVE: contextvars.ContextVar[list | None] = contextvars.ContextVar("loss_traces",
                                                                      default=None)
_PIECE: contextvars.ContextVar[str | None] = contextvars.ContextVar("piece", default=None)


@contextlib.contextmanager
def recording() -> Iterator[list[Trace]]:
    """Inside the block, every training loop's losses are appended to the list it yields,
    as ``(piece, what was trained, losses)``; nested blocks each get their own list."""
    traces: list[Trace] = []
    outermost = _ACTIVE.get() is None  # an inner block's watcher is the outer one's
    token = _ACTIVE.set(traces)
    try:
        with watching(_watch) if outermost else contextlib.nullcontext():
            yield traces
    finally:
        _ACTIVE.reset(token)


def _watch(what: str) -> StepCallback:
    """A training loop starts: its losses go to the innermost open :func:`recording`."""
    losses: list[float] = []  # filled step by step
    traces = _ACTIVE.get()
    if traces is not None:
        traces.append((_PIECE.get(), what, losses))
    return lambda step, loss: losses.append(float(loss))


@contextlib.contextmanager
def piece(key: Hashable) -> Iterator[None]:
    """Inside the block, what is trained belongs to the experiment's piece ``key``
    (:func:`dbc_book.experiments.base.run_pieces`)."""
    token = _PIECE.set(str(key))
    try:
        yield
    finally:
        _PIECE.reset(token)


def record(label: str, losses: Sequence[float], of_piece: str | None = None) -> None:
    """Keep one training's per-step losses, when a :func:`recording` block is open
    (``of_piece``: its piece, when it was trained elsewhere; default: the current one)."""
    traces = _ACTIVE.get()
    if traces is not None:
        traces.append((of_piece or _PIECE.get(), label, [float(x) for x in losses]))


def _sampled(n: int) -> list[int]:
    """The steps a reference keeps of an ``n``-step training: the first 10, then every
    10th, and the last."""
    return sorted(set(range(min(n, 10))) | set(range(10, n, 10)) | {n - 1}) if n else []


def stored(traces: list[Trace]) -> list[dict]:
    """Loss traces as a smoke reference stores them: the piece, what was trained, its
    steps, and its losses at the first 10 steps, every 10th and the last, to 7 significant
    digits."""
    return [{"piece": key, "trained": label, "steps": len(losses),
             "losses": [float(f"{losses[i]:.7g}") for i in _sampled(len(losses))]}
            for key, label, losses in traces]
