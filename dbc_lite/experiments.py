"""Each experiment of the book as a function of the budget, returning a tidy DataFrame;
stored results with provenance, and their configuration hash (DESIGN "Stored results").

A stored result is valid while its configuration hash equals the hash of the
configuration the current code would run. :func:`load_or_run` reuses a valid stored
result and runs the experiment otherwise, so a notebook executed at the ``book`` budget
shows the stored numbers, and one executed at ``smoke`` runs everything live.
"""

from __future__ import annotations

import datetime as dt
import hashlib
import importlib
import json
import os
import platform
import subprocess
import tempfile
import time
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd
import torch

import dbc_lite
from dbc_lite import paper
from dbc_lite.budget import Budget, get_budget
from dbc_lite.data import Demonstrations, load_official, normalized_pairs
from dbc_lite.evaluate import evaluate
from dbc_lite.experts import collect
from dbc_lite.guides import DiffusionGuide
from dbc_lite.policy import train_policy

COLUMNS = ["experiment", "task", "method", "variant", "seed", "metric", "value"]
RESULTS_ENV = "DBC_LITE_RESULTS"
REPO_ROOT = Path(dbc_lite.__file__).resolve().parent.parent

# Network sizes for MAZE (REFERENCE §3): policy 256 x 3, DDPM width 128.
MAZE_POLICY = {"width": 256, "depth": 3}
MAZE_DM = {"width": 128, "depth": 4, "n_steps": 1000}
MAZE_DATA_SEED = 0


def results_dir() -> Path:
    """``$DBC_LITE_RESULTS`` or the repository's ``results/``."""
    return Path(os.environ.get(RESULTS_ENV, REPO_ROOT / "results"))


def config_hash(config: dict) -> str:
    """First 16 hex digits of the sha256 of the configuration as canonical JSON."""
    return hashlib.sha256(json.dumps(config, sort_keys=True).encode()).hexdigest()[:16]


# --------------------------------------------------------------------------- maze


def maze_config(budget: Budget) -> dict:
    """Everything that determines the numbers of the MAZE experiment."""
    return {
        "experiment": "maze",
        "protocol": 1,
        "budget": budget.to_dict(),
        "runs": [
            {"method": "BC", "lam": 0.0},
            {"method": "DBC", "lam": 5.0},
            {"method": "DBC", "lam": 30.0},
        ],
        "data": {"ours": {"episodes": budget.demo_episodes, "seed": MAZE_DATA_SEED},
                 "authors": "maze.pt"},
        "policy": MAZE_POLICY,
        "dm": MAZE_DM,
    }


def maze_demonstrations(budget: Budget, source: str, progress: bool = False) -> Demonstrations:
    """The MAZE demonstrations: ``"ours"`` (scripted expert) or ``"authors"`` (maze.pt)."""
    if source == "ours":
        return collect("maze", budget.demo_episodes, seed=MAZE_DATA_SEED, progress=progress)
    if source == "authors":
        return load_official("maze")
    raise ValueError(f"unknown data source {source!r}; use 'ours' or 'authors'")


def fit_guide(demos: Demonstrations, budget: Budget, seed: int, progress: bool = False,
              normalized: bool = True) -> DiffusionGuide:
    """Fit the MAZE diffusion model on the demonstrations (book chapter "A diffusion model")."""
    states, actions, _, _ = normalized_pairs(demos)
    guide = DiffusionGuide(states.shape[1], actions.shape[1], MAZE_DM["width"],
                           MAZE_DM["depth"], normalized=normalized)
    guide.fit(states, actions, budget.dm_steps, budget.dm_lr, budget.batch_size, seed, progress)
    return guide


