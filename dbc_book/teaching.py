"""The trained models the chapters teach with (chapters 1 to 5): stored once at the
``book`` budget, drawn by every build of the book.

A figure that shows what a trained policy does (where BC fails, the loss landscape of a
diffusion model, its samples, the trajectories of Section 5.4) must show a model trained
at the budget its prose describes, even when the notebook itself runs at the ``smoke``
budget to prove that the code runs. ``python -m dbc_book teaching-models`` trains these
models with the very functions the chapters call, on the chapters' data and seed, and
writes them under ``results/models/``: one checkpoint per model (:mod:`dbc_lite.checkpoint`)
and, per set, ``<set>-<budget>.json`` with the provenance of the run (configuration and its
hash, budget, seed, commit, date, machine, wall time per model), the sha256 of every file,
and the training curves the chapters plot (``<set>-<budget>-curves.npz``).

:func:`load_set` reads a set back, checking each file's sha256 and that the set was made at
the ``book`` budget by the configuration the code would run now; each loaded model carries
its provenance (``model.teaching``), which :func:`dbc_book.notebook.drawn_from` checks
and states under a figure. :func:`check_models` is the part of ``check-results`` that
verifies the stored sets.

Why a command of its own and not ``reproduce``: ``reproduce`` writes an experiment's
rows (one CSV per experiment, over all its seeds) and its stored results are what the
chapters' tables report; these are single models of one seed, kept for drawing, with no
rows to report, so they have their own small store beside it.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import io
import json
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import numpy as np

import dbc_lite
from dbc_book.budget import Budget, get_budget
from dbc_lite.files import atomic_write_many
from dbc_book.provenance import git_commit, machine

TEACHING_BUDGET = "book"  # the budget the chapters' prose describes
SEED = 1  # the seed every chapter's worked example trains with
EVAL_EPISODES = 100  # evaluation episodes of a teaching figure: the book budget's


class TeachingModelError(ValueError):
    """A stored teaching model that is missing, changed, stale or not of the book budget."""


@dataclass(frozen=True)
class ModelSet:
    """One chapter group's models: how they are trained, and what is hashed.

    Attributes:
        name: the set's name (``maze``, ``generalization``, ``spiral``).
        chapters: the chapters that draw it, for the provenance and the error messages.
        train: ``train(budget, seed, progress)`` -> (models by name, curves by name,
            wall seconds by name).
        config: ``config(budget, seed)`` -> the plain data that determines the models.
    """

    name: str
    chapters: str
    train: Callable
    config: Callable


# ------------------------------------------------------------------ the three sets


def _maze_config(budget: Budget, seed: int) -> dict:
    from dbc_book.experiments.maze import MAZE_DATA_SEED
    from dbc_book.registry import MAZE

    return {"set": "maze", "budget": budget.to_dict(), "seed": seed,
            "data_seed": MAZE_DATA_SEED, "dm": [MAZE.dm.width, MAZE.dm.depth],
            "policy": [MAZE.policy.width, MAZE.policy.depth], "lam": MAZE.lam,
            # the exercises' variants (chapters 1, 3 and 7)
            "few_demos": max(2, budget.demo_episodes // 5), "large_lams": [100.0, 1000.0],
            "version": 1}


def _train_maze(budget: Budget, seed: int, progress: bool):
    """Chapters 1-3 (and chapter 7's exercise): the MAZE DDPM, BC and DBC (λ = 5) on our
    expert's 100 demonstrations, as the chapters train them; DBC with the unnormalized
    guide (chapter 3, exercise 1), BC on 20 demonstrations (chapter 1, exercise 1), DBC
    with λ = 100 and 1000 (chapter 7, exercise 1)."""
    from dbc_lite import experts, guides
    from dbc_lite.core import policy
    from dbc_book.experiments import maze

    c = _maze_config(budget, seed)
    demos = experts.collect("maze", budget.demo_episodes, seed=c["data_seed"],
                            progress=False)
    models, curves, seconds = {}, {}, {}

    def timed(name, fn):
        t0 = time.perf_counter()
        out = fn()
        seconds[name] = round(time.perf_counter() - t0, 1)
        return out

    guide = timed("guide", lambda: maze.maze_guide(demos, budget, seed, progress))
    models["guide"], curves["guide/loss"] = guide, np.asarray(guide.fit_losses)

    def train(name, data=demos, **kw):
        pol, hist = timed(name, lambda: policy.train_policy(
            data, budget.policy_steps, budget.policy_lr, batch_size=budget.batch_size,
            seed=seed, progress=progress, **kw))
        models[name] = pol
        for key in ("bc_loss", "dm_loss"):
            curves[f"{name}/{key}"] = np.asarray(hist[key], dtype=np.float32)

    train("bc", lam=0.0)
    train("dbc", guide=guide, lam=c["lam"])
    raw = guides.DiffusionGuide(6, 2, normalized=False)
    raw.ddpm = guide.ddpm  # the same frozen model; only the loss differs (Section 5.6.2)
    train("dbc_unnormalized", guide=raw, lam=c["lam"])
    for lam in c["large_lams"]:
        train(f"dbc_lam{lam:g}", guide=guide, lam=lam)
    few = experts.collect("maze", c["few_demos"], seed=c["data_seed"], progress=False)
    train("bc_few_demos", data=few, lam=0.0)
    return models, curves, seconds


# The exercises' variants (:func:`_train_three_policies`): the goals' spread of chapter 4's
# narrow BC, and the λ of chapter 5's small-λ DBC. What trains them and what their stored
# configuration records are these names ("smooth_script": version 1 of :func:`smooth_script`).
NARROW_SPREAD = 0.1
SMALL_LAM = 0.5


def _three_policy_config(kind: str):
    def config(budget: Budget, seed: int) -> dict:
        from dbc_book.experiments import generalization, spiral
        from dbc_book.results import config_dict

        cls = (generalization.GeneralizationConfig if kind == "generalization"
               else spiral.SpiralConfig)
        extra = ({"narrow_spread": NARROW_SPREAD} if kind == "generalization"
                 else {"small_lam": SMALL_LAM, "smooth_script": 1})
        return {"set": kind, "config": config_dict(cls.from_budget(budget)),
                "seed": seed, **extra, "version": 1}
    return config


def _train_three_policies(kind: str):
    def train(budget: Budget, seed: int, progress: bool):
        """Chapter 4 (generalization) or 5 (spiral): the DDPM and π_BC, π_DM and DBC of
        :func:`dbc_book.experiments.maze.three_policies` on the chapter's demonstrations
        and seed, and the exercises' variants: π_BC on goals within ±0.1 (chapter 4,
        exercise 1); DBC with λ = 0.5 and the DDPM of the smooth script (chapter 5,
        exercises 3 and 1)."""
        from dbc_book import registry
        from dbc_lite import experts
        from dbc_lite.core import policy
        from dbc_book.experiments import generalization, maze, spiral

        if kind == "generalization":
            config = generalization.GeneralizationConfig.from_budget(budget)
            demos = generalization.generalization_demonstrations(budget)
        else:
            config = spiral.SpiralConfig.from_budget(budget)
            demos = spiral.spiral_demonstrations()
        t0 = time.perf_counter()
        guide, policies, seconds = maze.three_policies(demos, config, seed, progress)
        seconds = {("guide" if k == "dm" else _key(k)): round(v, 1)
                   for k, v in seconds.items()}
        models = {"guide": guide, **{_key(k): p for k, p in policies.items()}}
        curves = {"guide/loss": np.asarray(guide.fit_losses)}
        if kind == "generalization":  # chapter 4 draws its policies, not its DDPM (2 MB)
            del models["guide"]
        t0 = time.perf_counter()
        if kind == "generalization":
            narrow = generalization.generalization_demonstrations(
                budget, goal_spread=NARROW_SPREAD)
            models["bc_narrow"], _ = policy.train_policy(
                narrow, budget.policy_steps, budget.policy_lr, seed=seed,
                progress=progress, width=registry.MAZE.policy.width,
                depth=registry.MAZE.policy.depth)
            seconds["bc_narrow"] = round(time.perf_counter() - t0, 1)
        else:
            models["dbc_lam0.5"], _ = policy.train_policy(
                demos, budget.policy_steps, budget.policy_lr, guide=guide, lam=SMALL_LAM,
                batch_size=budget.batch_size, seed=seed, progress=progress, width=config.policy.width,
                depth=config.policy.depth)
            seconds["dbc_lam0.5"] = round(time.perf_counter() - t0, 1)
            t0 = time.perf_counter()
            smooth = experts.collect_spiral(spiral.spiral_starts("training"),
                                            spiral.SPIRAL_STEPS, script=smooth_script)
            models["smooth_guide"] = maze.maze_guide(smooth, budget, seed, progress)
            seconds["smooth_guide"] = round(time.perf_counter() - t0, 1)
        return models, curves, seconds
    return train


def smooth_script(states: np.ndarray, t: int) -> np.ndarray:
    """Chapter 5, exercise 1: the spiral's four actions joined by straight lines, the
    force moving along the polygon in 40 steps instead of jumping between its corners."""
    from dbc_lite.experts import SPIRAL_ACTIONS

    k, u = (t // 40) % 4, (t % 40) / 40
    a = (1 - u) * SPIRAL_ACTIONS[k] + u * SPIRAL_ACTIONS[(k + 1) % 4]
    return np.tile(a, (len(states), 1))


def _key(method: str) -> str:
    """A method's name in the tables ("BC", "DM only", "DBC") as a file name."""
    return {"BC": "bc", "DM only": "dm_only", "DBC": "dbc"}.get(method, method.lower())


