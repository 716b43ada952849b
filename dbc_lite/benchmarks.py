"""Speed figures printed side by side in one run (README "Benchmarks").

``python -m dbc_lite benchmark evaluation`` trains a small BC policy on MAZE, then
measures on the same episodes: batched evaluation (one policy call per step for all
episodes), the bare physics rate of those episodes with no policy (the loop's limit),
and the plain one-env-at-a-time gymnasium loop for comparison.
"""

from __future__ import annotations

import time

import numpy as np
import torch

from dbc_lite.envs import flatten_obs, make_env
from dbc_lite.evaluate import bare_physics_rate, episode_seed, evaluate
from dbc_lite.experts import collect
from dbc_lite.policy import train_policy


def evaluation_benchmark(n_episodes: int = 200, train_steps: int = 2000) -> dict:
    """Print and return episodes/s of batched and sequential MAZE evaluation."""
    demos = collect("maze", 50, progress=False)
    policy, _ = train_policy(demos, train_steps, 1e-3, seed=1, progress=False)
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
