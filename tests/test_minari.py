"""Minari interop (dbc_book.minari_io): a dataset written on disk and read back, and the
errors for data that does not fit a task. Nothing is downloaded."""

from __future__ import annotations

import numpy as np
import pytest

minari = pytest.importorskip("minari")

from dbc_book import minari_io  # noqa: E402
from dbc_lite import data, experts  # noqa: E402
from dbc_lite.core.demonstrations import Demonstrations  # noqa: E402
from dbc_lite.envs import flatten_obs  # noqa: E402


@pytest.fixture(autouse=True)
def _minari_home(tmp_path, monkeypatch):
    """Any Minari call that falls back to its default folder lands in tmp_path, never in
    the user's ~/.minari."""
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(tmp_path / "default-root"))


@pytest.fixture(scope="module")
def maze_demos():
    return experts.collect("maze", 3, progress=False)


def _assert_same(a: Demonstrations, b: Demonstrations):
    np.testing.assert_array_equal(a.obs, b.obs)
    np.testing.assert_array_equal(a.actions, b.actions)
    np.testing.assert_array_equal(a.episode_ends, b.episode_ends)


def test_round_trip_reproduces_our_demonstrations(maze_demos, tmp_path):
    path = minari_io.export_minari(maze_demos, "dbc-lite/maze-expert-v0", root=tmp_path)
    assert path == tmp_path / "dbc-lite/maze-expert-v0"
    _assert_same(minari_io.load_minari(path), maze_demos)
    # by id under the same root, with the task named
    _assert_same(
        minari_io.load_minari("dbc-lite/maze-expert-v0", task="maze", root=tmp_path),
        maze_demos,
    )
    # no temporary folder left in root, and nothing written to the default root
    assert sorted(p.name for p in tmp_path.iterdir()) == ["dbc-lite"]
    assert not (tmp_path / "default-root").exists()


def test_exported_dataset_is_a_minari_dataset_of_the_task(maze_demos, tmp_path):
    path = minari_io.export_minari(maze_demos, "maze-expert-v0", root=tmp_path)
    ds = minari.MinariDataset(path / "data")
    assert ds.env_spec.id == "PointMaze_Medium-v3"
    assert ds.env_spec.kwargs["continuing_task"] is False
    assert ds.total_episodes == maze_demos.n_episodes
    assert ds.total_steps == len(maze_demos)
    for ep, (obs, actions) in zip(ds.iterate_episodes(), maze_demos.episodes()):
        o = ep.observations
        assert len(o["observation"]) == len(actions) + 1
        # the task's flattening of Minari's dict observation is ours, row by row
        for t in (0, len(actions) - 1):
            row = {k: v[t] for k, v in o.items()}
            np.testing.assert_array_equal(flatten_obs(row), obs[t])
        np.testing.assert_array_equal(o["achieved_goal"], o["observation"][:, :2])
        # the expert stops at its first success: the recomputed final observation is
        # the one that reached the goal, so the episode ends in a termination
        assert ep.rewards[-1] == 1.0 and ep.rewards[:-1].sum() == 0
        assert ep.terminations[-1] and not ep.terminations[:-1].any()
        assert not ep.truncations.any()
    with minari_io._minari_datasets_path(tmp_path):
        assert "maze-expert-v0" in minari.list_local_datasets()


def test_round_trip_of_the_authors_maze_dataset(official_dir, tmp_path):
    demos = data.load_official("maze", official_dir)
    path = minari_io.export_minari(demos, "dbc-lite/maze-authors-v0", root=tmp_path)
    back = minari_io.load_minari(path, task="maze")
    assert back.n_episodes == 100 and len(back) == 18_525
    _assert_same(back, demos)


def test_only_successes_keeps_the_episodes_that_end_at_the_goal(maze_demos, tmp_path):
    ends = maze_demos.episode_ends
    # episode 1 cut 20 steps short of the goal: it no longer ends in success
    keep = np.r_[0:ends[1] - 20, ends[1]:ends[2]]
    cut = Demonstrations(maze_demos.obs[keep], maze_demos.actions[keep],
                         [ends[0], ends[1] - 20, ends[2] - 20])
    path = minari_io.export_minari(cut, "maze-cut-v0", root=tmp_path)
    _assert_same(minari_io.load_minari(path), cut)
    kept = minari_io.load_minari(path, only_successes=True)
    both = [0, 2]
    obs, actions = zip(*[maze_demos.episodes()[i] for i in both])
    _assert_same(kept, Demonstrations(np.concatenate(obs), np.concatenate(actions),
                                      np.cumsum([len(a) for a in actions])))


def test_overwrite_replaces_and_refusal_keeps_the_old_dataset(maze_demos, tmp_path):
    minari_io.export_minari(maze_demos, "maze-expert-v0", root=tmp_path)
    fewer = Demonstrations(maze_demos.obs[:maze_demos.episode_ends[0]],
                           maze_demos.actions[:maze_demos.episode_ends[0]],
                           maze_demos.episode_ends[:1])
    with pytest.raises(FileExistsError, match="overwrite=True"):
        minari_io.export_minari(fewer, "maze-expert-v0", root=tmp_path)
    _assert_same(minari_io.load_minari(tmp_path / "maze-expert-v0"), maze_demos)
    minari_io.export_minari(fewer, "maze-expert-v0", root=tmp_path, overwrite=True)
    _assert_same(minari_io.load_minari(tmp_path / "maze-expert-v0"), fewer)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["maze-expert-v0"]