SETS: dict[str, ModelSet] = {
    "maze": ModelSet("maze", "1-3 and 7", _train_maze, _maze_config),
    "generalization": ModelSet("generalization", "4",
                               _train_three_policies("generalization"),
                               _three_policy_config("generalization")),
    "spiral": ModelSet("spiral", "5", _train_three_policies("spiral"),
                       _three_policy_config("spiral")),
}
TASK_OF = {"maze": "maze", "generalization": "open_maze", "spiral": None}


# ------------------------------------------------------------------ the store


def models_dir(directory: Path | None = None) -> Path:
    """``results/models`` (or ``<directory>/models``)."""
    from dbc_book.results import results_dir

    return Path(directory or results_dir()) / "models"


def _paths(name: str, budget_name: str, folder: Path):
    return (folder / f"{name}-{budget_name}.json",
            folder / f"{name}-{budget_name}-curves.npz")


def config_hash(name: str, budget: Budget, seed: int = SEED) -> str:
    from dbc_book.results import config_hash as hash_of

    return hash_of(SETS[name].config(budget, seed))


def _sha256(data: bytes) -> str:
    return hashlib.sha256(data).hexdigest()


def train_and_store(name: str, budget: str | Budget = TEACHING_BUDGET,
                    directory: Path | None = None, seed: int = SEED,
                    progress: bool = True) -> Path:
    """Train set ``name`` and write its checkpoints, curves and provenance (all files
    written together, each through a temporary file); returns the provenance's path."""
    import tempfile

    if name not in SETS:
        raise ValueError(f"unknown teaching-model set {name!r}; known: {sorted(SETS)}")
    budget = get_budget(budget)
    folder = models_dir(directory)
    folder.mkdir(parents=True, exist_ok=True)
    commit = git_commit()
    start = time.perf_counter()
    models, curves, seconds = SETS[name].train(budget, seed, progress)
    files, entries = [], {}
    with tempfile.TemporaryDirectory() as tmp:
        for key, model in models.items():
            path = Path(tmp) / f"{name}-{budget.name}-{key}.pt"
            model.save(path, task=TASK_OF[name])
            data = path.read_bytes()
            files.append((folder / path.name, data))
            entries[key] = {"file": path.name, "sha256": _sha256(data),
                            "kind": "diffusion_guide" if "guide" in key else "policy",
                            "bytes": len(data), "wall_seconds": seconds.get(key)}
    buffer = io.BytesIO()
    np.savez_compressed(buffer, **curves)
    json_path, curves_path = _paths(name, budget.name, folder)
    files.append((curves_path, buffer.getvalue()))
    provenance = {
        "set": name, "chapters": SETS[name].chapters, "budget": budget.name, "seed": seed,
        "config": SETS[name].config(budget, seed), "config_hash": config_hash(name, budget, seed),
        "dbc_lite_version": dbc_lite.__version__, "git_commit": commit,
        "date": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
        "machine": machine(), "wall_seconds": round(time.perf_counter() - start, 1),
        "models": entries,
        "curves": {"file": curves_path.name, "sha256": _sha256(buffer.getvalue())},
    }
    files.append((json_path, (json.dumps(provenance, indent=2, ensure_ascii=False)
                              + "\n").encode()))
    atomic_write_many(files)
    return json_path


