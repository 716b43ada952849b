"""Table 1 and the inference-efficiency comparison (paper Sections 5.2-5.3; book chapter
"The benchmark").

Two experiments of :data:`dbc_lite.experiments.EXPERIMENTS` live here:

* ``benchmark``: BC, Implicit BC, Diffusion Policy and DBC on MAZE, FETCHPICK, FETCHPUSH
  and WALKER (HANDROTATE is defined in :mod:`dbc_lite.envs`, but has no expert). Each
  (task, method) pair can be run alone (:func:`reproduce_benchmark`, or
  ``python -m dbc_lite reproduce benchmark --task walker --method dbc``); its rows then
  replace that pair's rows in ``results/benchmark-<budget>.csv``, so that a long run can
  be done piece by piece.
* ``inference``: evaluation episodes per second on MAZE of the four methods, measured in
  one run on one machine, with the ratios DBC/IBC and DBC/DP beside the paper's 3.1 and
  22.3 (Section 5.3).

Sizes per budget are in :data:`SIZES` (steps, demonstrations, evaluation episodes, seeds)
and network sizes per task in :data:`TASK_SETTINGS` (the authors' policy sizes and λ,
REFERENCE §3).
"""

from __future__ import annotations

import contextlib
import datetime as dt
import json
import platform
import time
from pathlib import Path

try:
    import fcntl
except ImportError:  # Windows: cells run one at a time there
    fcntl = None

import numpy as np
import pandas as pd
import torch

import dbc_lite
from dbc_lite import experiments, paper
from dbc_lite.baselines import train_diffusion_policy, train_ibc
from dbc_lite.budget import Budget, get_budget
from dbc_lite.data import Demonstrations, load_official, normalized_pairs
from dbc_lite.envs import get_task
from dbc_lite.evaluate import evaluate, evaluate_task
from dbc_lite.experiments import COLUMNS, format_mean_std, mean_std
from dbc_lite.experts import collect_fetch
from dbc_lite.guides import DiffusionGuide
from dbc_lite.policy import train_policy

TABLE1_TASKS: tuple[str, ...] = ("maze", "fetch_pick", "fetch_push", "walker")
METHODS: tuple[str, ...] = ("BC", "Implicit BC", "Diffusion Policy", "DBC")
METHOD_ALIASES = {"bc": "BC", "ibc": "Implicit BC", "implicit_bc": "Implicit BC",
                  "dp": "Diffusion Policy", "diffusion_policy": "Diffusion Policy",
                  "dbc": "DBC"}
FETCH_DATA_SEED = 0

# Per task: data source, the authors' policy size and λ (REFERENCE §3; FETCHPUSH takes
# FETCHPICK's), the DDPM width of the DBC guide, the counter-examples of Implicit BC.
TASK_SETTINGS: dict[str, dict] = {
    "maze": {"data": "authors' maze.pt", "policy": {"width": 256, "depth": 3},
             "dm_width": 128, "lam": 5.0, "n_counter": 64},
    "fetch_pick": {"data": "scripted expert", "policy": {"width": 750, "depth": 2},
                   "dm_width": 1024, "lam": 0.5, "n_counter": 256},
    "fetch_push": {"data": "scripted expert", "policy": {"width": 750, "depth": 2},
                   "dm_width": 1024, "lam": 0.5, "n_counter": 256},
    "walker": {"data": "authors' walker.pt", "policy": {"width": 1024, "depth": 2},
               "dm_width": 1024, "lam": 0.2, "n_counter": 256},
}