def test_a_failed_write_leaves_nothing(maze_demos, tmp_path, monkeypatch):
    def boom(*args, **kwargs):
        raise RuntimeError("disk full")

    monkeypatch.setattr(minari, "create_dataset_from_buffers", boom)
    with pytest.raises(RuntimeError, match="disk full"):
        minari_io.export_minari(maze_demos, "dbc-lite/maze-expert-v0", root=tmp_path)
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("kwargs, error, match", [
    ({"task": "walker"}, ValueError, r"supports the tasks \['maze', 'open_maze'\]"),
    ({"dataset_id": "not an id!"}, ValueError, "is not a Minari dataset id"),
    ({"dataset_id": "../outside-v0"}, ValueError, "is not a Minari dataset id"),
])
def test_export_rejects_bad_input_before_writing(maze_demos, tmp_path, kwargs, error, match):
    kwargs = {"dataset_id": "maze-expert-v0", **kwargs}
    with pytest.raises(error, match=match):
        minari_io.export_minari(maze_demos, root=tmp_path, **kwargs)
    assert list(tmp_path.iterdir()) == []


def test_export_rejects_demonstrations_of_another_shape(tmp_path):
    rng = np.random.default_rng(0)
    wrong = Demonstrations(rng.normal(size=(5, 4)), rng.uniform(-1, 1, (5, 2)), [5])
    with pytest.raises(ValueError, match="observations of size 6 .* have 4 and 2"):
        minari_io.export_minari(wrong, "x-v0", root=tmp_path)
    loud = Demonstrations(rng.normal(size=(5, 6)), 3 * np.ones((5, 2)), [5])
    with pytest.raises(ValueError, match=r"actions in \[-1, 1\]; the demonstrations reach 3"):
        minari_io.export_minari(loud, "x-v0", root=tmp_path)
    assert list(tmp_path.iterdir()) == []


def test_load_rejects_another_task_and_a_missing_dataset(maze_demos, tmp_path):
    path = minari_io.export_minari(maze_demos, "maze-expert-v0", root=tmp_path)
    with pytest.raises(ValueError, match="recorded in PointMaze_Medium-v3, but task "
                                         "'open_maze' is PointMaze_Open-v3 or "
                                         "PointMaze_OpenDense-v3"):
        minari_io.load_minari(path, task="open_maze")
    with pytest.raises(FileNotFoundError, match="never downloads"):
        minari_io.load_minari("D4RL/pointmaze/medium-v2", root=tmp_path)


def _foreign_dataset(root, dataset_id, obs_space, act_space, T=4):
    """A Minari dataset written by Minari alone, with no environment recorded."""
    from minari.data_collector import EpisodeBuffer

    obs = obs_space.sample()
    obs = ({k: np.stack([v] * (T + 1)) for k, v in obs.items()}
           if isinstance(obs, dict) else np.stack([obs] * (T + 1)))
    buf = EpisodeBuffer(id=0, observations=obs,
                        actions=np.stack([act_space.sample()] * T),
                        rewards=np.zeros(T), terminations=np.eye(T, dtype=bool)[-1],
                        truncations=np.zeros(T, dtype=bool))
    with minari_io._minari_datasets_path(root), pytest.warns(UserWarning):
        minari.create_dataset_from_buffers(dataset_id, [buf], observation_space=obs_space,
                                           action_space=act_space)
    return root / dataset_id


def test_load_rejects_unsupported_environments_and_mismatched_shapes(tmp_path):
    from gymnasium import spaces

    box = _foreign_dataset(tmp_path, "walker-like-v0",
                           spaces.Box(-1, 1, (17,)), spaces.Box(-1, 1, (6,)))
    with pytest.raises(ValueError, match="records no environment; pass task="):
        minari_io.load_minari(box)
    with pytest.raises(ValueError, match="needs dict observations with 'observation'"):
        minari_io.load_minari(box, task="maze")
    with pytest.raises(ValueError, match=r"supports the tasks"):
        minari_io.load_minari(box, task="walker")

    goal = _foreign_dataset(tmp_path, "bigger-goal-v0", spaces.Dict({
        "observation": spaces.Box(-1, 1, (4,)), "achieved_goal": spaces.Box(-1, 1, (3,)),
        "desired_goal": spaces.Box(-1, 1, (3,))}), spaces.Box(-1, 1, (2,)))
    with pytest.raises(ValueError, match=r"size 6 .* has \[observation, desired_goal\] "
                                         r"of size 7"):
        minari_io.load_minari(goal, task="maze")


def _edit_metadata(path, old, new):
    meta = path / "data" / "metadata.json"
    text = meta.read_text()
    assert old in text
    meta.write_text(text.replace(old, new))


def test_load_checks_the_recorded_environment_and_maze(maze_demos, tmp_path):
    path = minari_io.export_minari(maze_demos, "maze-expert-v0", root=tmp_path)
    # the dense-reward variant of the same maze is MAZE's (rewards are not read)
    _edit_metadata(path, "PointMaze_Medium-v3", "PointMaze_MediumDense-v3")
    _assert_same(minari_io.load_minari(path), maze_demos)
    # another PointMaze: no supported task
    _edit_metadata(path, "PointMaze_MediumDense-v3", "PointMaze_UMaze-v3")
    with pytest.raises(ValueError, match="recorded in PointMaze_UMaze-v3, which no "
                                         "supported task uses"):
        minari_io.load_minari(path)
    # MAZE's environment recorded with another map: a free cell walled off
    _edit_metadata(path, "PointMaze_UMaze-v3", "PointMaze_Medium-v3")
    _edit_metadata(path, "[1, 0, 0, 1, 1, 0, 0, 1]", "[1, 1, 0, 1, 1, 0, 0, 1]")
    with pytest.raises(ValueError, match="different maze layout from task 'maze'"):
        minari_io.load_minari(path)