def _verify(name: str, budget_name: str, folder: Path) -> dict:
    """The provenance of a stored set, every file checked; raises TeachingModelError."""
    fix = f"python -m dbc_book teaching-models --set {name} --budget {budget_name}"
    json_path, _ = _paths(name, budget_name, folder)
    if not json_path.is_file():
        raise TeachingModelError(f"{json_path} is missing: the chapters' teaching figures "
                                 f"have no trained models to draw; make them: {fix}")
    try:
        meta = json.loads(json_path.read_text())
    except ValueError as e:
        raise TeachingModelError(f"{json_path} does not parse ({e}); regenerate it: {fix}")
    if meta.get("budget") != budget_name:
        raise TeachingModelError(f"{json_path} records budget {meta.get('budget')!r}, not "
                                 f"{budget_name!r}; regenerate it: {fix}")
    ours = config_hash(name, get_budget(budget_name), meta.get("seed", SEED))
    if meta.get("config_hash") != ours:
        raise TeachingModelError(f"{json_path}: made by configuration "
                                 f"{meta.get('config_hash')}, the code's is {ours}; "
                                 f"regenerate it: {fix}")
    listed = [(m["file"], m["sha256"]) for m in meta["models"].values()]
    listed.append((meta["curves"]["file"], meta["curves"]["sha256"]))
    for file, sha in listed:
        path = folder / file
        if not path.is_file():
            raise TeachingModelError(f"{path} is missing; regenerate it: {fix}")
        if _sha256(path.read_bytes()) != sha:
            raise TeachingModelError(f"{path}: its sha256 is not the one {json_path.name} "
                                     f"records (changed since it was stored); regenerate "
                                     f"it: {fix}")
    return meta


