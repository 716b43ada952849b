"""Reproduce an experiment into the results store, and check what the store holds (book
chapter "Introduction", section on stored results; ``python -m dbc_book reproduce`` and
``check-results``).

:func:`reproduce` checks first everything that can fail without training
(:mod:`dbc_book.preflight`), reruns the smoke reference and compares it with the stored one
(:mod:`dbc_book.smoke_references`), runs the experiment (:func:`dbc_book.results.run`) and writes
its pair, or merges the cells or points it ran into the stored pair. :func:`check_results`
verifies every stored pair against the code and itself. The store itself, below all of these, is
:mod:`dbc_book.results`.
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import pandas as pd

from dbc_book import resume, results
from dbc_book.budget import BUDGETS, Budget, get_budget
from dbc_book.experiments import EXPERIMENTS, get_experiment, maze
from dbc_book.experiments.base import saving_models
from dbc_book.preflight import check_mergeable, preflight
from dbc_book.smoke_references import check_reference
from dbc_book.results import (REFERENCE_BUDGET, StoredResultError, config_hash, merge_lock,
                              point_hashes, reference_hash, regenerate_command, results_dir,
                              stored_paths, write_pair)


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
    old_df, old = results.read_pair(csv_path, json_path)
    done = {tuple(c) for c in provenance["completed"]}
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
    (:func:`dbc_book.preflight.preflight`). At the book and paper budgets each finished
    piece is kept until the result is written, and a rerun of a stopped run takes the
    pieces it kept (:mod:`dbc_book.resume`).
    ``save_models``: a folder where the run's trained models are saved
    (:meth:`dbc_book.experiments.base.Recorder.keep`); ``device``, ``jobs`` and
    ``ray_address`` as :func:`dbc_book.results.run` takes them.
    """
    restricted = bool(tasks or methods or points)
    tasks, methods = preflight(name, budget, directory, tasks, methods, save_models,
                               device, jobs, ray_address, points)
    budget = get_budget(budget)
    checked = None
    if budget.name != REFERENCE_BUDGET:
        # The smoke reference this result will record must be what this code makes; it
        # was made on a CPU, so it is checked on one, whatever device the run uses.
        smoke, meta = results.run(name, REFERENCE_BUDGET, False, tasks, methods,
                                  device="cpu", points=_smoke_points(name, points))
        checked = check_reference(name, smoke, meta["loss_traces"], directory)
        if checked.notice():
            print(checked.notice(), file=sys.stderr)
    # A book or paper run keeps its finished pieces and takes those an earlier run of it
    # kept (dbc_book.resume); not when it saves its models, which kept pieces do not have.
    store = (resume.store_for(directory or results_dir(), name, budget.name,
                              config_hash(get_experiment(name).config.from_budget(budget)))
             if budget.name != REFERENCE_BUDGET and save_models is None else None)
    if store is not None:
        taken = pieces_of_other_seeds(name, budget, store, directory)
        if taken:
            print(f"{name}: {taken} pieces taken from the stored result of the same "
                  f"configuration at other seeds", file=sys.stderr)
    with saving_models(save_models), resume.keeping(store):
        df, provenance = results.run(name, budget, progress, tasks, methods, device, jobs,
                                     ray_address, points)
    if checked is not None:
        provenance["smoke_reference_check"] = checked.as_provenance()
    if store is not None and store.taken:
        provenance["resumed_pieces"] = store.taken
    if not restricted:  # a full run replaces the stored result
        paths = write_pair(name, budget.name, df, provenance, directory)
    else:
        # Two cells run at once (two terminals) must not overwrite each other's rows.
        with merge_lock(directory, name):
            df, provenance = _merge(name, budget, df, provenance, directory)
            paths = write_pair(name, budget.name, df, provenance, directory)
    if store is not None:
        store.clear()  # stored: the pieces are in the result now
    return paths



