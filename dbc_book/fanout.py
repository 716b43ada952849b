"""An experiment's independent pieces as parallel Ray tasks (book chapter "Introduction",
section on running the experiments): ``python -m dbc_book reproduce <experiment> --jobs N``
starts a local Ray with ``N`` CPUs and runs the pieces there, ``--ray-address ADDRESS``
runs them on an existing cluster. Ray is an optional extra, ``pip install -e
".[cluster]"``.

Each task is :func:`run_piece_task`: a pure function from (experiment, configuration,
piece, device) to the piece's rows and runs, everything it draws seeded inside it
(:mod:`dbc_book.experiments.base`). The rows come back in the order of the pieces, not of
their completion, and are joined as the sequential run joins them, so the result is the
sequential run's, row for row and bit for bit, apart from its timing metrics (and provided
every task uses as many torch threads as the sequential run: one, see
:data:`TASK_THREADS`).

Where the run's device is a GPU, each task asks Ray for ``1 / N`` of one, so that ``N``
tasks share a GPU.
"""

from __future__ import annotations

import logging
import os

import pandas as pd
import torch
from tqdm.auto import tqdm

from dbc_book import budget, loss_traces, resume

from dbc_lite import data
from dbc_lite.device import using
from dbc_book.experiments import get_experiment
from dbc_book.experiments.base import Recorder, take
from dbc_book.provenance import RESULTS_ENV
from dbc_lite.validate import InputError

INSTALL = 'pip install -e ".[cluster]"'
# One torch thread per task: a task has one CPU of Ray's, and the numbers of a run are
# those of its thread count (the stored results were made with one thread).
TASK_THREADS = 1
# Local Ray's shared-memory store: the tasks pass back rows, not tensors, so a small one
# does (Ray's default takes 30% of the memory).
OBJECT_STORE_BYTES = 256 * 1024 ** 2
# The environment a task needs from the command's: where the datasets and results are,
# and the kernels torch and MKL round with (the same rows need the same rounding).
FORWARDED_ENV = (data.DATA_DIR_ENV, RESULTS_ENV, budget.ENV_VAR,
                 "ATEN_CPU_CAPABILITY", "MKL_CBWR")
# Ray runs its workers up to 15 nice levels below the command that started it. On a
# machine shared with other work that starves them: on our 2 busy cores, under `nice -n
# 10`, the two tasks of a maze smoke run (at nice 19) got 1.5% of a core each, where
# processes at nice 10 got 6-9%, and had not finished after 16 minutes. A local Ray's
# tasks run at the command's own priority instead, so that `nice -n 10 ... --jobs 2` is
# as nice as the run without --jobs (191.6 s against its 197.4 s).
LOCAL_WORKER_NICENESS = "0"


class PieceFailed(OSError):
    """A piece of a run fanned out over Ray whose worker died (killed, out of memory, a lost
    node), not one whose code raised: the pieces finished before it are kept, and the same
    command resumes from them (:mod:`dbc_book.resume`)."""


def require_ray(jobs: int | None = None):
    """The ``ray`` module.

    Raises:
        InputError: ray is not installed, saying how to install the extra.
    """
    try:
        import ray
    except ImportError:
        asked = f"--jobs {jobs}" if jobs else "--ray-address"
        raise InputError(f"{asked} runs the experiment's pieces as Ray tasks, and ray is "
                         f"not installed: install the extra with `{INSTALL}` (or run "
                         "without --jobs)") from None
    return ray


def run_piece_task(name: str, config, piece, device: str
                   ) -> tuple[list[list], list[dict], list[tuple[str, list[float]]]]:
    """One Ray task: ``piece`` of the experiment ``name`` under ``config`` on ``device``,
    its rows, runs and training losses (:mod:`dbc_book.loss_traces`), as the sequential
    run records them."""
    torch.set_num_threads(TASK_THREADS)
    experiment = get_experiment(name)
    rec = Recorder(experiment.rows_as or name, progress=False)
    with using(device), loss_traces.recording() as traces, loss_traces.piece(piece):
        experiment.run_piece(config, piece, rec)
    return rec.rows, rec.runs, traces