# Per budget: how long everything trains, how much data, how many evaluation episodes.
# ``dm_width_cap`` caps the guide's width on a CPU (the authors' 1024 is for a GPU);
# ``baseline`` is Diffusion Policy's network; ``ibc`` is Implicit BC's energy network,
# smaller on a CPU because every training step scores 1 + K candidates per pair (K = 256
# outside MAZE) and every action scores 4 x ``ibc_samples`` (1,000 in a PyTorch port of
# the original; 16,384 in the original).
SIZES: dict[str, dict] = {
    "smoke": {"seeds": [1], "steps": 100, "dm_steps": 100, "lr": 1e-3,
              "fetch_transitions": 200, "eval_episodes": {"default": 4, "walker": 2},
              "dm_width_cap": 128, "baseline": {"width": 128, "depth": 2},
              "ibc": {"width": 64, "depth": 2}, "ibc_samples": 64},
    "book": {"seeds": [1, 2, 3], "steps": 10_000, "dm_steps": 10_000, "lr": 1e-3,
             "fetch_transitions": 10_000, "eval_episodes": {"default": 100, "walker": 20},
             "dm_width_cap": 256, "baseline": {"width": 256, "depth": 3},
             "ibc": {"width": 128, "depth": 2}, "ibc_samples": 512},
    "paper": {"seeds": [1, 2, 3], "steps": 100_000, "dm_steps": 200_000, "lr": 1e-4,
              "fetch_transitions": 10_000, "eval_episodes": {"default": 100},
              "dm_width_cap": 2048, "baseline": {"width": 512, "depth": 3},
              "ibc": {"width": 512, "depth": 3}, "ibc_samples": 1000},
}


# What the chapter's notebook runs live at each budget when results/ does not hold it
# (the whole table is a long run): at smoke, the four methods on FETCHPUSH, the task with
# the shortest episodes; at book, FETCHPUSH without Implicit BC, whose 3 x 10,000 InfoNCE
# steps over 257 candidates per pair alone took 39 minutes on one core.
LIVE_SELECTION: dict[str, dict] = {
    "smoke": {"tasks": ["fetch_push"], "methods": list(METHODS)},
    "book": {"tasks": ["fetch_push"], "methods": ["BC", "Diffusion Policy", "DBC"]},
    "paper": {"tasks": list(TABLE1_TASKS), "methods": list(METHODS)},
}


def sizes(budget: Budget) -> dict:
    """The benchmark's sizes for this budget (:data:`SIZES`)."""
    return SIZES[budget.name]


def eval_episodes(budget: Budget, task_id: str) -> int:
    episodes = sizes(budget)["eval_episodes"]
    return episodes.get(task_id, episodes["default"])


def resolve_selection(tasks: list[str] | None, methods: list[str] | None
                      ) -> tuple[list[str], list[str]]:
    """Check a ``--task``/``--method`` restriction; ``None`` means all of Table 1.

    Methods may be given by name (``"Implicit BC"``) or alias (``ibc``, ``dp``...).

    Raises:
        ValueError: an unknown task or method, naming the known ones.
    """
    tasks = list(tasks or TABLE1_TASKS)
    for t in tasks:
        if t not in TABLE1_TASKS:
            hint = (" (HANDROTATE has no expert here: see chapter 'The benchmark')"
                    if t == "hand_rotate" else "")
            raise ValueError(f"unknown benchmark task {t!r}{hint}; choose from "
                             f"{list(TABLE1_TASKS)}")
    resolved = []
    for m in methods or METHODS:
        name = m if m in METHODS else METHOD_ALIASES.get(m.lower())
        if name is None:
            raise ValueError(f"unknown method {m!r}; choose from {list(METHODS)} or "
                             f"{sorted(METHOD_ALIASES)}")
        resolved.append(name)
    return tasks, list(dict.fromkeys(resolved))


# ------------------------------------------------------------------------- data


def benchmark_demonstrations(task_id: str, budget: Budget, progress: bool = False
                             ) -> Demonstrations:
    """The demonstrations of a Table 1 task: the authors' maze.pt and walker.pt, and our
    scripted Fetch experts (``fetch_transitions`` pairs of whole episodes)."""
    if task_id in ("maze", "walker"):
        return load_official(task_id)
    if task_id in ("fetch_pick", "fetch_push"):
        return collect_fetch(task_id, sizes(budget)["fetch_transitions"],
                             seed=FETCH_DATA_SEED, progress=progress)
    raise ValueError(f"no demonstrations for {task_id!r}; Table 1 tasks: {list(TABLE1_TASKS)}")


