"""Speed figures printed side by side in one run (README "Benchmarks").

``python -m dbc_book benchmark evaluation`` trains a small BC policy on MAZE, then
measures on the same episodes: batched evaluation (one policy call per step for all
episodes), the bare physics rate of those episodes with no policy (the loop's limit),
and the plain one-env-at-a-time gymnasium loop for comparison.

``python -m dbc_book benchmark batched-training`` times the stacked training of many
policies (:func:`dbc_lite.stacked_training.train_policies_batched`, chapters "Which generative
model?" and "Ablations") against training them one by one, in the same run.

``python -m dbc_book benchmark jobs --experiment maze --budget smoke --jobs 2`` times one
run of an experiment with one job and with ``--jobs N`` (Ray, :mod:`dbc_book.fanout`),
one after the other, and checks that both wrote the same rows.
"""

from __future__ import annotations

import os
import time

import numpy as np
import torch

from dbc_lite import validate
from dbc_lite.envs import PointMazeBatch, flatten_obs, make_env
from dbc_lite.evaluation import EvalResult, episode_seed, evaluate
from dbc_lite.experts import collect
from dbc_lite.core.policy import train_policy
from dbc_lite.task_settings import MAZE

# the book's MAZE learning rate and batch, which every figure here trains with
LR, BATCH = MAZE.training.policy_lr, MAZE.training.batch_size


def bare_physics_rate(task_id: str, result: EvalResult, seed: int = 0,
                      n_envs: int = 100) -> float:
    """Env steps per second for the same episodes with no policy call (the loop's limit).

    Replays each recorded episode's actions through :class:`PointMazeBatch`.
    """
    if result.trajectories is None:
        raise ValueError("bare_physics_rate needs an EvalResult evaluated with record=True")
    actions = [a for _, a in result.trajectories]
    n = len(actions)
    n_envs = min(n_envs, n)
    batch = PointMazeBatch(task_id, n_envs)
    total_steps = 0
    start = time.perf_counter()
    for first in range(0, n, n_envs):
        group = range(first, min(first + n_envs, n))
        for i, k in enumerate(group):
            batch.reset_slot(i, episode_seed(seed, k))
        longest = max(len(actions[k]) for k in group)
        for t in range(longest):
            slots = np.array([i for i, k in enumerate(group) if t < len(actions[k])])
            batch.step(slots, np.stack([actions[first + i][t] for i in slots]))
            total_steps += len(slots)
    seconds = time.perf_counter() - start
    batch.close()
    return total_steps / seconds