def run_fanned_out(name: str, config, pieces: list, jobs: int, on: torch.device,
                   address: str | None = None, progress: bool = True
                   ) -> tuple[pd.DataFrame, list[dict]]:
    """The pieces of a run of ``config`` as Ray tasks, on a local Ray of ``jobs`` CPUs
    (started and stopped here) or on the cluster at ``address``; the rows and runs
    joined in the order of ``pieces``, as :func:`dbc_book.experiments.base.run_pieces`
    joins them. Inside :func:`dbc_book.resume.keeping`, each piece is kept as it finishes
    and the pieces kept before are not run again.

    Raises:
        InputError: ray is not installed.
        PieceFailed: a task's worker died (:func:`task_result`).
    """
    ray = require_ray(jobs)
    store = resume.current()  # the pieces an earlier run finished (dbc_book.resume)
    outputs = {i: store.get(piece) for i, piece in enumerate(pieces)} if store else {}
    outputs = {i: kept for i, kept in outputs.items() if kept is not None}
    if len(outputs) == len(pieces):  # all finished before: nothing to run
        return _joined(name, pieces, outputs)
    started = not ray.is_initialized()
    if started:
        env = {k: os.environ[k] for k in FORWARDED_ENV if k in os.environ}
        common = dict(include_dashboard=False, logging_level=logging.ERROR,
                      runtime_env={"env_vars": env})
        if address:
            ray.init(address=address, **common)
        else:
            os.environ.setdefault("RAY_worker_niceness", LOCAL_WORKER_NICENESS)
            ray.init(num_cpus=jobs, num_gpus=torch.cuda.device_count(),
                     object_store_memory=OBJECT_STORE_BYTES, **common)
    try:
        gpus = 1.0 / jobs if on.type == "cuda" else 0
        task = ray.remote(run_piece_task).options(num_cpus=1, num_gpus=gpus, max_retries=0)
        shared_config = ray.put(config)
        refs = {task.remote(name, shared_config, piece, on.type): i
                for i, piece in enumerate(pieces) if i not in outputs}
        with tqdm(total=len(pieces), initial=len(outputs), desc=f"{name}: pieces",
                  disable=not progress) as bar:
            waiting = list(refs)
            while waiting:
                done, waiting = ray.wait(waiting, num_returns=1)
                for ref in done:  # kept as it finishes: a stop loses only what runs
                    outputs[refs[ref]] = task_result(ray, ref, pieces[refs[ref]], store)
                    if store is not None:
                        store.put(pieces[refs[ref]], *outputs[refs[ref]])
                bar.update(len(done))
    finally:
        if started:
            ray.shutdown()
    return _joined(name, pieces, outputs)


# What Ray raises where a task's worker or node died, not its code.
SYSTEM_FAILURES = ("WorkerCrashedError", "NodeDiedError", "OutOfMemoryError",
                   "ObjectLostError")


def task_result(ray, ref, piece, store: resume.PieceStore | None):
    """A finished task's output; where its worker died, a :class:`PieceFailed` of one
    line naming the piece and where the finished pieces are kept (an error the piece's
    code raised comes through as it is).

    Raises:
        PieceFailed: the task's worker or node died.
    """
    failures = tuple(getattr(ray.exceptions, n) for n in SYSTEM_FAILURES
                     if hasattr(ray.exceptions, n))
    try:
        return ray.get(ref)
    except failures as e:
        kept = (f"; the {store.count()} pieces finished so far are kept in {store.folder}, "
                "and the same command resumes from them" if store is not None else "")
        first = str(e).strip().splitlines()[0] if str(e).strip() else ""
        raise PieceFailed(f"the Ray task of piece {piece!r} failed, its worker died "
                          f"({type(e).__name__}: {first}){kept}") from None


def _joined(name: str, pieces: list, outputs: dict) -> tuple[pd.DataFrame, list[dict]]:
    """The pieces' rows and runs in the order of the pieces, whatever finished first, and
    their training losses into the caller's recording in the same order."""
    rec = Recorder(get_experiment(name).rows_as or name)
    for i in range(len(pieces)):
        take(rec, *outputs[i])
    return rec.result()