# --------------------------------------------------------------------- one method


def train_method(method: str, task_id: str, demos: Demonstrations, budget: Budget,
                 seed: int, progress: bool = False):
    """Train one Table 1 method on a task's demonstrations; returns the trained model.

    BC and DBC share the task's policy size (DBC adds λ · L_DM from a DDPM of the joint
    fitted first); Diffusion Policy uses ``SIZES[budget]["baseline"]`` and Implicit BC
    ``SIZES[budget]["ibc"]``.
    """
    size, setting = sizes(budget), TASK_SETTINGS[task_id]
    steps, lr = size["steps"], size["lr"]
    common = {"batch_size": budget.batch_size, "seed": seed, "progress": progress}
    if method == "BC":
        return train_policy(demos, steps, lr, **setting["policy"], **common)[0]
    if method == "DBC":
        states, actions, _, _ = normalized_pairs(demos)
        guide = DiffusionGuide(states.shape[1], actions.shape[1],
                               min(setting["dm_width"], size["dm_width_cap"]), depth=4)
        guide.fit(states, actions, size["dm_steps"], lr, budget.batch_size, seed, progress)
        return train_policy(demos, steps, lr, guide=guide, lam=setting["lam"],
                            **setting["policy"], **common)[0]
    if method == "Implicit BC":
        return train_ibc(demos, steps, lr, n_counter=setting["n_counter"],
                         n_samples=size["ibc_samples"], **size["ibc"], **common)[0]
    if method == "Diffusion Policy":
        return train_diffusion_policy(demos, steps, lr, **size["baseline"], **common)[0]
    raise ValueError(f"unknown method {method!r}; choose from {list(METHODS)}")


def evaluate_method(model, task_id: str, n_episodes: int, seed: int) -> dict[str, float]:
    """Evaluate a trained model: the task's metric, episodes per second, mean length."""
    task = get_task(task_id)
    if task.maze_map is not None:
        result = evaluate(model.act, task_id, n_episodes, seed=seed)
        value = result.success_rate
    else:
        result = evaluate_task(model.act, task_id, n_episodes, seed=seed)
        value = result.value
    return {task.metric: value, "episodes_per_second": result.episodes_per_second,
            "mean_episode_length": float(result.lengths.mean()),
            "eval_seconds": result.seconds}


# ------------------------------------------------------------------ the benchmark


def benchmark_config(budget: Budget) -> dict:
    """Everything that determines the numbers of Table 1 (its hash validates results)."""
    return {"experiment": "benchmark", "protocol": 1, "budget": budget.to_dict(),
            "tasks": list(TABLE1_TASKS), "methods": list(METHODS),
            "task_settings": TASK_SETTINGS, "sizes": sizes(budget),
            "fetch_data_seed": FETCH_DATA_SEED}


def run_benchmark(budget: Budget, progress: bool = True, tasks: list[str] | None = None,
                  methods: list[str] | None = None) -> tuple[pd.DataFrame, list[dict]]:
    """Table 1: every selected method on every selected task, for each seed.

    Returns:
        Rows ``experiment, task, method, variant, seed, metric, value`` (variant: the
        data source) and the wall seconds of each run.
    """

    tasks, methods = resolve_selection(tasks, methods)
    rows, runs = [], []
    for task_id in tasks:
        demos = benchmark_demonstrations(task_id, budget, progress)
        variant = TASK_SETTINGS[task_id]["data"]
        for method in methods:
            for seed in sizes(budget)["seeds"]:
                t0 = time.perf_counter()
                model = train_method(method, task_id, demos, budget, seed, progress)
                train_seconds = time.perf_counter() - t0
                metrics = evaluate_method(model, task_id, eval_episodes(budget, task_id), seed)
                metrics["train_seconds"] = train_seconds
                rows += [["benchmark", task_id, method, variant, seed, m, v]
                         for m, v in metrics.items() if m != "eval_seconds"]
                runs.append({"task": task_id, "method": method, "seed": seed,
                             "train_seconds": round(train_seconds, 2),
                             "eval_seconds": round(metrics["eval_seconds"], 2)})
                if progress:
                    metric = get_task(task_id).metric
                    print(f"{task_id:>10} {method:>16} seed {seed}: {metric} "
                          f"{metrics[metric]:8.2f}  train {train_seconds:6.1f}s  "
                          f"eval {metrics['eval_seconds']:5.1f}s")
    return pd.DataFrame(rows, columns=COLUMNS), runs


