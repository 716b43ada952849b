"""Saved models load back acting exactly as they did, refuse to load as another kind or
task, and are written atomically; a run keeps its models only when asked.
"""

from __future__ import annotations

import errno
import os
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from dbc_lite import files
from dbc_lite.baselines import DiffusionPolicy, ImplicitBC, train_diffusion_policy, train_ibc
from dbc_lite.checkpoint import CheckpointError
from dbc_lite.core.demonstrations import Demonstrations, normalized_pairs
from dbc_book.experiments.base import Recorder, saving_models
from dbc_lite.guides import DiffusionGuide
from dbc_lite.core.policy import Policy, train_policy
from dbc_lite.validate import InputError

sys.path.insert(0, str(Path(__file__).parent))
from expect import TINY, fails, snapshot  # noqa: E402


# ------------------------------------------------------------------- checkpoints


def test_policy_checkpoint_round_trip(demos, tmp_path):
    policy, _ = train_policy(demos, 5, 1e-3, seed=3, **TINY)
    path = policy.save(tmp_path / "bc.pt", task="maze")
    state = torch.random.get_rng_state()
    loaded = Policy.load(path, task="maze")
    assert torch.equal(state, torch.random.get_rng_state())  # loading drew no numbers
    np.testing.assert_array_equal(loaded.act(demos.obs), policy.act(demos.obs))
    manifest = torch.load(path, weights_only=True)["manifest"]
    assert manifest["kind"] == "policy" and manifest["task"] == "maze"
    assert (manifest["obs_dim"], manifest["action_dim"]) == (6, 2)
    assert manifest["dbc_lite_version"]


def test_checkpoint_of_another_kind_or_task(demos, tmp_path):
    policy, _ = train_policy(demos, 2, 1e-3, **TINY)
    path = policy.save(tmp_path / "bc.pt", task="maze")
    with fails(CheckpointError, "kind 'policy'", "'implicit_bc'", "Policy.load"):
        ImplicitBC.load(path)
    with fails(CheckpointError, "task 'maze'", "'open_maze'"):
        Policy.load(path, task="open_maze")
    with fails(CheckpointError, "fetch_push", "6 observations", "28"):
        policy.save(tmp_path / "x.pt", task="fetch_push")
    (tmp_path / "junk.pt").write_bytes(b"junk")
    with fails(CheckpointError, "junk.pt", "not a dbc_lite checkpoint"):
        Policy.load(tmp_path / "junk.pt")
    torch.save({"weights": torch.zeros(2)}, tmp_path / "plain.pt")
    with fails(CheckpointError, "plain.pt", "no manifest"):
        Policy.load(tmp_path / "plain.pt")
    with fails(CheckpointError, "nothing.pt", "does not exist"):
        Policy.load(tmp_path / "nothing.pt")


def test_checkpoint_write_is_atomic(demos, tmp_path, monkeypatch):
    policy, _ = train_policy(demos, 2, 1e-3, **TINY)
    path = policy.save(tmp_path / "bc.pt")
    before = snapshot(tmp_path)
    real = files.staged

    def full(f):
        f.write(b"part")
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    monkeypatch.setattr(files, "staged", lambda p, write: real(p, full))
    with pytest.raises(OSError, match="No space left"):
        policy.save(path)
    assert snapshot(tmp_path) == before


def test_guide_checkpoint_round_trip_and_normalizers(demos, guide, tmp_path):
    path = guide.save(tmp_path / "dm.pt", task="maze")
    loaded = DiffusionGuide.load(path, task="maze")
    s, a, _, _ = normalized_pairs(demos)
    g1, g2 = (torch.Generator().manual_seed(0) for _ in range(2))
    assert torch.equal(guide.loss(s[:32], a[:32] + 0.1, a[:32], g1),
                       loaded.loss(s[:32], a[:32] + 0.1, a[:32], g2))
    other = Demonstrations(demos.obs + 1.0, demos.actions, demos.episode_ends)
    with fails(InputError, "guide", "obs normalizer"):
        train_policy(other, 2, 1e-3, guide=loaded, lam=1.0, **TINY)
    with fails(InputError, "DiffusionGuide.save", "normalizers"):
        _unnormalized(guide).save(tmp_path / "x.pt")
    with fails(InputError, "not fitted"):
        DiffusionGuide(6, 2).save(tmp_path / "y.pt")


def _unnormalized(guide: DiffusionGuide) -> DiffusionGuide:
    g = DiffusionGuide(6, 2, width=16, depth=1)
    g.ddpm = guide.ddpm
    return g


@pytest.mark.parametrize("train, cls", [
    (lambda d: train_ibc(d, 3, 1e-3, n_counter=4, n_samples=16, width=16, depth=1,
                         seed=2, progress=False)[0], ImplicitBC),
    (lambda d: train_diffusion_policy(d, 3, 1e-3, width=16, depth=1, n_steps=5, seed=2,
                                      progress=False)[0], DiffusionPolicy),
])
def test_baseline_checkpoints_act_as_the_saved_model(demos, tmp_path, train, cls):
    model = train(demos)
    path = model.save(tmp_path / "m.pt", task="maze")
    loaded = cls.load(path, task="maze")
    np.testing.assert_array_equal(loaded.act(demos.obs[:8]), model.act(demos.obs[:8]))


def test_recorder_keeps_models_only_when_asked(demos, tmp_path):
    policy, _ = train_policy(demos, 2, 1e-3, **TINY)
    rec = Recorder("maze")
    assert rec.keep(policy, "maze", "DBC", "ours data, λ=5", 1) is None
    with saving_models(tmp_path):
        path = rec.keep(policy, "maze", "DBC", "ours data, λ=5", 1)
    assert path.name == "maze-maze-DBC-ours_data_lam=5-seed1.pt"
    Policy.load(path, task="maze")