def run_maze(budget: Budget, progress: bool = True) -> tuple[pd.DataFrame, list[dict]]:
    """BC and DBC (λ = 5, 30) on our and the authors' MAZE demonstrations.

    For each data source and seed, one diffusion model is fit and frozen, then BC and
    both DBC policies are trained from the same seed and evaluated on the same episodes.
    """
    config = maze_config(budget)
    rows, runs = [], []
    for source in ("ours", "authors"):
        demos = maze_demonstrations(budget, source, progress)
        for seed in budget.seeds:
            t0 = time.perf_counter()
            guide = fit_guide(demos, budget, seed, progress)
            dm_seconds = time.perf_counter() - t0
            for run in config["runs"]:
                t0 = time.perf_counter()
                policy, _ = train_policy(
                    demos, budget.policy_steps, budget.policy_lr,
                    guide=guide if run["lam"] > 0 else None, lam=run["lam"],
                    batch_size=budget.batch_size, seed=seed, progress=progress,
                    **MAZE_POLICY)
                train_seconds = time.perf_counter() - t0
                result = evaluate(policy.act, "maze", budget.eval_episodes, seed=seed)
                variant = f"{source} data" + (f", λ={run['lam']:g}" if run["lam"] else "")
                metrics = {
                    "success_rate": result.success_rate,
                    "episodes_per_second": result.episodes_per_second,
                    "mean_episode_length": float(result.lengths.mean()),
                    "train_seconds": train_seconds,
                }
                for metric, value in metrics.items():
                    rows.append(["maze", "maze", run["method"], variant, seed, metric, value])
                runs.append({"method": run["method"], "variant": variant, "seed": seed,
                             "dm_seconds": round(dm_seconds, 2),
                             "train_seconds": round(train_seconds, 2),
                             "eval_seconds": round(result.seconds, 2)})
                if progress:
                    print(f"{run['method']:>4} {variant:<22} seed {seed}: "
                          f"success {result.success_rate:5.1f}%  train {train_seconds:6.1f}s  "
                          f"eval {result.seconds:5.2f}s")
    return pd.DataFrame(rows, columns=COLUMNS), runs


# ------------------------------------------------------------------- registry, store

# Experiment name -> (module, configuration function, runner). Modules are imported on
# first use: they build on this module's store and MAZE settings, so this module cannot
# import them at its top.
EXPERIMENTS: dict[str, tuple[str, str, str]] = {
    # chapters "Behavioral cloning on MAZE" to "DBC"
    "maze": ("dbc_lite.experiments", "maze_config", "run_maze"),
    # Section 5.4, Fig. 4: chapters "Generalization" and "Manifold overfitting"
    "generalization": ("dbc_lite.section54", "generalization_config", "run_generalization"),
    "spiral": ("dbc_lite.section54", "spiral_config", "run_spiral"),
    # Table 2, Table 3, Section 5.6.2: chapters "Which generative model?" and "Ablations"
    "generative_models": ("dbc_lite.ablations", "generative_models_config",
                          "run_generative_models"),
    "lambda": ("dbc_lite.ablations", "lambda_config", "run_lambda"),
    "normalization": ("dbc_lite.ablations", "normalization_config", "run_normalization"),
    # Table 1 and inference efficiency: chapter "The benchmark"
    "benchmark": ("dbc_lite.table1", "benchmark_config", "run_benchmark"),
    "inference": ("dbc_lite.table1", "inference_config", "run_inference"),
    # Table 1's baselines at longer training or a wider search: the same chapter
    "dp_steps": ("dbc_lite.budget_checks", "dp_steps_config", "run_dp_steps"),
    "ibc_search": ("dbc_lite.budget_checks", "ibc_search_config", "run_ibc_search"),
}


def get_experiment(name: str) -> tuple[Callable[[Budget], dict], Callable]:
    """The configuration function and the runner of an experiment.

    Raises:
        ValueError: an unknown name, listing the known ones.
    """
    if name not in EXPERIMENTS:
        raise ValueError(f"unknown experiment {name!r}; known: {sorted(EXPERIMENTS)}")
    module, config, runner = EXPERIMENTS[name]
    module = importlib.import_module(module)
    return getattr(module, config), getattr(module, runner)


def stored_paths(name: str, budget_name: str, directory: Path | None = None):
    directory = Path(directory or results_dir())
    return directory / f"{name}-{budget_name}.csv", directory / f"{name}-{budget_name}.json"