def reproduce_benchmark(budget: str | Budget | None = None, tasks: list[str] | None = None,
                        methods: list[str] | None = None, directory: Path | None = None,
                        progress: bool = True) -> tuple[Path, Path]:
    """Run (part of) Table 1 and merge it into ``benchmark-<budget>.csv`` and ``.json``.

    The selected (task, method) pairs replace their rows in the stored results when those
    were made by the same configuration; otherwise the stored files are started afresh.
    The provenance lists the pairs present (``completed``) and every run's wall time.
    """

    budget = get_budget(budget)
    tasks, methods = resolve_selection(tasks, methods)  # fail before any work
    config = benchmark_config(budget)
    commit = experiments._git_commit()  # before the run: the code this process imported
    start = time.perf_counter()
    df, runs = run_benchmark(budget, progress, tasks, methods)
    runs = [{**r, "git_commit": commit} for r in runs]  # merged cells may differ in code
    wall = round(time.perf_counter() - start, 1)
    # Two cells run at once (two terminals) must not overwrite each other's rows: the
    # read-merge-write below holds a lock on a file beside the results.
    with _merge_lock(directory):
        stored = experiments.load_stored("benchmark", budget, directory)
        done = {(t, m) for t in tasks for m in methods}
        if stored is not None:
            old_df, old_meta = stored
            keep = [(t, m) not in done for t, m in zip(old_df.task, old_df.method)]
            df = pd.concat([old_df[keep], df], ignore_index=True)
            runs = [r for r in old_meta.get("runs", [])
                    if (r["task"], r["method"]) not in done] + runs
            done |= {tuple(p) for p in old_meta.get("completed", [])}
            wall += old_meta.get("wall_seconds", 0.0)
        provenance = {
            "experiment": "benchmark", "budget": budget.name, "seeds": sizes(budget)["seeds"],
            "config": config, "config_hash": experiments.config_hash(config),
            "completed": sorted([list(p) for p in done]),
            "dbc_lite_version": dbc_lite.__version__, "git_commit": commit,
            "date": dt.datetime.now(dt.timezone.utc).isoformat(timespec="seconds"),
            "machine": {**experiments._machine(), "name": machine_name()},
            "wall_seconds": wall, "runs": runs,
        }
        csv_path, json_path = experiments.stored_paths("benchmark", budget.name, directory)
        experiments._atomic_write(csv_path, df.to_csv(index=False))
        experiments._atomic_write(json_path, json.dumps(provenance, indent=2,
                                                        ensure_ascii=False) + "\n")
    return csv_path, json_path


@contextlib.contextmanager
def _merge_lock(directory: Path | None):
    """An exclusive lock on ``<results>/.benchmark.lock`` (where ``fcntl`` exists)."""
    path = Path(directory or experiments.results_dir()) / ".benchmark.lock"
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "w") as f:
        if fcntl is not None:
            fcntl.flock(f, fcntl.LOCK_EX)  # released when the file closes
        yield


