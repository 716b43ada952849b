"""The results store: one experiment at one budget is a pair of files under ``results/``,
``<experiment>-<budget>.csv`` (one row per run and metric) and ``.json`` (its provenance);
book chapter "Introduction", section on stored results.

The store verifies its data. A JSON records its configuration and the configuration's
hash, and the sha256 and row count of its CSV; :func:`dbc_book.reproduction.check_results`
(``python -m dbc_book check-results``) checks every stored pair against the code (the hash of the configuration
the code would run now) and against itself (the CSV's hash and rows). A pair is written
CSV first, then JSON, each through a temporary file and a rename: a crash between the two
leaves a CSV whose hash its JSON does not record, which the store refuses to read.

Each experiment also stores a run at the smoke budget, its *reference*: the tests recompute
it and compare row by row (:mod:`dbc_book.smoke_references`), so a code change that changes
an experiment's numbers fails a test until the reference is regenerated; and each result
at another budget records the hash of the reference's numbers that the same code made,
so that regenerating the reference makes the results it no longer matches fail
:func:`~dbc_book.reproduction.check_results` until they are rerun too. Running an
experiment into the store is :func:`dbc_book.reproduction.reproduce`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as dt
import hashlib
import io
import json
import os
import time
from pathlib import Path
from typing import Callable, Iterable

import pandas as pd

import dbc_lite
from dbc_book import loss_traces
from dbc_book.budget import Budget, get_budget
from dbc_lite.device import resolve as resolve_device, using as using_device
from dbc_book.experiments import get_experiment
from dbc_book.experiments.base import COLUMNS
from dbc_lite import files
from dbc_book.provenance import REPO_ROOT, RESULTS_ENV, git_commit, machine

try:
    import fcntl
except ImportError:  # Windows: cells run one at a time there
    fcntl = None

REFERENCE_BUDGET = "smoke"
# Metrics that measure the machine, not the method: left out of reference comparisons.
TIMING_METRICS = frozenset({"train_seconds", "episodes_per_second", "steps_per_second",
                            "episodes_per_second_ratio"})


class StoredResultError(ValueError):
    """A stored result that does not verify (hashes, rows, a missing half of a pair)."""


def atomic_write_many(items: Iterable[tuple[str | Path, bytes | Callable]]) -> list[Path]:
    """Write several files, all of them staged before any is renamed into place: a
    failure while writing (a full disk) leaves every destination as it was."""
    items = [(Path(p), d) for p, d in items]
    tmps: list[Path] = []
    try:
        for path, data in items:
            path.parent.mkdir(parents=True, exist_ok=True)
            write = data if callable(data) else (lambda f, b=data: f.write(b))
            tmps.append(files.staged(path, write))
        for tmp, (path, _) in zip(tmps, items):
            os.replace(tmp, path)
    finally:
        for tmp in tmps:
            tmp.unlink(missing_ok=True)
    return [p for p, _ in items]


def results_dir() -> Path:
    """``$DBC_LITE_RESULTS`` or the repository's ``results/``."""
    return Path(os.environ.get(RESULTS_ENV, REPO_ROOT / "results"))


def _hashed(config, f: dataclasses.Field) -> bool:
    """Whether a field enters a configuration: not one marked ``{"config": False}``
    (functions of a registry entry), nor one marked ``{"omit_default": True}`` that holds
    its default (an opt-in variant added after results were stored: at its default, the
    configuration and its hash are those of the stored results)."""
    if not f.metadata.get("config", True):
        return False
    return not (f.metadata.get("omit_default") and getattr(config, f.name) == f.default)


def config_dict(config) -> dict:
    """A configuration dataclass as plain JSON data, its fields as :func:`_hashed` selects
    them."""
    if dataclasses.is_dataclass(config) and not isinstance(config, type):
        return {f.name: config_dict(getattr(config, f.name))
                for f in dataclasses.fields(config) if _hashed(config, f)}
    if isinstance(config, dict):
        return {str(k): config_dict(v) for k, v in config.items()}
    if isinstance(config, (list, tuple)):
        return [config_dict(v) for v in config]
    return config