def evaluation_benchmark(n_episodes: int = 200, train_steps: int = 2000) -> dict:
    """Print and return episodes/s of batched and sequential MAZE evaluation.

    Raises:
        InputError: ``n_episodes`` or ``train_steps`` below 1 (before any training).
    """
    validate.integer("n_episodes (--episodes)", n_episodes, 1)
    validate.integer("train_steps", train_steps, 1)
    demos = collect("maze", 50, progress=False)
    policy, _ = train_policy(demos, train_steps, LR, seed=1, progress=False)
    batched = evaluate(policy.act, "maze", n_episodes, seed=1, record=True)
    physics = bare_physics_rate("maze", batched, seed=1)

    env = make_env("maze")
    n_seq = max(1, n_episodes // 4)
    steps, start = 0, time.perf_counter()
    for k in range(n_seq):
        o, _ = env.reset(seed=episode_seed(1, k))
        done = False
        while not done:
            with torch.no_grad():
                a = policy.act(flatten_obs(o)[None])[0]
            o, _, terminated, truncated, _ = env.step(a)
            steps += 1
            done = terminated or truncated
    seq_seconds = time.perf_counter() - start
    env.close()

    figures = {
        "threads": torch.get_num_threads(),
        "episodes": n_episodes,
        "success_rate": batched.success_rate,
        "mean_episode_length": float(batched.lengths.mean()),
        "batched_episodes_per_second": batched.episodes_per_second,
        "batched_steps_per_second": batched.steps_per_second,
        "bare_physics_steps_per_second": physics,
        "sequential_episodes_per_second": n_seq / seq_seconds,
        "sequential_steps_per_second": steps / seq_seconds,
    }
    print(f"MAZE evaluation, {n_episodes} episodes, torch threads {figures['threads']}, "
          f"BC success {figures['success_rate']:.1f}%, mean length "
          f"{figures['mean_episode_length']:.0f} steps")
    print(f"  batched evaluation      {figures['batched_episodes_per_second']:8.1f} episodes/s"
          f"  {figures['batched_steps_per_second']:9.0f} env steps/s")
    print(f"  bare physics, same eps  {'':8s}            "
          f"{figures['bare_physics_steps_per_second']:9.0f} env steps/s "
          f"(evaluation reaches {figures['batched_steps_per_second'] / physics:.0%} of it)")
    print(f"  sequential gym loop     {figures['sequential_episodes_per_second']:8.1f} episodes/s"
          f"  {figures['sequential_steps_per_second']:9.0f} env steps/s "
          f"({n_seq} episodes; batched is "
          f"{figures['batched_episodes_per_second'] / figures['sequential_episodes_per_second']:.1f}x)")
    print("  the paper: DBC 30.79 episodes/s on one RTX 3080 Ti")
    return figures


def batched_training_benchmark(steps: int = 300, n_lambdas: int = 5, n_seeds: int = 3,
                               dm_steps: int = 200) -> dict:
    """Print and return the speed-up of stacked policy training over one-by-one training
    (chapters "Which generative model?" and "Ablations").

    Two grids of the MAZE policy (256 × 3, batch 128), each trained both ways for
    ``steps`` steps on the same machine in this one run: the λ grid of one seed on one
    frozen DDPM (``n_lambdas`` DBC policies), and BC over ``n_seeds`` seeds. The DDPM is
    fit for only ``dm_steps`` steps: its quality does not change the cost of a step.
    """
    from dbc_lite.core.demonstrations import normalized_pairs
    from dbc_lite.guides import DiffusionGuide
    from dbc_lite.stacked_training import Member, train_policies_batched

    demos = collect("maze", 50, progress=False)
    states, actions, _, _ = normalized_pairs(demos)
    guide = DiffusionGuide(states.shape[1], actions.shape[1])
    guide.fit(states, actions, dm_steps, MAZE.training.dm_lr, seed=1, progress=False)
    grids = {
        f"DBC, {n_lambdas} λ values, one seed": (
            [Member(1, float(lam)) for lam in (1, 2, 5, 10, 20, 40, 80)[:n_lambdas]], guide),
        f"BC, {n_seeds} seeds": ([Member(s) for s in range(1, n_seeds + 1)], None),
    }
    figures = {"threads": torch.get_num_threads(), "steps": steps}
    print(f"Policy training, MAZE policy 256x3, batch 128, {steps} steps per policy, "
          f"torch threads {figures['threads']}")
    for label, (members, g) in grids.items():
        start = time.perf_counter()
        for m in members:
            train_policy(demos, steps, LR, guide=g if m.lam > 0 else None, lam=m.lam,
                         bc=m.bc, seed=m.seed, progress=False)
        one_by_one = time.perf_counter() - start
        start = time.perf_counter()
        train_policies_batched(demos, steps, LR, members, g, progress=False)
        batched = time.perf_counter() - start
        figures[label] = {"one_by_one_seconds": one_by_one, "batched_seconds": batched,
                          "speedup": one_by_one / batched}
        print(f"  {label:<28} one by one {one_by_one:6.1f} s   batched {batched:6.1f} s   "
              f"speed-up {one_by_one / batched:4.1f}x")
    return figures


def training_step_benchmark(steps: int = 500, rounds: int = 5) -> dict:
    """Print and return the time of one BC step of the core's :func:`train_policy`, bare and
    as the book runs it (its losses kept by :mod:`dbc_book.loss_traces` through the core's
    step callbacks), against a bare PyTorch loop of the same MLP (256 × 3 with Tanh, batch
    128, fused Adam, the gradient clipped at 0.5, a linear decay): ``rounds`` rounds of ``steps`` steps
    each, interleaved in this one run, the median round of each."""
    import statistics

    from torch import nn

    from dbc_book import loss_traces
    from dbc_lite.core.demonstrations import normalized_pairs

    demos = collect("maze", 50, progress=False)
    states, actions, _, _ = normalized_pairs(demos)

    def bare():
        torch.manual_seed(1)
        w = MAZE.policy.width  # its depth: 3 hidden layers, as the core's
        # the policy's MLP: Tanh hidden layers, as the core's (ReLU would be cheaper)
        net = nn.Sequential(nn.Linear(states.shape[1], w), nn.Tanh(), nn.Linear(w, w),
                            nn.Tanh(), nn.Linear(w, w), nn.Tanh(), nn.Linear(w, actions.shape[1]))
        opt = torch.optim.Adam(net.parameters(), lr=LR, fused=True)
        sched = torch.optim.lr_scheduler.LambdaLR(opt, lambda i: max(0.0, 1 - i / steps))
        g = torch.Generator().manual_seed(1)
        for _ in range(steps):
            idx = torch.randint(0, len(states), (BATCH,), generator=g)
            loss = (net(states[idx]) - actions[idx]).pow(2).mean()
            opt.zero_grad()
            loss.backward()
            nn.utils.clip_grad_norm_(net.parameters(), 0.5)
            opt.step()
            sched.step()
            loss.item()

    def core():
        train_policy(demos, steps, LR, seed=1, progress=False)

    def core_recorded():
        with loss_traces.recording():
            train_policy(demos, steps, LR, seed=1, progress=False)

    loops = {"bare PyTorch loop": bare, "core train_policy": core,
             "core, losses recorded": core_recorded}
    times = {name: [] for name in loops}
    for _ in range(rounds):
        for name, loop in loops.items():
            start = time.perf_counter()
            loop()
            times[name].append((time.perf_counter() - start) / steps * 1e3)
    figures = {"threads": torch.get_num_threads(), "steps": steps, "rounds": rounds}
    bare_ms = statistics.median(times["bare PyTorch loop"])
    print(f"One BC step, MAZE policy 256x3, batch 128, median of {rounds} rounds of {steps} "
          f"steps, torch threads {figures['threads']}")
    for name, ms in times.items():
        median = statistics.median(ms)
        figures[name] = {"ms_per_step": median, "speed_vs_bare": bare_ms / median}
        print(f"  {name:<24} {median:6.3f} ms/step   speed {bare_ms / median:5.1%} of the bare loop")
    return figures


def jobs_benchmark(experiment: str = "maze", budget: str = "smoke", jobs: int = 2) -> dict:
    """Print and return the wall seconds of a run of ``experiment`` at ``budget`` with one
    job and with ``jobs`` Ray tasks (Ray's start included: a user pays it), their ratio,
    whether their rows agree (timing metrics aside), and the machine's load before each,
    which a shared machine makes part of the figure.

    Raises:
        InputError: ray is not installed, or ``jobs`` below 2.
    """
    from dbc_book import results
    from dbc_book.fanout import require_ray

    validate.integer("jobs (--jobs)", jobs, 2)
    require_ray(jobs)
    entry = results.get_experiment(experiment)
    pieces = len(entry.split(entry.config.from_budget(results.get_budget(budget))))
    # The one-job run uses the Ray tasks' thread count: threads change float rounding,
    # and so the rows (fanout's module docstring).
    from dbc_book.fanout import TASK_THREADS

    torch.set_num_threads(TASK_THREADS)
    figures: dict = {"experiment": experiment, "budget": budget, "jobs": jobs,
                     "cpu_count": os.cpu_count(), "torch_threads": torch.get_num_threads()}
    runs = {}
    for label, n in (("one job", 1), (f"{jobs} jobs", jobs)):
        load = os.getloadavg()[0]
        start = time.perf_counter()
        df, _ = results.run(experiment, budget, progress=False, jobs=n)
        runs[label] = df
        figures[label] = {"seconds": time.perf_counter() - start, "load_before": load}
    one, many = runs.values()
    figures["same_rows"] = results.same_rows(one, many)
    figures["ratio"] = figures["one job"]["seconds"] / figures[f"{jobs} jobs"]["seconds"]
    print(f"{experiment} at the {budget} budget, {os.cpu_count()} CPUs, torch threads "
          f"{figures['torch_threads']} (1 per Ray task)")
    for label, how in (("one job", "one after another"), (f"{jobs} jobs", "as Ray tasks")):
        f = figures[label]
        print(f"  {label:<8} {f['seconds']:7.1f} s  ({pieces} pieces {how}; load average "
              f"{f['load_before']:.1f} before)")
    print(f"  one job / {jobs} jobs: {figures['ratio']:.2f}x; the same rows (timing metrics "
          f"aside): {'yes' if figures['same_rows'] else 'NO'}")
    return figures