def load_or_run_selection(budget: str | Budget | None = None, progress: bool = False
                          ) -> tuple[pd.DataFrame, str]:
    """The rows of :data:`LIVE_SELECTION` for this budget: from the stored benchmark when
    it holds all of them, else from a fresh run. Returns the rows and where they came from.
    """

    budget = get_budget(budget)
    tasks, methods = resolve_selection(**LIVE_SELECTION[budget.name])
    stored = experiments.load_stored("benchmark", budget)
    if stored is not None:
        df, meta = stored
        completed = {tuple(p) for p in meta.get("completed", [])}
        if all((t, m) in completed for t in tasks for m in methods):
            rows = df[df.task.isin(tasks) & df.method.isin(methods)].reset_index(drop=True)
            return rows, f"read from results/benchmark-{budget.name}.csv"
    df, _ = run_benchmark(budget, progress, tasks, methods)
    return df, "run now"


def table1(df: pd.DataFrame, digits: int = 1) -> pd.DataFrame:
    """``mean ± std`` over seeds per method (rows) and task (columns), ours beside the
    paper's Table 1 (REFERENCE §2). Tasks or methods not in ``df`` are left out."""
    cells = {}
    for (task_id, method), sub in df.groupby(["task", "method"], sort=False):
        values = sub[sub.metric == get_task(task_id).metric]["value"]
        d = 0 if task_id == "walker" else digits
        cells[(method, (task_id, "ours"))] = mean_std(values, d)
        cells[(method, (task_id, "paper"))] = format_mean_std(*paper.TABLE1[(method, task_id)], d)
    table = pd.Series(cells).unstack()
    tasks = [t for t in TABLE1_TASKS if t in set(df.task)]
    table = table.reindex(index=[m for m in METHODS if m in set(df.method)],
                          columns=pd.MultiIndex.from_product([tasks, ["ours", "paper"]]))
    return table


def table1_claims(df: pd.DataFrame) -> pd.DataFrame:
    """The paper's Table 1 orderings that involve DBC, each checked on our means.

    One row per task in ``df`` and per other method: "DBC > X" (or "<", as the paper has
    it), the paper's means, ours with their standard deviations over seeds, whether our
    means go the paper's way (``yes``, ``no``, ``tie``), and whether our two means are
    further apart than the larger of the two standard deviations (``clear``); a difference
    that is not clear is no evidence either way.
    """
    rows = []
    for task_id in [t for t in TABLE1_TASKS if t in set(df.task)]:
        values = df[(df.task == task_id) & (df.metric == get_task(task_id).metric)]
        stats = values.groupby("method")["value"].agg(["mean", "std"]).fillna(0.0)
        if "DBC" not in stats.index:
            continue
        d = 0 if task_id == "walker" else 1
        for other in [m for m in METHODS if m != "DBC" and m in stats.index]:
            pa, pb = paper.TABLE1[("DBC", task_id)][0], paper.TABLE1[(other, task_id)][0]
            (oa, sa), (ob, sb) = stats.loc["DBC"], stats.loc[other]
            sign = ">" if pa > pb else "<"
            rows.append({
                "task": task_id, "the paper's ordering": f"DBC {sign} {other}",
                "paper": f"{pa:.{d}f} vs {pb:.{d}f}",
                "ours": f"{format_mean_std(oa, sa, d)} vs {format_mean_std(ob, sb, d)}",
                "reproduced": "tie" if oa == ob else "yes" if (oa > ob) == (pa > pb) else "no",
                "clear": bool(abs(oa - ob) > max(sa, sb)),
            })
    return pd.DataFrame(rows, columns=["task", "the paper's ordering", "paper", "ours",
                                       "reproduced", "clear"])


# --------------------------------------------------------------- inference speed


def machine_name() -> str:
    """The CPU model (from /proc/cpuinfo where there is one) and GPU, in words."""
    cpu = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    gpu = torch.cuda.get_device_name(0) if torch.cuda.is_available() else "no GPU"
    return f"{cpu}, {torch.get_num_threads()} torch threads, {gpu}"