def config_hash(config) -> str:
    """First 16 hex digits of the sha256 of the configuration as canonical JSON."""
    text = json.dumps(config_dict(config), sort_keys=True, ensure_ascii=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def point_hashes(config) -> dict[str, str]:
    """Per point of an experiment of points (the budget and data-size studies), the hash of
    what makes its rows: the point (its task, variant, seeds, budget and data) and the
    configuration's version. A run of some points may merge into a stored result of
    another configuration when every point it keeps has the same hash there
    (:func:`dbc_book.preflight.check_mergeable`): a point given more seeds reruns alone."""
    version = getattr(config, "protocol", None)
    return {p.name: point_hash(p, version) for p in config.points()}


def point_hash(point, version) -> str:
    """The hash of one point of :func:`point_hashes` (``version``: the configuration's)."""
    return config_hash({"point": point, "protocol": version})


def stored_paths(name: str, budget_name: str, directory: Path | None = None):
    directory = Path(directory or results_dir())
    return directory / f"{name}-{budget_name}.csv", directory / f"{name}-{budget_name}.json"


def regenerate_command(name: str, budget_name: str) -> str:
    return f"python -m dbc_book reproduce {name} --budget {budget_name}"


def numbers_hash(df: pd.DataFrame) -> str:
    """sha256 of a result's numbers without its timing metrics, each value to 6
    significant digits: what a reference records and a result checks."""
    df = pd.read_csv(io.StringIO(df.to_csv(index=False)))  # as stored: "" reads as NaN
    rows = df[~df.metric.isin(TIMING_METRICS)]
    text = "\n".join(",".join(map(str, r[:-1])) + f",{r[-1]:.6g}"
                     for r in rows[COLUMNS].itertuples(index=False))
    return hashlib.sha256(text.encode()).hexdigest()


def same_rows(a: pd.DataFrame, b: pd.DataFrame) -> bool:
    """Whether two results are the same CSV apart from their timing metrics: the same
    rows, in the same order, to the last digit."""
    def text(df):
        return df[~df.metric.isin(TIMING_METRICS)].to_csv(index=False)
    return text(a) == text(b)


def run(name: str, budget: str | Budget | None = None, progress: bool = True,
        tasks: list[str] | None = None, methods: list[str] | None = None,
        device: str | None = None, jobs: int = 1, ray_address: str | None = None,
        points: list[str] | None = None) -> tuple[pd.DataFrame, dict]:
    """Run an experiment (or some of its cells, or of its points); returns its results
    and provenance.

    Args:
        device: where it trains (:func:`dbc_lite.device.resolve`: ``None`` is
            ``$DBC_LITE_DEVICE`` or the budget's default); recorded in the provenance's
            machine, not in the configuration.
        jobs, ray_address: more than one job, or an address, runs the experiment's pieces
            as Ray tasks (:mod:`dbc_book.fanout`) with the same rows as one job.
        points: the points of an experiment of points (``--point``; ``None``: all).
    """
    experiment = get_experiment(name)
    budget = get_budget(budget)
    config = experiment.config.from_budget(budget)
    on = resolve_device(device, budget.name)
    commit = git_commit()  # before the run: the code this process imported
    start = time.perf_counter()
    cells = experiment.select(tasks, methods) if experiment.cells else None
    chosen = experiment.select_points(config, points) if experiment.points else None
    with loss_traces.recording() as traces:
        if jobs > 1 or ray_address:
            from dbc_book.fanout import run_fanned_out  # ray is an optional extra

            df, runs = run_fanned_out(name, config, experiment.split(config, cells, chosen),
                                      jobs, on, ray_address, progress)
        else:
            with using_device(on):
                if cells:
                    df, runs = experiment.run(config, progress, *cells)
                elif chosen:
                    df, runs = experiment.run(config, progress, chosen)
                else:
                    df, runs = experiment.run(config, progress)
    provenance = {
        "experiment": name, "budget": budget.name,
        "seeds": (sorted({s for p in config.points() for s in p.seeds})
                  if experiment.points is not None  # each point may have its own
                  else list(getattr(config, "seeds", None) or config.budget.seeds)),
        "config": config_dict(config), "config_hash": config_hash(config),
        "dbc_lite_version": dbc_lite.__version__, "git_commit": commit,
        "date": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
        "machine": machine(on), "wall_seconds": round(time.perf_counter() - start, 1),
        "runs": runs,
    }
    if experiment.points is not None:
        provenance["point_hashes"] = point_hashes(config)
    if budget.name == REFERENCE_BUDGET:  # what the reference check compares on another CPU
        provenance["loss_traces"] = loss_traces.stored(traces)
    if jobs > 1 or ray_address:
        provenance["fanout"] = {"jobs": jobs, "ray_address": ray_address or "local",
                                "pieces": len(experiment.split(config, cells, chosen))}
    if cells or chosen:
        provenance["completed"] = (
            sorted([t, m] for t in cells[0] for m in cells[1]) if cells
            else sorted(list(experiment.points(config)[p]) for p in chosen))
        # A run taken from a kept piece keeps the commit that made it (dbc_book.resume).
        provenance["runs"] = [{"git_commit": commit, **r} for r in runs]
    return df, provenance


# ------------------------------------------------------------------ the pair


@contextlib.contextmanager
def merge_lock(directory: Path | None, name: str):
    """An exclusive lock on ``<results>/.<name>.lock`` (where ``fcntl`` exists), held
    while a restricted run reads the stored pair it merges into, and while it merges and
    writes: another run's write (its CSV renamed, its JSON not yet) is never read half."""
    path = Path(directory or results_dir()) / f".{name}.lock"
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w") as f:
        if fcntl is not None:
            fcntl.flock(f, fcntl.LOCK_EX)  # released when the file closes
        yield


def write_pair(name: str, budget_name: str, df: pd.DataFrame, provenance: dict,
               directory: Path | None = None) -> tuple[Path, Path]:
    """Write ``<name>-<budget>.csv`` and ``.json`` (recording the CSV's sha256 and rows),
    both in full to temporary files, then renamed, CSV first: a failure while writing (a
    full disk) leaves the stored pair as it was, and no temporary file."""
    csv_path, json_path = stored_paths(name, budget_name, directory)
    data = df.to_csv(index=False).encode()
    provenance = {**provenance, "csv_sha256": hashlib.sha256(data).hexdigest(),
                  "csv_rows": len(df)}
    if budget_name != REFERENCE_BUDGET:
        provenance["smoke_reference"] = reference_hash(name, directory)
    else:
        provenance["numbers_sha256"] = numbers_hash(df)
    atomic_write_many([(csv_path, data), (json_path, (json.dumps(
        provenance, indent=2, ensure_ascii=False) + "\n").encode())])
    return csv_path, json_path


def read_pair(csv_path: Path, json_path: Path) -> tuple[pd.DataFrame, dict]:
    """A stored pair, verified against itself.

    Raises:
        StoredResultError: a missing file, a JSON that does not parse, or a CSV whose
            sha256 or row count is not the one its JSON records.
    """
    for path in (csv_path, json_path):
        if not path.is_file():
            raise StoredResultError(f"{path} is missing (its pair is half written)")
    provenance = read_json(json_path)
    data = csv_path.read_bytes()
    if provenance.get("csv_sha256") != hashlib.sha256(data).hexdigest():
        raise StoredResultError(f"{csv_path}: its sha256 is not the one {json_path.name} "
                                "records (edited, or written by another run)")
    df = pd.read_csv(io.BytesIO(data))
    if provenance.get("csv_rows") != len(df):
        raise StoredResultError(f"{csv_path}: {len(df)} rows, {json_path.name} records "
                                f"{provenance.get('csv_rows')}")
    return df, provenance


def read_json(path: Path) -> dict:
    """A stored provenance file, or a :class:`StoredResultError` naming it."""
    try:
        provenance = json.loads(path.read_text())
    except ValueError as e:  # UnicodeDecodeError is one too
        provenance = e
    if not isinstance(provenance, dict):
        raise StoredResultError(f"{path} does not parse as a provenance record (a JSON "
                                f"object): {provenance}; it is corrupt or not a stored result")
    return provenance


def reference_hash(name: str, directory: Path | None = None) -> str | None:
    """The numbers hash of the stored smoke reference of ``name``, or ``None``."""
    _, json_path = stored_paths(name, REFERENCE_BUDGET, directory)
    if not json_path.is_file():
        return None
    return read_json(json_path).get("numbers_sha256")


def load_stored(name: str, budget: str | Budget, directory: Path | None = None
                ) -> tuple[pd.DataFrame, dict] | None:
    """Stored results and provenance, or ``None`` if absent or made by another
    configuration.

    Raises:
        StoredResultError: a pair that does not verify against itself.
    """
    experiment = get_experiment(name)
    budget = get_budget(budget)
    csv_path, json_path = stored_paths(name, budget.name, directory)
    if not (csv_path.exists() or json_path.exists()):
        return None
    df, provenance = read_pair(csv_path, json_path)
    if provenance.get("config_hash") != config_hash(experiment.config.from_budget(budget)):
        return None
    return df, provenance


def load_or_run(name: str, budget: str | Budget | None = None, progress: bool = True
                ) -> tuple[pd.DataFrame, dict]:
    """Valid stored results of this budget if there are any, else a fresh run."""
    stored = load_stored(name, get_budget(budget))
    return stored if stored is not None else run(name, budget, progress)
