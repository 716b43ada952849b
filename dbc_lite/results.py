"""The results store: one experiment at one budget is a pair of files under ``results/``,
``<experiment>-<budget>.csv`` (one row per run and metric) and ``.json`` (its provenance);
book chapter "Introduction", section on stored results.

The store verifies its data. A JSON records its configuration and the configuration's
hash, and the sha256 and row count of its CSV; :func:`check_results` (``python -m dbc_lite
check-results``) checks every stored pair against the code (the hash of the configuration
the code would run now) and against itself (the CSV's hash and rows). A pair is written
CSV first, then JSON, each through a temporary file and a rename: a crash between the two
leaves a CSV whose hash its JSON does not record, which the store refuses to read.

Each experiment also stores a run at the smoke budget, its *reference*: the tests recompute
it and compare row by row (:mod:`dbc_lite.references`), so a code change that changes
an experiment's numbers fails a test until the reference is regenerated; and each result
at another budget records the hash of the reference's numbers that the same code made,
so that regenerating the reference makes the results it no longer matches fail
:func:`check_results` until they are rerun too.
"""

from __future__ import annotations

import contextlib
import dataclasses
import datetime as dt
import hashlib
import io
import json
import os
import sys
import time
from pathlib import Path

try:
    import fcntl
except ImportError:  # Windows: cells run one at a time there
    fcntl = None

import pandas as pd

import dbc_lite
from dbc_lite import loss_traces
from dbc_lite.budget import BUDGETS, Budget, get_budget
from dbc_lite.device import resolve as resolve_device, using as using_device
from dbc_lite.experiments import EXPERIMENTS, get_experiment
from dbc_lite.experiments.base import COLUMNS, saving_models
from dbc_lite.files import atomic_write_many
from dbc_lite.provenance import REPO_ROOT, git_commit, machine

RESULTS_ENV = "DBC_LITE_RESULTS"
REFERENCE_BUDGET = "smoke"
# Metrics that measure the machine, not the method: left out of reference comparisons.
TIMING_METRICS = frozenset({"train_seconds", "episodes_per_second", "steps_per_second",
                            "episodes_per_second_ratio"})