def inference_config(budget: Budget) -> dict:
    """Everything that determines the numbers of the inference-efficiency comparison."""
    return {"experiment": "inference", "protocol": 1, "budget": budget.to_dict(),
            "task": "maze", "methods": list(METHODS), "sizes": sizes(budget),
            "task_settings": TASK_SETTINGS["maze"]}


def run_inference(budget: Budget, progress: bool = True) -> tuple[pd.DataFrame, list[dict]]:
    """Evaluation episodes per second on MAZE of BC, DBC, Implicit BC and Diffusion Policy
    (Section 5.3), all in one run on this machine, on the same episodes.

    Each method is trained once (seed 1) at the budget's benchmark sizes and evaluated on
    ``eval_episodes`` MAZE episodes stepped together, twice (the faster pass is timed).
    Episodes end on success, so a better
    policy also finishes sooner: ``steps_per_second`` is reported beside
    ``episodes_per_second``. The ratios DBC / Implicit BC and DBC / Diffusion Policy are
    rows of their own (method ``"DBC / Implicit BC"``, metric ``episodes_per_second_ratio``).
    """

    demos = benchmark_demonstrations("maze", budget, progress)
    n_episodes, seed = eval_episodes(budget, "maze"), sizes(budget)["seeds"][0]
    rows, runs, speed = [], [], {}
    for method in METHODS:
        t0 = time.perf_counter()
        model = train_method(method, "maze", demos, budget, seed, progress)
        train_seconds = time.perf_counter() - t0
        # The same episodes twice; the faster pass counts (the first also pays for
        # building the environments, and a shared machine adds noise).
        result, again = (evaluate(model.act, "maze", n_episodes, seed=seed) for _ in range(2))
        seconds = min(result.seconds, again.seconds)
        speed[method] = n_episodes / seconds
        metrics = {"episodes_per_second": speed[method],
                   "steps_per_second": float(result.lengths.sum()) / seconds,
                   "success_rate": result.success_rate,
                   "mean_episode_length": float(result.lengths.mean())}
        rows += [["inference", "maze", method, "", seed, m, v] for m, v in metrics.items()]
        runs.append({"method": method, "seed": seed, "train_seconds": round(train_seconds, 2),
                     "eval_seconds": round(seconds, 2), "machine": machine_name()})
        if progress:
            print(f"{method:>16}: {metrics['episodes_per_second']:8.2f} episodes/s "
                  f"{metrics['steps_per_second']:9.0f} steps/s  success "
                  f"{result.success_rate:5.1f}%")
    for other in ("Implicit BC", "Diffusion Policy"):
        rows.append(["inference", "maze", f"DBC / {other}", "", seed,
                     "episodes_per_second_ratio", speed["DBC"] / speed[other]])
    return pd.DataFrame(rows, columns=COLUMNS), runs


def inference_table(df: pd.DataFrame) -> pd.DataFrame:
    """Episodes per second (ours, and the paper's on one RTX 3080 Ti), the ratios
    DBC / Implicit BC and DBC / Diffusion Policy (the paper: 3.1 and 22.3), and our env
    steps per second (the cost per step, whatever the episodes' lengths)."""
    ours = df[df.metric.isin(["episodes_per_second", "episodes_per_second_ratio"])]
    ours = ours.groupby("method", sort=False)["value"].mean()
    steps = df[df.metric == "steps_per_second"].groupby("method")["value"].mean()
    theirs = dict(paper.INFERENCE_EPISODES_PER_SECOND)
    for other in ("Implicit BC", "Diffusion Policy"):
        theirs[f"DBC / {other}"] = theirs["DBC"] / theirs[other]
    return pd.DataFrame({"episodes/s (ours)": ours.round(2),
                         "episodes/s (paper, RTX 3080 Ti)": [
                             round(theirs[m], 2) if m in theirs else np.nan for m in ours.index],
                         "steps/s (ours)": [round(float(steps[m])) if m in steps else np.nan
                                            for m in ours.index]})