def repin(name: str, directory: Path | None = None, progress: bool = True
          ) -> tuple[Path, Path]:
    """A new smoke reference of ``name`` after a change of the smoke budget alone, keeping
    the book and paper results made against the old one valid.

    The stored reference's own configuration (its budget as it records it) must still be
    this code's at those sizes, and this code's run there must pass the reference check
    (:func:`dbc_book.smoke_references.check_reference`): then this code makes what the code that
    made the stored results made. The new reference, run at today's smoke budget, records
    the references it replaces (``replaces``), and :func:`check_results` accepts a result
    pinned to any of them.

    Raises:
        StoredResultError: no stored reference, or one whose configuration is not this
            code's at its sizes (the code changed more than the budget: regenerate it,
            and the results pinned to it).
        ValueError: the smoke budget did not change (nothing to re-pin).
        dbc_book.smoke_references.ReferenceMismatch: this code does not make the stored
            reference at its sizes.
    """
    experiment = get_experiment(name)
    csv_path, json_path = stored_paths(name, REFERENCE_BUDGET, directory)
    _, old = results.read_pair(csv_path, json_path)
    try:
        old_budget = Budget.from_dict(old["config"]["budget"])
    except (KeyError, TypeError, ValueError) as e:
        raise StoredResultError(f"{json_path}: its configuration records no budget this "
                                f"code reads ({e})") from None
    if at_todays_smoke_budget(name, directory):
        raise ValueError(f"{json_path} was made at today's smoke budget: nothing to re-pin "
                         f"(to regenerate it: {regenerate_command(name, REFERENCE_BUDGET)})")
    if config_hash(experiment.config.from_budget(old_budget)) != old.get("config_hash"):
        raise StoredResultError(
            f"{json_path}: its configuration is not this code's at its own budget, so more "
            f"than the smoke budget changed; regenerate it "
            f"({regenerate_command(name, REFERENCE_BUDGET)}) and the results pinned to it")
    # Each run as a fresh process makes it: no DDPM kept from an earlier experiment (`repin
    # all`), whose training the reference would then lack.
    maze.forget_ddpms()
    df, meta = results.run(name, old_budget, progress, device="cpu")
    checked = check_reference(name, df, meta["loss_traces"], directory)
    maze.forget_ddpms()
    df, meta = results.run(name, REFERENCE_BUDGET, progress, device="cpu")
    meta["replaces"] = [{"numbers_sha256": old.get("numbers_sha256"),
                         "config_hash": old.get("config_hash"),
                         "git_commit": old.get("git_commit"),
                         "reproduced": checked.as_provenance()}] + old.get("replaces", [])
    return write_pair(name, REFERENCE_BUDGET, df, meta, directory)


def at_todays_smoke_budget(name: str, directory: Path | None = None) -> bool:
    """Whether the stored smoke reference of ``name`` was made at today's smoke budget
    (its configuration is the code's): :func:`repin` has nothing to do."""
    _, json_path = stored_paths(name, REFERENCE_BUDGET, directory)
    now = get_experiment(name).config.from_budget(get_budget(REFERENCE_BUDGET))
    return json_path.is_file() and (
        results.read_json(json_path).get("config_hash") == config_hash(now))


def pinnable_hashes(name: str, directory: Path | None = None) -> set[str]:
    """The smoke-reference numbers a book or paper result of ``name`` may be pinned to:
    the stored reference's and those it replaces (:func:`repin`)."""
    _, json_path = stored_paths(name, REFERENCE_BUDGET, directory)
    if not json_path.is_file():
        return set()
    stored = results.read_json(json_path)
    return {stored.get("numbers_sha256")} | {
        r.get("numbers_sha256") for r in stored.get("replaces", [])}


def _rows_of_points_at_other_seeds(experiment, config, df: pd.DataFrame,
                                   stored: dict[str, str]) -> pd.Series:
    """Which stored rows belong to a point that is this code's point at the seeds its rows
    have (its stored hash is that point's hash)."""
    version = getattr(config, "protocol", None)
    keys = experiment.points(config)
    taken = pd.Series(False, index=df.index)
    for point in config.points():
        if getattr(point, "seeds", None) is None or point.name not in stored:
            continue
        task, variant = keys[point.name]
        rows = (df["task"] == task) & (df["variant"] == variant)
        seeds = tuple(sorted(int(s) for s in df.loc[rows, "seed"].unique()))
        if seeds and stored[point.name] == (
                results.point_hash(dataclasses.replace(point, seeds=seeds), version)):
            taken |= rows
    return taken


def _with_seeds(config, seeds: tuple[int, ...]):
    """``config`` at ``seeds``: its own seed list where it has one, else its budget's."""
    if getattr(config, "seeds", None) is not None:
        return dataclasses.replace(config, seeds=seeds)
    return dataclasses.replace(config, budget=dataclasses.replace(config.budget, seeds=seeds))