def check_models(directory: Path | None = None, budget_name: str = TEACHING_BUDGET
                 ) -> list[str]:
    """Every problem of the stored teaching models (``check-results``): a set that is
    missing, or whose files or configuration hash do not verify; ``[]`` when all do.
    A results folder without a ``models`` folder (a scratch folder of the tests) has
    nothing to check."""
    folder = models_dir(directory)
    if not folder.is_dir():
        return []
    problems = []
    for name in SETS:
        try:
            _verify(name, budget_name, folder)
        except TeachingModelError as e:
            problems.append(str(e))
    return problems


@dataclass(frozen=True)
class Teaching:
    """What a loaded teaching model says about itself (``model.teaching``)."""

    set: str
    model: str
    budget: str
    seed: int
    policy_steps: int
    dm_steps: int
    date: str
    commit: str | None
    wall_seconds: float | None

    def describe(self) -> str:
        return (f"{self.set}/{self.model}, trained at the {self.budget} budget "
                f"({self.policy_steps:,} policy steps, {self.dm_steps:,} diffusion-model "
                f"steps, seed {self.seed})")


def load_set(name: str, directory: Path | None = None,
             budget_name: str = TEACHING_BUDGET) -> dict:
    """The stored models of set ``name`` (by model name), each carrying ``.teaching``, and
    its curves under ``"curves"`` (a dict of arrays).

    Raises:
        TeachingModelError: a missing or changed file, a stale configuration, or a set
            made at another budget than ``book``: a teaching figure never draws a smoke
            model.
    """
    from dbc_lite.guides import DiffusionGuide
    from dbc_lite.core.policy import Policy

    if budget_name != TEACHING_BUDGET:
        raise TeachingModelError(f"teaching figures draw models of the {TEACHING_BUDGET} "
                                 f"budget, not {budget_name!r}")
    if name not in SETS:
        raise TeachingModelError(f"unknown teaching-model set {name!r}; known: {sorted(SETS)}")
    folder = models_dir(directory)
    meta = _verify(name, budget_name, folder)
    budget = meta["config"].get("budget") or meta["config"]["config"]["budget"]
    out = {}
    for key, entry in meta["models"].items():
        cls = DiffusionGuide if entry["kind"] == "diffusion_guide" else Policy
        model = cls.load(folder / entry["file"], task=TASK_OF[name])
        model.teaching = Teaching(name, key, meta["budget"], meta["seed"],
                                  budget["policy_steps"], budget["dm_steps"],
                                  meta["date"][:10], meta.get("git_commit"),
                                  entry.get("wall_seconds"))
        out[key] = model
    with np.load(folder / meta["curves"]["file"]) as z:
        out["curves"] = {k: z[k] for k in z.files}
    out["provenance"] = meta
    return out


__all__ = ["SETS", "TEACHING_BUDGET", "SEED", "EVAL_EPISODES", "TeachingModelError",
           "train_and_store", "load_set", "check_models", "models_dir", "smooth_script"]
