"""What ``python -m dbc_book reproduce`` checks before its first gradient step (book
chapter "Introduction", section on stored results), so that a long run does not fail at
its end: the names, that the folders it writes can be written, that every dataset of the
authors it reads is present (or is downloaded now), and that every stored file it reads or
merges into verifies.
"""

from __future__ import annotations

import tempfile
from pathlib import Path

from dbc_book.budget import Budget, get_budget
from dbc_lite.data import official_path
from dbc_book.experiments import EXPERIMENTS, get_experiment
from dbc_book.results import (REFERENCE_BUDGET, StoredResultError, config_hash, merge_lock,
                              point_hashes, read_pair, regenerate_command, results_dir,
                              stored_paths)
from dbc_lite import validate
from dbc_lite.device import resolve as resolve_device
from dbc_book.fanout import require_ray
from dbc_lite.validate import InputError


def writable_dir(path: str | Path, what: str) -> None:
    """``path`` is a folder that can be written, or can be made; checked before a long
    run, so that it does not fail at its end (nothing is created).

    Raises:
        InputError: ``path`` (or a folder above it) is a file, or it cannot be written.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError(f"{what} {path} is a file, not a folder: give a folder")
    existing = next(p for p in (path, *path.parents) if p.exists())
    if not existing.is_dir():
        raise InputError(f"{what} {path} cannot be made: {existing} is a file")
    try:  # the one reliable test (permissions, read-only file systems): write a file
        tempfile.TemporaryFile(dir=existing).close()
    except OSError as e:
        raise InputError(f"{what} {path} cannot be written ({e.strerror or e})") from None


def check_mergeable(name: str, budget: Budget, old: dict, config, done: set,
                     directory: Path | None) -> None:
    """A restricted run merges into a result of its own configuration only (else its
    other cells would be dropped silently), or, for an experiment of points, into one
    whose every point it keeps has the point hash of ``config``
    (:func:`dbc_book.results.point_hashes`: those rows are what ``config`` would make)."""
    code_hash = config_hash(config)
    if old.get("config_hash") == code_hash:
        return
    stale = sorted({tuple(c) for c in old.get("completed", [])} - done)
    experiment = get_experiment(name)
    if experiment.points is not None and "point_hashes" in old:
        names = {key: point for point, key in experiment.points(config).items()}
        ours = point_hashes(config)
        changed = [list(key) for key in stale
                   if key not in names or old["point_hashes"].get(names[key]) != ours[names[key]]]
        if not changed:
            return
        stale = changed
    csv_path, json_path = stored_paths(name, budget.name, directory)
    fix = regenerate_command(name, budget.name)
    raise StoredResultError(
        f"{json_path} was made by another configuration (hash {old.get('config_hash')}, "
        f"the code's is {code_hash}); a restricted run would drop its "
        f"cells {[list(c) for c in stale]}, whose settings changed. Rerun them all ({fix}) "
        f"or move {csv_path.name} and {json_path.name} aside first.")


def preflight(name: str, budget: str | Budget | None = None, directory: Path | None = None,
              tasks: list[str] | None = None, methods: list[str] | None = None,
              save_models: Path | None = None, device: str | None = None, jobs: int = 1,
              ray_address: str | None = None, points: list[str] | None = None
              ) -> tuple[list[str] | None, list[str] | None]:
    """What :func:`reproduce` checks before its first gradient step: the names, the
    device (CUDA asked for where there is none), that Ray is installed where the run fans
    out (``jobs > 1`` or ``ray_address``), that the results folder (and ``save_models``)
    can be written, that every dataset of the authors the run reads is present (or
    downloads it), and that every stored file it will read or merge into verifies.
    Returns the tasks and methods, resolved (method aliases to their names) for an
    experiment of cells. ``points``: the points of an experiment of points
    (``--point``).

    Raises:
        ValueError: an unknown name or point, a restriction of an experiment without
            cells or points.
        InputError: a folder that is a file or cannot be written.
        DatasetError: a dataset that is missing, corrupt or cannot be downloaded.
        StoredResultError: a stored file it needs that is missing, corrupt or made by
            another configuration.
    """
    experiment = get_experiment(name)
    budget = get_budget(budget)
    resolve_device(device, budget.name)
    validate.integer("jobs", jobs, 1)
    if jobs > 1 or ray_address:
        require_ray(jobs if jobs > 1 else None)
        if save_models is not None:
            raise InputError("--save-models keeps the models of a run in this process: run "
                             "without --jobs and --ray-address to keep them")
    if (tasks or methods) and not experiment.cells:
        cells = " and ".join(repr(e.name) for e in EXPERIMENTS.values() if e.cells)
        raise InputError(f"--task and --method apply to the {cells} experiment"
                         f"{'s' if ' and ' in cells else ''} only")
    if points and experiment.points is None:
        names = " and ".join(repr(e.name) for e in EXPERIMENTS.values() if e.points)
        raise InputError(f"--point applies to the {names} experiments only")
    cells = experiment.select(tasks, methods) if experiment.cells else None
    writable_dir(directory or results_dir(), "the results folder (--results-dir)")
    if save_models is not None:
        writable_dir(save_models, "the models folder (--save-models)")
    config = experiment.config.from_budget(budget)
    chosen = experiment.select_points(config, points) if points else None
    for dataset in experiment.official_datasets(config, tasks):
        official_path(dataset)
    if budget.name != REFERENCE_BUDGET:  # the reference this run is checked against
        reference = stored_paths(name, REFERENCE_BUDGET, directory)
        if not any(p.exists() for p in reference):
            raise InputError(
                f"{reference[0]} is missing: a {budget.name}-budget run is checked against "
                f"the smoke reference in its results folder; copy results/{reference[0].name}"
                f" and its .json there, or make one: python -m dbc_book reproduce {name} "
                f"--budget {REFERENCE_BUDGET} --results-dir {reference[0].parent}")
        read_pair(*reference)
    csv_path, json_path = stored_paths(name, budget.name, directory)
    # A full run replaces the stored result; a restricted one merges into it.
    if (tasks or methods or points) and (csv_path.exists() or json_path.exists()):
        with merge_lock(directory, name):  # not while another run writes the pair
            _, old = read_pair(csv_path, json_path)
        done = ({(t, m) for t in cells[0] for m in cells[1]} if cells
                else {experiment.points(config)[p] for p in chosen})
        check_mergeable(name, budget, old, config, done, directory)
    return cells if cells else (tasks, methods)