def pieces_of_other_seeds(name: str, budget: Budget, store: resume.PieceStore,
                          directory: Path | None) -> int:
    """Put into ``store`` the pieces that the stored result of ``name`` at ``budget`` has,
    where that result is this code's configuration at other seeds (a study given more
    seeds) and the experiment's pieces are one seed each
    (:attr:`dbc_book.experiments.Experiment.rows_of_piece`): each piece's rows and runs,
    with the commit that made them. Returns how many it put (0 where the result is of
    another configuration, or absent)."""
    experiment = get_experiment(name)
    csv_path, json_path = stored_paths(name, budget.name, directory)
    if experiment.rows_of_piece is None or not json_path.is_file():
        return 0
    df, old = results.read_pair(csv_path, json_path)
    config = experiment.config.from_budget(budget)
    if experiment.points is not None and "point_hashes" in old:
        # point by point: a point given seeds of its own (authors_settings' part d) is
        # another configuration only in its point's hash
        if old["point_hashes"] == results.point_hashes(config):
            return 0  # every point as stored: a run to make them again
        taken_rows = _rows_of_points_at_other_seeds(experiment, config, df,
                                                    old["point_hashes"])
    else:
        seeds = tuple(old.get("seeds", ()))
        if not seeds or old.get("config_hash") == config_hash(config) or (
                config_hash(_with_seeds(config, seeds)) != old.get("config_hash")):
            return 0  # the same seeds (kept pieces, if any, are in the store), or another run
        taken_rows = df["seed"].isin(seeds)
    makers = {p["piece"]: (p["git_commit"], p["code"])
              for p in old.get("resumed_pieces") or []}
    put = 0
    for piece in experiment.split(config):
        picks = experiment.rows_of_piece(config, piece)
        if store.has(piece):
            continue
        mine = (df[list(picks)] == pd.Series(picks)).all(axis=1)
        if not mine.any() or not taken_rows[mine].all():
            continue
        rows = [[v.item() if hasattr(v, "item") else v for v in row]
                for row in df[mine].itertuples(index=False)]
        runs = [r for r in old["runs"] if all(r.get(k) == v for k, v in picks.items())]
        if rows:
            # the commit that trained it: kept by an earlier resume, else its runs' own
            # (a run of other points stamps the result's commit, not its pieces')
            commits = {r.get("git_commit") for r in runs} - {None}
            own = (commits.pop(), None) if len(commits) == 1 else (old.get("git_commit"), None)
            store.put(piece, rows, runs, [], made_by=makers.get(repr(piece), own))
            put += 1
    return put


def _smoke_points(name: str, points: list[str] | None) -> list[str] | None:
    """The points of the smoke reference that a run of ``points`` is checked against:
    those of the same names, or every point where the smoke budget has none of them (the
    paper budget's parts of ``authors_settings``, c and c2, are b and a at their length)."""
    if not points:
        return None
    config = get_experiment(name).config.from_budget(get_budget(REFERENCE_BUDGET))
    smoke = [p for p in points if p in get_experiment(name).points(config)]
    return smoke or None


# ------------------------------------------------------------------- checks


def _check_one(json_path: Path, directory: Path) -> str | None:
    name, _, budget_name = json_path.stem.rpartition("-")
    if name not in EXPERIMENTS or budget_name not in BUDGETS:
        return f"{json_path}: not a stored result of a known experiment and budget"
    fix = regenerate_command(name, budget_name)
    try:
        df, provenance = results.read_pair(json_path.with_suffix(".csv"), json_path)
    except (StoredResultError, ValueError) as e:
        return f"{e}; regenerate it: {fix}"
    config = EXPERIMENTS[name].config.from_budget(get_budget(budget_name))
    if provenance.get("config_hash") != config_hash(config):
        return (f"{json_path}: made by configuration {provenance.get('config_hash')}, the "
                f"code's is {config_hash(config)}; regenerate it: {fix}")
    if EXPERIMENTS[name].points is not None and (
            stale := _stale_points(config, provenance.get("point_hashes") or {}, df, name)):
        return (f"{json_path}: its points {stale} were made with other settings than the "
                f"code's (point hashes {provenance.get('point_hashes')}, the code's "
                f"{point_hashes(config)}); regenerate it: {fix}")
    if budget_name != REFERENCE_BUDGET and (provenance.get("smoke_reference")
                                            not in pinnable_hashes(name, directory)):
        return (f"{json_path}: made by code whose smoke reference had numbers "
                f"{provenance.get('smoke_reference')}, the stored reference's are "
                f"{reference_hash(name, directory)}; regenerate it: {fix}")
    return None


def _stale_points(config, stored: dict[str, str], df, name: str) -> list[str]:
    """The points of a stored result of points that the code would not make as stored:
    one whose hash differs, one the code no longer has, and one the code has, stored
    without its hash but with rows. A point the code added and no run has made yet (no
    hash, no rows) is not stale: the result holds no rows of it."""
    ours, keys = point_hashes(config), EXPERIMENTS[name].points(config)
    held = set(zip(df.task, df.variant))
    return sorted([p for p in stored if stored[p] != ours.get(p)]
                  + [p for p in ours if p not in stored and keys[p] in held])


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
    return problems