class StoredResultError(ValueError):
    """A stored result that does not verify (hashes, rows, a missing half of a pair)."""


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
    (:func:`dbc_lite.preflight.check_mergeable`): a point given more seeds reruns alone."""
    version = getattr(config, "protocol", None)
    return {p.name: config_hash({"point": p, "protocol": version}) for p in config.points()}


def stored_paths(name: str, budget_name: str, directory: Path | None = None):
    directory = Path(directory or results_dir())
    return directory / f"{name}-{budget_name}.csv", directory / f"{name}-{budget_name}.json"


def regenerate_command(name: str, budget_name: str) -> str:
    return f"python -m dbc_lite reproduce {name} --budget {budget_name}"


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
            as Ray tasks (:mod:`dbc_lite.fanout`) with the same rows as one job.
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
            from dbc_lite.fanout import run_fanned_out  # ray is an optional extra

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
        provenance["runs"] = [{**r, "git_commit": commit} for r in runs]
    return df, provenance


# ------------------------------------------------------------------ the pair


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


# ------------------------------------------------------ reproduce, merge cells


@contextlib.contextmanager
def _merge_lock(directory: Path | None, name: str):
    """An exclusive lock on ``<results>/.<name>.lock`` (where ``fcntl`` exists)."""
    path = Path(directory or results_dir()) / f".{name}.lock"
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w") as f:
        if fcntl is not None:
            fcntl.flock(f, fcntl.LOCK_EX)  # released when the file closes
        yield


def _merge(name: str, budget: Budget, df: pd.DataFrame, provenance: dict,
           directory: Path | None) -> tuple[pd.DataFrame, dict]:
    """Rows of the cells just run, merged into the stored result of the same
    configuration.

    Raises:
        StoredResultError: the stored result was made by another configuration: its
            cells would be dropped silently, so the run stops, naming them.
    """
    csv_path, json_path = stored_paths(name, budget.name, directory)
    if not (csv_path.exists() or json_path.exists()):
        return df, provenance
    old_df, old = read_pair(csv_path, json_path)
    done = {tuple(c) for c in provenance["completed"]}
    from dbc_lite.preflight import check_mergeable  # the pre-flight's check, again here

    check_mergeable(name, budget, old, get_experiment(name).config.from_budget(budget), done,
                    directory)
    columns = get_experiment(name).cell_columns  # (task, method), or (task, variant)
    keep = [c not in done for c in zip(*(old_df[k].astype(str) for k in columns))]
    merged = {**provenance,
              "completed": sorted(map(list, done | {tuple(c) for c in old["completed"]})),
              "wall_seconds": provenance["wall_seconds"] + old.get("wall_seconds", 0.0),
              "runs": [r for r in old["runs"] if tuple(r[k] for k in columns) not in done]
              + provenance["runs"]}
    if "loss_traces" in provenance:  # a smoke reference made cell by cell keeps them all
        merged["loss_traces"] = old.get("loss_traces", []) + provenance["loss_traces"]
    return pd.concat([old_df[keep], df], ignore_index=True), merged


def reproduce(name: str, budget: str | Budget | None = None, directory: Path | None = None,
              progress: bool = True, tasks: list[str] | None = None,
              methods: list[str] | None = None, save_models: Path | None = None,
              device: str | None = None, jobs: int = 1, ray_address: str | None = None,
              points: list[str] | None = None) -> tuple[Path, Path]:
    """Run an experiment and store it; an experiment of cells (Table 1) may be run for
    some tasks and methods, one of points (the budget and data-size studies) for some
    points, whose rows then replace theirs in the stored result.

    Everything that can fail without training is checked first
    (:func:`dbc_lite.preflight.preflight`).
    ``save_models``: a folder where the run's trained models are saved
    (:meth:`dbc_lite.experiments.base.Recorder.keep`); ``device``, ``jobs`` and
    ``ray_address`` as :func:`run` takes them.
    """
    from dbc_lite.preflight import preflight  # they read the store: imported here
    from dbc_lite.references import check_reference

    restricted = bool(tasks or methods or points)
    tasks, methods = preflight(name, budget, directory, tasks, methods, save_models,
                               device, jobs, ray_address, points)
    experiment = get_experiment(name)
    budget = get_budget(budget)
    checked = None
    if budget.name != REFERENCE_BUDGET:
        # The smoke reference this result will record must be what this code makes; it
        # was made on a CPU, so it is checked on one, whatever device the run uses.
        smoke, meta = run(name, REFERENCE_BUDGET, False, tasks, methods, device="cpu",
                          points=points)
        checked = check_reference(name, smoke, meta["loss_traces"], directory)
        if checked.notice():
            print(checked.notice(), file=sys.stderr)
    with saving_models(save_models):
        df, provenance = run(name, budget, progress, tasks, methods, device, jobs,
                             ray_address, points)
    if checked is not None:
        provenance["smoke_reference_check"] = checked.as_provenance()
    if not restricted:  # a full run replaces the stored result
        return write_pair(name, budget.name, df, provenance, directory)
    # Two cells run at once (two terminals) must not overwrite each other's rows.
    with _merge_lock(directory, name):
        df, provenance = _merge(name, budget, df, provenance, directory)
        return write_pair(name, budget.name, df, provenance, directory)


def load_or_run(name: str, budget: str | Budget | None = None, progress: bool = True
                ) -> tuple[pd.DataFrame, dict]:
    """Valid stored results of this budget if there are any, else a fresh run."""
    stored = load_stored(name, get_budget(budget))
    return stored if stored is not None else run(name, budget, progress)


# ------------------------------------------------------------------- checks


def _check_one(json_path: Path, directory: Path) -> str | None:
    name, _, budget_name = json_path.stem.rpartition("-")
    if name not in EXPERIMENTS or budget_name not in BUDGETS:
        return f"{json_path}: not a stored result of a known experiment and budget"
    fix = regenerate_command(name, budget_name)
    try:
        _, provenance = read_pair(json_path.with_suffix(".csv"), json_path)
    except (StoredResultError, ValueError) as e:
        return f"{e}; regenerate it: {fix}"
    config = EXPERIMENTS[name].config.from_budget(get_budget(budget_name))
    if provenance.get("config_hash") != config_hash(config):
        return (f"{json_path}: made by configuration {provenance.get('config_hash')}, the "
                f"code's is {config_hash(config)}; regenerate it: {fix}")
    ours = point_hashes(config) if EXPERIMENTS[name].points is not None else None
    if ours is not None and provenance.get("point_hashes") != ours:
        return (f"{json_path}: its point hashes {provenance.get('point_hashes')} are not the "
                f"code's {ours}; regenerate it: {fix}")
    if budget_name != REFERENCE_BUDGET and (provenance.get("smoke_reference")
                                            != reference_hash(name, directory)):
        return (f"{json_path}: made by code whose smoke reference had numbers "
                f"{provenance.get('smoke_reference')}, the stored reference's are "
                f"{reference_hash(name, directory)}; regenerate it: {fix}")
    return None


def check_results(directory: Path | None = None) -> list[str]:
    """Every problem of the stored results in ``directory``, one line each naming the
    file and the command that regenerates it; ``[]`` when all verify."""
    directory = Path(directory or results_dir())
    problems = [p for j in sorted(directory.glob("*.json")) if (p := _check_one(j, directory))]
    problems += [f"{c}: no {c.with_suffix('.json').name} beside it; regenerate it: "
                 f"{regenerate_command(*c.stem.rsplit('-', 1))}"
                 for c in sorted(directory.glob("*.csv")) if not c.with_suffix(".json").exists()]
    problems += [f"{e.name}: no smoke reference results/{e.name}-{REFERENCE_BUDGET}.csv; "
                 f"create it: {regenerate_command(e.name, REFERENCE_BUDGET)}"
                 for e in EXPERIMENTS.values()
                 if not stored_paths(e.name, REFERENCE_BUDGET, directory)[1].exists()]
    from dbc_lite.teaching import check_models  # the chapters' stored models, results/models

    problems += check_models(directory)
    return problems
