"""The GPU check of the device setting, for a machine where torch sees CUDA (no GPU was
available where the library was written, so the tests run the same code on the CPU).

    OMP_NUM_THREADS=1 .venv/bin/python tools/gpu_check.py [--steps 2000]

1. The maze experiment's smoke run on CUDA: every number finite, the provenance's device
   a CUDA one, and the run's rows beside the CPU's (they differ: a GPU draws its own noise).
2. A slice of the ``paper`` budget's MAZE at the authors' sizes (DDPM width 128, policy
   256 x 3, batch 128, DBC's λ = 30, the authors' maze.pt): ``--steps`` DDPM steps and as
   many DBC policy steps, on CUDA and on the CPU, steps per second side by side. The full
   ``paper`` MAZE run is 1,160,000 DDPM steps and 288,000 policy steps per seed.

It prints one JSON object (and writes it with ``--out FILE``).
"""

from __future__ import annotations

import argparse
import json
import math
import time

import torch

from dbc_book import results

from dbc_lite import device
from dbc_lite.task_settings import AUTHORS_TASKS
from dbc_lite.data import load_official
from dbc_lite.core.demonstrations import normalized_pairs
from dbc_lite.guides import DiffusionGuide
from dbc_lite.core.policy import train_policy


def paper_maze_slice(on: str, steps: int) -> dict:
    """Steps per second of the paper budget's MAZE DDPM and DBC policy on ``on``."""
    maze = AUTHORS_TASKS["maze"]
    demos = load_official("maze")
    with device.using(on):
        states, actions, _, _ = normalized_pairs(demos)
        guide = DiffusionGuide(states.shape[1], actions.shape[1], width=maze.dm_width)
        start = time.perf_counter()
        guide.fit(states, actions, steps, maze.dm_lr, maze.batch_size, seed=1, progress=False)
        dm_seconds = time.perf_counter() - start
        start = time.perf_counter()
        train_policy(demos, steps, maze.lr, guide=guide, lam=maze.lam,
                     batch_size=maze.batch_size, width=maze.policy.width,
                     depth=maze.policy.depth, seed=1, progress=False)
        policy_seconds = time.perf_counter() - start
    return {"dm_steps_per_second": steps / dm_seconds,
            "policy_steps_per_second": steps / policy_seconds}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=2000)
    parser.add_argument("--out", default=None)
    args = parser.parse_args()
    on = device.resolve("cuda")  # a clear error where there is no GPU
    gpu, provenance = results.run("maze", "smoke", progress=False, device="cuda")
    cpu, _ = results.run("maze", "smoke", progress=False, device="cpu")
    assert all(math.isfinite(v) for v in gpu.value), "a non-finite number on the GPU"
    assert provenance["machine"]["device"].startswith("cuda"), provenance["machine"]
    report = {"device": device.describe(on), "torch": torch.__version__,
              "smoke_maze_success_rate": {
                  "cuda": gpu[gpu.metric == "success_rate"].value.tolist(),
                  "cpu": cpu[cpu.metric == "success_rate"].value.tolist()},
              "smoke_maze_wall_seconds_cuda": provenance["wall_seconds"],
              "paper_maze_slice_steps": args.steps,
              "cuda": paper_maze_slice("cuda", args.steps),
              "cpu": paper_maze_slice("cpu", args.steps)}
    text = json.dumps(report, indent=2)
    print(text)
    if args.out:
        with open(args.out, "w") as f:
            f.write(text + "\n")


if __name__ == "__main__":
    main()
