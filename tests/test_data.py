"""Demonstrations container, normalizer, save/load, the authors' datasets, budgets."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import torch

from dbc_book import budget

from dbc_lite import data
from dbc_lite.core import demonstrations
from dbc_lite.data import DatasetError
from dbc_lite.core.demonstrations import Demonstrations, Normalizer


def _demos(n=6, ends=(2, 6)):
    rng = np.random.default_rng(0)
    return Demonstrations(rng.normal(size=(n, 3)), rng.normal(size=(n, 2)), np.array(ends))


# ---------------------------------------------------------------- Demonstrations


def test_demonstrations_casts_and_splits_into_episodes():
    d = _demos()
    assert d.obs.dtype == np.float32 and d.actions.dtype == np.float32
    assert d.episode_ends.dtype == np.int64
    assert len(d) == 6 and d.n_episodes == 2
    eps = d.episodes()
    assert [len(o) for o, _ in eps] == [2, 4]
    np.testing.assert_array_equal(np.concatenate([o for o, _ in eps]), d.obs)
    np.testing.assert_array_equal(np.concatenate([a for _, a in eps]), d.actions)


@pytest.mark.parametrize("obs, actions, match", [
    (np.zeros(4), np.zeros((4, 2)), r"must be 2-D \(N, dim\); got shapes \(4,\)"),
    (np.zeros((4, 3)), np.zeros(4), r"must be 2-D \(N, dim\)"),
    (np.zeros((4, 3, 1)), np.zeros((4, 2)), r"must be 2-D"),
    (np.zeros((4, 3)), np.zeros((5, 2)), r"obs has 4 rows but actions has 5"),
    (np.zeros((0, 3)), np.zeros((0, 2)), r"demonstrations are empty"),
])
def test_demonstrations_rejects_bad_shapes(obs, actions, match):
    with pytest.raises(ValueError, match=match):
        Demonstrations(obs, actions, np.array([len(obs)]))


@pytest.mark.parametrize("field", ["obs", "actions"])
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_demonstrations_rejects_non_finite(field, bad):
    obs, actions = np.zeros((4, 3)), np.zeros((4, 2))
    (obs if field == "obs" else actions)[2, 1] = bad
    with pytest.raises(ValueError, match=f"{field} contains NaN or infinite values"):
        Demonstrations(obs, actions, np.array([4]))


@pytest.mark.parametrize("ends", [
    [3],          # does not end at N
    [2, 7],       # past N
    [4, 2, 6],    # not increasing
    [2, 2, 6],    # an empty episode
    [0, 6],       # an empty first episode
    [],           # no episodes
    [[2, 6]],     # not 1-D
])
def test_demonstrations_rejects_bad_episode_ends(ends):
    with pytest.raises(ValueError, match="episode_ends must be increasing positive indices "
                                         "ending at N=6"):
        _demos(ends=ends)


def test_save_load_round_trip(tmp_path):
    d = _demos()
    path = tmp_path / "sub" / "demos.npz"
    d.save(path)
    assert path.exists()
    assert list(tmp_path.glob("sub/*")) == [path], "temporary file left behind"
    back = Demonstrations.load(path)
    for name in ("obs", "actions", "episode_ends"):
        a, b = getattr(d, name), getattr(back, name)
        np.testing.assert_array_equal(a, b)
        assert a.dtype == b.dtype
    # Saving again overwrites atomically.
    _demos(n=4, ends=(4,)).save(path)
    assert len(Demonstrations.load(path)) == 4


# -------------------------------------------------------------------- Normalizer


def test_normalizer_equation_and_round_trip():
    rng = np.random.default_rng(1)
    x = rng.normal(loc=[3.0, -1.0], scale=[2.0, 0.5], size=(500, 2)).astype(np.float32)
    norm = Normalizer(x)
    mean, std = x.mean(0), x.std(0, ddof=1)
    np.testing.assert_allclose(norm.mean.numpy(), mean, rtol=1e-5)
    np.testing.assert_allclose(norm.std.numpy(), std, rtol=1e-4)
    t = torch.as_tensor(x)
    z = norm.normalize(t)
    np.testing.assert_allclose(z.numpy(), (x - mean) / (std + 1e-8), rtol=1e-4, atol=1e-5)
    torch.testing.assert_close(norm.denormalize(z), t, rtol=1e-5, atol=1e-5)


def test_normalizer_clamps_to_10():
    norm = Normalizer(np.array([[0.0], [1.0], [2.0]]))  # mean 1, std 1
    z = norm.normalize(torch.tensor([[100.0], [-100.0], [3.0]]))
    assert z.flatten().tolist() == pytest.approx([10.0, -10.0, 2.0])


def test_normalizer_constant_column_stays_finite():
    norm = Normalizer(np.array([[1.0, 0.0], [1.0, 2.0]]))
    z = norm.normalize(torch.tensor([[1.0, 1.0]]))
    assert torch.isfinite(z).all()
    assert z[0, 0].item() == 0.0


def test_normalized_pairs(maze_demos_20):
    states, actions, obs_norm, act_norm = demonstrations.normalized_pairs(maze_demos_20)
    assert states.shape == (len(maze_demos_20), 6) and actions.shape == (len(maze_demos_20), 2)
    torch.testing.assert_close(states.mean(0), torch.zeros(6), atol=1e-4, rtol=0)
    torch.testing.assert_close(actions.std(0), torch.ones(2), atol=1e-3, rtol=0)
    torch.testing.assert_close(act_norm.denormalize(actions),
                               torch.as_tensor(maze_demos_20.actions), atol=1e-5, rtol=0)


# ----------------------------------------------------------- authors' datasets


def test_load_official_maze(official_dir):
    demos = data.load_official("maze", data_dir=official_dir)
    assert demos.obs.shape == (18525, 6) and demos.actions.shape == (18525, 2)
    assert demos.n_episodes == 100
    assert np.abs(demos.actions).max() <= 1.0
    # Goals are fixed within an episode.
    for obs, _ in demos.episodes()[:10]:
        assert (obs[:, 4:6] == obs[0, 4:6]).all()


def test_load_official_maze_is_converted_from_d4rl(official_dir):
    from dbc_lite.envs import d4rl_to_pointmaze

    raw = torch.load(official_dir / "maze.pt", weights_only=True)
    obs, actions = d4rl_to_pointmaze(raw["obs"].numpy(), raw["actions"].numpy())
    demos = data.load_official("maze", data_dir=official_dir)
    np.testing.assert_array_equal(demos.obs, obs)
    np.testing.assert_array_equal(demos.actions, actions)
    np.testing.assert_array_equal(demos.episode_ends,
                                  np.flatnonzero(raw["done"].numpy() > 0.5) + 1)


def test_load_official_reads_the_env_var(official_dir, monkeypatch):
    monkeypatch.setenv(data.DATA_DIR_ENV, str(official_dir))
    assert data.official_path("maze") == official_dir / "maze.pt"
    assert len(data.load_official("maze")) == 18525


def test_load_official_walker_is_not_rotated(official_dir):
    demos = data.load_official("walker", data_dir=official_dir)
    raw = torch.load(official_dir / "walker.pt", weights_only=True)
    np.testing.assert_array_equal(demos.obs, raw["obs"].numpy())
    assert demos.n_episodes == 5 and demos.obs.shape == (5000, 17)


@pytest.mark.parametrize("corruption", ["flip", "append", "truncate"])
def test_corrupt_copy_raises_dataset_error(official_dir, tmp_path, corruption):
    path = tmp_path / "maze.pt"
    shutil.copyfile(official_dir / "maze.pt", path)
    raw = bytearray(path.read_bytes())
    if corruption == "flip":
        raw[len(raw) // 2] ^= 0xFF
    elif corruption == "append":
        raw += b"\0"
    else:
        raw = raw[:-10]
    path.write_bytes(bytes(raw))
    with pytest.raises(DatasetError, match=r"has sha256 [0-9a-f]{64}, expected "
                                           + data.OFFICIAL_SHA256["maze"]):
        data.load_official("maze", data_dir=tmp_path)


def test_missing_file_raises_dataset_error(tmp_path):
    with pytest.raises(DatasetError, match=r"maze\.pt does not exist"):
        data.load_official("maze", data_dir=tmp_path)


def test_unknown_dataset_name():
    with pytest.raises(ValueError, match=r"unknown official dataset 'nope'; known: "
                                         r"\['halfcheetah', 'maze', 'maze_ddpm', 'walker'\]"):
        data.load_official("nope", data_dir="/nonexistent")


def test_sha256_of(tmp_path):
    import hashlib

    p = tmp_path / "f.bin"
    p.write_bytes(b"abc" * 1000)
    assert data.sha256_of(p) == hashlib.sha256(b"abc" * 1000).hexdigest()


# ------------------------------------------------------------------------ budgets


def test_get_budget_by_name_and_env(monkeypatch):
    assert budget.get_budget("smoke").name == "smoke"
    assert budget.get_budget() is budget.BUDGETS["book"]
    monkeypatch.setenv(budget.ENV_VAR, "smoke")
    assert budget.get_budget() is budget.BUDGETS["smoke"]
    b = budget.BUDGETS["paper"]
    assert budget.get_budget(b) is b
    assert b.to_dict()["seeds"] == [1, 2, 3]


def test_get_budget_unknown(monkeypatch):
    with pytest.raises(ValueError, match=r"unknown budget 'nope'.*\['book', 'paper', 'smoke'\]"):
        budget.get_budget("nope")
    monkeypatch.setenv(budget.ENV_VAR, "fast")
    with pytest.raises(ValueError, match=r"unknown budget 'fast' \(from DBC_LITE_BUDGET"):
        budget.get_budget()


def test_paper_budget_matches_the_authors_settings():
    """The authors' MAZE settings: DM 8000 epochs of 145 steps at 1e-4, policy 2000 epochs of
    144 steps (their policy loader drops the last incomplete batch) at 5e-5."""
    p = budget.BUDGETS["paper"]
    assert p.dm_steps == 8000 * 145 and p.policy_steps == 2000 * 144
    assert (p.dm_lr, p.policy_lr, p.batch_size, p.seeds) == (1e-4, 5e-5, 128, (1, 2, 3))
