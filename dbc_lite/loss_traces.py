"""The training losses of a run, as its smoke reference's fingerprint (book chapter
"Introduction", section on stored results).

Every training loop (:func:`dbc_lite.nets.fit_loop`, :func:`dbc_lite.policy.train_policy`
and its stacked form) hands its per-step losses to :func:`record`; inside
:func:`recording` they are kept, outside nothing is. A smoke run's losses are what another
kind of CPU reproduces: its float rounding moves them by about 1e-6 of their size over the
smoke budget's few hundred steps, while a change of method (a loss term removed, a model
trained differently) moves them by percents from the second step on. Its outcome metrics
do not survive so well: one rounding difference can flip an evaluation episode.
"""

from __future__ import annotations

import contextlib
import contextvars
from typing import Iterator, Sequence

_ACTIVE: contextvars.ContextVar[list | None] = contextvars.ContextVar("loss_traces",
                                                                      default=None)


@contextlib.contextmanager
def recording() -> Iterator[list[tuple[str, list[float]]]]:
    """Inside the block, every training loop's losses are appended to the list it yields,
    as ``(what was trained, losses)``; nested blocks each get their own list."""
    traces: list[tuple[str, list[float]]] = []
    token = _ACTIVE.set(traces)
    try:
        yield traces
    finally:
        _ACTIVE.reset(token)


def record(label: str, losses: Sequence[float]) -> None:
    """Keep one training's per-step losses, when a :func:`recording` block is open."""
    traces = _ACTIVE.get()
    if traces is not None:
        traces.append((label, [float(x) for x in losses]))


def _sampled(n: int) -> list[int]:
    """The steps a reference keeps of an ``n``-step training: the first 10, then every
    10th, and the last."""
    return sorted(set(range(min(n, 10))) | set(range(10, n, 10)) | {n - 1}) if n else []


def stored(traces: list[tuple[str, list[float]]]) -> list[dict]:
    """Loss traces as a smoke reference stores them: what was trained, its steps, and its
    losses at the first 10 steps, every 10th and the last, to 7 significant digits."""
    return [{"trained": label, "steps": len(losses),
             "losses": [float(f"{losses[i]:.7g}") for i in _sampled(len(losses))]}
            for label, losses in traces]