def _git_commit() -> str | None:
    """HEAD's commit, with ``+dirty`` when the library differs from it."""
    try:
        def git(*args):
            return subprocess.run(["git", *args], cwd=REPO_ROOT, capture_output=True,
                                  text=True, check=True).stdout.strip()
        dirty = git("status", "--porcelain", "--", "dbc_lite")
        return git("rev-parse", "HEAD") + ("+dirty" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return None


def _machine() -> dict:
    return {"platform": platform.platform(), "processor": platform.processor() or
            platform.machine(), "cpu_count": os.cpu_count(),
            "torch_threads": torch.get_num_threads(), "torch": torch.__version__,
            "gpu": torch.cuda.get_device_name(0) if torch.cuda.is_available() else None}


def _atomic_write(path: Path, text: str) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.NamedTemporaryFile("w", dir=path.parent, delete=False, suffix=".tmp") as f:
        f.write(text)
    os.chmod(f.name, 0o644)  # NamedTemporaryFile creates 0600 files
    os.replace(f.name, path)


def run(name: str, budget: str | Budget | None = None, progress: bool = True
        ) -> tuple[pd.DataFrame, dict]:
    """Run an experiment; returns its results and their provenance."""
    make_config, runner = get_experiment(name)
    budget = get_budget(budget)
    config = make_config(budget)
    commit = _git_commit()  # before the run: the code this process imported
    start = time.perf_counter()
    df, runs = runner(budget, progress=progress)
    provenance = {
        "experiment": name, "budget": budget.name, "seeds": list(budget.seeds),
        "config": config, "config_hash": config_hash(config),
        "dbc_lite_version": dbc_lite.__version__, "git_commit": commit,
        "date": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
        "machine": _machine(), "wall_seconds": round(time.perf_counter() - start, 1),
        "runs": runs,
    }
    return df, provenance


def reproduce(name: str, budget: str | Budget | None = None, directory: Path | None = None,
              progress: bool = True) -> tuple[Path, Path]:
    """Run an experiment and write ``<name>-<budget>.csv`` and ``.json`` (atomically)."""
    get_experiment(name)
    budget = get_budget(budget)
    df, provenance = run(name, budget, progress)
    csv_path, json_path = stored_paths(name, budget.name, directory)
    _atomic_write(csv_path, df.to_csv(index=False))
    _atomic_write(json_path, json.dumps(provenance, indent=2, ensure_ascii=False) + "\n")
    return csv_path, json_path


def load_stored(name: str, budget: str | Budget, directory: Path | None = None
                ) -> tuple[pd.DataFrame, dict] | None:
    """Stored results and provenance, or ``None`` if absent or made by another configuration."""
    make_config, _ = get_experiment(name)
    budget = get_budget(budget)
    csv_path, json_path = stored_paths(name, budget.name, directory)
    if not (csv_path.exists() and json_path.exists()):
        return None
    provenance = json.loads(json_path.read_text())
    if provenance.get("config_hash") != config_hash(make_config(budget)):
        return None
    return pd.read_csv(csv_path), provenance


def load_or_run(name: str, budget: str | Budget | None = None, progress: bool = True
                ) -> tuple[pd.DataFrame, dict]:
    """Valid stored results of this budget if there are any, else a fresh run."""
    stored = load_stored(name, get_budget(budget))
    return stored if stored is not None else run(name, budget, progress)


# ------------------------------------------------------------------------ reporting


def bootstrap_ci(values: np.ndarray, n_boot: int = 10_000, level: float = 0.95,
                 seed: int = 0) -> tuple[float, float]:
    """Percentile bootstrap confidence interval of the mean of ``values``."""
    values = np.asarray(values, dtype=float)
    rng = np.random.default_rng(seed)
    means = rng.choice(values, size=(n_boot, len(values))).mean(1)
    lo, hi = np.quantile(means, [(1 - level) / 2, (1 + level) / 2])
    return float(lo), float(hi)


def format_mean_std(mean: float, std: float, digits: int = 1) -> str:
    """``"mean ± std"``, the form of every table of the book; a missing std (one seed)
    prints as 0."""
    return f"{mean:.{digits}f} ± {np.nan_to_num(std):.{digits}f}"


def mean_std(values: pd.Series, digits: int = 1) -> str:
    """Seed-level values -> ``"mean ± std"`` over seeds."""
    return format_mean_std(values.mean(), values.std(), digits)


def summarize(df: pd.DataFrame, metric: str = "success_rate") -> pd.DataFrame:
    """Mean ± std over seeds per (task, method, variant), with the paper's Table 1 value."""
    sub = df[df.metric == metric]
    out = (sub.groupby(["task", "method", "variant"], sort=False)["value"]
           .agg(mean="mean", std="std", seeds="count").reset_index())
    out["paper"] = [paper.TABLE1.get((m, t), (np.nan,))[0] if metric == "success_rate"
                    else np.nan for m, t in zip(out.method, out.task)]
    return out


def success_ci(df: pd.DataFrame, method: str, variant: str, episodes: int,
               seed: int = 0) -> tuple[float, float]:
    """95% bootstrap interval of the success rate over all evaluation episodes of a
    configuration (seeds pooled), rebuilt from each seed's rate and episode count."""
    rates = df[(df.metric == "success_rate") & (df.method == method) &
               (df.variant == variant)]["value"].to_numpy()
    outcomes = np.concatenate([np.r_[np.ones(round(r * episodes / 100)),
                                     np.zeros(episodes - round(r * episodes / 100))]
                               for r in rates])
    lo, hi = bootstrap_ci(outcomes, seed=seed)
    return 100 * lo, 100 * hi
