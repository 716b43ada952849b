"""The authors' protocols (:mod:`dbc_lite.protocols`): their holdout samplers, success at
any step, the 16-number observation, the authors'-style FETCHPICK controller, MAZE's
maze2d-medium-v2 rules and the D4RL offset, the normalizer's threshold and the
ε-network's depth option."""

from __future__ import annotations

import re

import gymnasium as gym
import numpy as np
import pandas as pd
import pytest
import torch

from dbc_book import registry

from dbc_lite import protocols
from dbc_book.budget import BUDGETS
from dbc_lite.task_settings import NetSize
from dbc_lite.core.demonstrations import Normalizer
from dbc_lite.data import load_official, official_path
from dbc_lite.core.diffusion import embedded_layers
from dbc_lite.envs import MEDIUM_MAZE, d4rl_to_pointmaze, flatten_obs, make_env, maze_cell_to_xy
from dbc_lite.evaluation import evaluate
from dbc_lite.evaluation import evaluate_task
from dbc_lite.experts.fetch import AuthorsPickController, collect_fetch, fetch_episode
from dbc_lite.guides import DiffusionGuide
from dbc_book.results import config_dict, config_hash


# ------------------------------------------------------------------ samplers


def test_holdout_sampler_regions_cover_the_box_row_by_row():
    s = protocols.object_sampler(1.0)
    assert s.n_bins == 4
    lo, hi = s.region(0, 0)
    np.testing.assert_allclose(lo, [-0.05, 0.0])
    np.testing.assert_allclose(hi, [-0.025, 0.01])
    lo, hi = s.region(3, 3)
    np.testing.assert_allclose(hi, [0.05, 0.04])
    rng = np.random.default_rng(0)
    points = np.array([s.sample(rng) for _ in range(4000)])
    rows = np.floor((points - s.low) / s.step).astype(int)
    counts = np.bincount(rows[:, 0] * 4 + rows[:, 1], minlength=16)
    assert counts.min() > 150  # every one of the 16 regions is drawn, about equally


@pytest.mark.parametrize("ratio", [1.0, 1.25])
def test_holdout_samplers_ranges_at_demonstration_and_evaluation_ratios(ratio):
    rng = np.random.default_rng(1)
    obj = np.array([protocols.object_sampler(ratio).sample(rng) for _ in range(2000)])
    goal = np.array([protocols.goal_sampler(ratio).sample(rng) for _ in range(2000)])
    assert np.abs(obj[:, 0]).max() <= 0.05 * ratio and np.abs(obj[:, 0]).max() > 0.045 * ratio
    assert obj[:, 1].min() >= 0 and obj[:, 1].max() <= 0.04 * ratio
    assert goal[:, 1].max() <= 0 and goal[:, 1].min() >= -0.04 * ratio
    outside = (np.abs(obj[:, 0]) > 0.05) | (obj[:, 1] > 0.04)
    # at 1.25, about 1 - 1/1.25^2 = 36% of the starts lie outside the demonstrated box
    assert outside.mean() == 0 if ratio == 1.0 else 0.3 < outside.mean() < 0.42


@pytest.mark.parametrize("task_id, height", [("fetch_pick", 0.15), ("fetch_push", 0.0)])
def test_holdout_reset_puts_object_and_goal_either_side_of_the_gripper(task_id, height):
    reset = protocols.get_protocol(task_id, "authors").data.reset
    assert reset == protocols.FetchReset(1.0, height)
    env = protocols.wrap_fetch(make_env(task_id), reset, end_on_success=False)
    u = env.unwrapped
    for seed in range(20):
        flat = flatten_obs(env.reset(seed=seed)[0])
        obj, goal = flat[3:6] - u.initial_gripper_xpos, flat[25:28] - u.initial_gripper_xpos
        assert 0.1 - 1e-6 <= obj[1] <= 0.14 + 1e-6 and abs(obj[0]) <= 0.05 + 1e-6
        assert -0.14 - 1e-6 <= goal[1] <= -0.1 + 1e-6 and abs(goal[0]) <= 0.05 + 1e-6
        assert flat[27] == pytest.approx(u.height_offset + height, abs=1e-6)
    again = flatten_obs(env.reset(seed=3)[0])
    assert np.array_equal(again, flatten_obs(env.reset(seed=3)[0]))  # seeded
    env.close()


def test_evaluation_widens_both_ranges_by_1_25():
    for task_id in ("fetch_pick", "fetch_push"):
        p = protocols.get_protocol(task_id, "authors")
        assert p.data.reset.ratio == 1.0 and p.evaluation.reset.ratio == 1.25
        assert p.evaluation.success == "any"


# ------------------------------------------------------------- success at any step


class _ReachesThenLeaves(gym.Env):
    """A goal env whose object is at the goal at steps 3 and 4 only."""

    observation_space = gym.spaces.Dict({k: gym.spaces.Box(-9, 9, (3,)) for k in
                                         ("observation", "achieved_goal", "desired_goal")})
    action_space = gym.spaces.Box(-1, 1, (4,))

    def reset(self, seed=None, options=None):
        self.t = 0
        return self._obs(), {}

    def _obs(self):
        at = self.t in (3, 4)
        return {"observation": np.zeros(3), "desired_goal": np.zeros(3),
                "achieved_goal": np.full(3, 0.0 if at else 0.1 * (5 - min(self.t, 5)))}

    def step(self, action):
        self.t += 1
        obs = self._obs()
        return obs, 0.0, False, self.t >= 10, {"is_success": float(self.t in (3, 4))}


def test_goal_check_ends_the_episode_at_the_first_success():
    env = protocols.GoalCheck(_ReachesThenLeaves(), end_on_success=True)
    env.reset()
    ends = [env.step(np.zeros(4)) for _ in range(3)]
    assert [e[2] for e in ends] == [False, False, True]
    info = ends[-1][4]
    assert info["found_goal"] and info["first_success"] == 3 and info["min_distance"] == 0


def test_goal_check_without_ending_scores_both_rules():
    env = protocols.GoalCheck(_ReachesThenLeaves(), end_on_success=False)
    env.reset()
    for _ in range(10):
        _, _, terminated, truncated, info = env.step(np.zeros(4))
        assert not terminated
    assert truncated and info["found_goal"] and info["first_success"] == 3
    assert not info["is_success"]  # at the end it had left the goal


def test_evaluate_task_records_both_rules_and_the_minimum_distance():
    evaluation = protocols.get_protocol("fetch_pick", "authors").evaluation
    still = lambda obs: np.zeros((len(obs), 4), dtype=np.float32)  # noqa: E731
    result = evaluate_task(still, "fetch_pick", 4, seed=0, n_envs=2, evaluation=evaluation)
    assert result.rule == "any" and not result.found.any() and result.success_rate == 0
    assert (result.lengths == 50).all() and (result.min_distance > 0.2).all()
    legacy = evaluate_task(still, "fetch_pick", 4, seed=0, n_envs=2)
    assert legacy.rule == "final" and legacy.found is not None


# --------------------------------------------------------------- observation, expert


def test_authors_observation_is_16_numbers():
    env = make_env("fetch_pick")
    flat = flatten_obs(env.reset(seed=0)[0])
    view = protocols.Observation("authors16").project(flat)
    assert view.shape == (16,)
    np.testing.assert_array_equal(view[:13], flat[:13])  # grip, object, rel, fingers, 2 angles
    np.testing.assert_array_equal(view[13:], flat[25:28])  # the goal
    batch = protocols.Observation("authors16").project(np.stack([flat, flat]))
    assert batch.shape == (2, 16)
    env.close()


@pytest.fixture(scope="module")
def authors_pick_demos():
    data = protocols.get_protocol("fetch_pick", "authors").data
    return collect_fetch("fetch_pick", 1500, seed=0, progress=False, data=data)


def test_authors_controller_reaches_the_goal_in_95_percent_of_episodes():
    data = protocols.get_protocol("fetch_pick", "authors").data
    env = protocols.wrap_fetch(make_env("fetch_pick"), data.reset, end_on_success=True)
    outcomes = [fetch_episode(env, AuthorsPickController(), 7_000 + k, 50) for k in range(60)]
    env.close()
    assert np.mean([s for _, _, s in outcomes]) >= 0.95
    lengths = [len(a) for _, a, _ in outcomes]
    assert 20 < np.mean(lengths) < 45  # episodes end at the first success


def test_authors_controller_gains_and_gripper_commands(authors_pick_demos):
    d = authors_pick_demos
    assert np.isclose(d.actions[:, 3:4], [[0.05, -0.005]]).any(1).all()
    assert np.abs(d.actions[:, :3]).max() > 1.0  # 6 x relative position, not clipped
    first = d.obs[0]
    expected = 6 * (first[6:9] + [0, 0, 0.03])
    np.testing.assert_allclose(d.actions[0, :3], expected, rtol=1e-5)
    ends = d.episode_ends
    assert (np.diff(ends, prepend=0) < 50).mean() >= 0.95  # ended at the first success


# ------------------------------------------------------------------------- MAZE


def test_maze_authors_rules():
    p = protocols.get_protocol("maze", "authors")
    assert (p.max_steps, p.success_distance, p.start_noise, p.goal_noise,
            p.velocity_std, p.d4rl_offset) == (400, 0.5, 0.1, 0.1, 0.1, 0.2)
    still = lambda obs: np.zeros((len(obs), 2), dtype=np.float32)  # noqa: E731
    result = evaluate(still, "maze", 30, seed=0, record=True, rules=p)
    starts = np.array([o[0] for o, _ in result.trajectories])
    assert ((result.lengths == 400) | result.success).all() and result.lengths.max() == 400
    free = np.array([maze_cell_to_xy(MEDIUM_MAZE, r, c) for r, row in enumerate(MEDIUM_MAZE)
                     for c, v in enumerate(row) if v == 0])
    for xy in (starts[:, :2], starts[:, 4:6]):  # start and goal near a free cell's centre
        offsets = np.abs(xy[:, None] - free[None]).max(-1).min(1)
        assert offsets.max() <= 0.1 + 1e-6 and offsets.max() > 0.05
    assert 0.05 < starts[:, 2:4].std() < 0.15  # initial velocity N(0, 0.1^2)


def test_maze_success_within_half_a_cell_ends_the_episode():
    def near_goal(batch, i, seed, k):  # at rest, 0.48 from the goal
        batch.reset_slot(i, seed)
        xy = batch.set_position(i, maze_cell_to_xy(MEDIUM_MAZE, 1, 1))[:2]
        return batch.set_goal(i, xy + [0.48, 0.0])

    still = lambda obs: np.zeros((len(obs), 2), dtype=np.float32)  # noqa: E731
    authors = evaluate(still, "maze", 3, rules=protocols.get_protocol("maze", "authors"),
                       reset_fn=near_goal)
    assert authors.success.all() and (authors.lengths == 1).all()
    legacy = evaluate(still, "maze", 3, reset_fn=near_goal)
    assert not legacy.success.any() and (legacy.lengths == 600).all()


def test_maze_legacy_rules_unchanged():
    p = protocols.get_protocol("maze", "dbc-lite-v1")
    assert (p.max_steps, p.success_distance, p.start_noise, p.d4rl_offset) == (600, 0.45,
                                                                               None, 0.0)


def _wall_share(states: np.ndarray, radius: float = 0.1) -> float:
    """Share of positions whose particle (D4RL's radius 0.1) touches or enters a wall."""
    walls = np.array([maze_cell_to_xy(MEDIUM_MAZE, r, c) for r, row in enumerate(MEDIUM_MAZE)
                      for c, v in enumerate(row) if v == 1])
    gap = np.abs(states[:, None, :2] - walls[None]) - 0.5
    return float((np.linalg.norm(np.maximum(gap, 0), axis=-1) <= radius).any(1).mean())


def test_d4rl_offset_moves_the_expert_off_the_walls(official_dir):
    raw = torch.load(official_path("maze", official_dir), weights_only=True)
    obs, act = raw["obs"].numpy(), raw["actions"].numpy()
    share = {off: _wall_share(d4rl_to_pointmaze(obs, act, offset=off)[0])
             for off in (-0.2, 0.0, 0.1, 0.2, 0.3)}
    assert share[0.0] > 0.003  # without the offset: 0.3% of states touch a wall
    assert share[0.2] <= 0.001  # with it: about 0.02%, under 0.1%
    assert min(share, key=share.get) == 0.2
    demos = load_official("maze", official_dir, d4rl_offset=0.2)
    assert _wall_share(demos.obs) == share[0.2]


# ------------------------------------------------------------------ normalization


def test_normalizer_threshold_zeroes_fetch_push_constant_dimensions():
    demos = collect_fetch("fetch_push", 1000, seed=0, progress=False)
    x = torch.as_tensor(demos.obs)
    std = demos.obs.astype(np.float64).std(0, ddof=1)
    small = std < protocols.MIN_STD
    assert small[27] and small.sum() >= 3  # the goal height (std 0) and jittering dims
    plain = Normalizer(demos.obs).normalize(x)
    assert (plain.abs().min(0).values[torch.as_tensor(small)] > 1).any()  # blown up
    fixed = Normalizer(demos.obs, protocols.MIN_STD).normalize(x)
    assert (fixed[:, torch.as_tensor(small)] == 0).all()
    assert torch.equal(fixed[:, torch.as_tensor(~small)], plain[:, torch.as_tensor(~small)])
    assert not (fixed.abs() >= 10).all(0).any()  # no dimension at the clamp in every state


def test_normalizer_without_threshold_is_unchanged():
    x = np.random.default_rng(0).normal(size=(50, 3)).astype(np.float32)
    x[:, 1] = 0.5
    n = Normalizer(x)
    assert n.keep is None
    z = n.normalize(torch.as_tensor(x))
    assert torch.equal(z, ((torch.as_tensor(x) - n.mean) / (n.std + 1e-8)).clamp(-10, 10))


# ----------------------------------------------------------------- ε-network depth


def test_authors_architecture_has_three_embedded_layers():
    assert embedded_layers(4) == 4 and embedded_layers(4, "authors") == 3
    with pytest.raises(ValueError, match="unknown"):
        embedded_layers(4, "theirs")
    guide = DiffusionGuide(6, 2, 128, depth=embedded_layers(4, "authors"))
    states, actions = torch.randn(64, 6), torch.randn(64, 2)
    guide.fit(states, actions, steps=2, lr=1e-3, progress=False)
    names = {k.split(".")[1] for k in guide.ddpm.eps_net.state_dict() if "step_embeddings" in k}
    assert names == {"0", "1", "2"}  # as the authors' maze_ddpm.pt: embeddings 0-2
    assert len(guide.ddpm.eps_net.inputs) == 3


def test_dm_architecture_is_selectable_in_the_task_entry():
    entry = registry.TASKS["maze"]
    authors = registry.dataclasses.replace(entry, dm_architecture="authors")
    assert "dm_architecture" not in config_dict(entry)
    assert config_dict(authors)["dm_architecture"] == "authors"


def test_the_books_and_the_authors_lambda_and_architecture_have_one_home_each():
    maze = registry.MAZE
    assert (maze.lam, maze.authors_lam) == (5.0, 30.0)  # configs/maze/dbc.yaml: coeff 30
    assert maze.authors_lam == BUDGETS["paper"].benchmark.tasks["maze"].lam
    assert registry.lam_in_force(maze, BUDGETS["book"]) == (5.0, "book")
    assert registry.lam_in_force(maze, BUDGETS["paper"]) == (30.0, "authors")
    assert registry.Training.of(maze, BUDGETS["book"]).lam == 5.0
    assert registry.Training.of(maze, BUDGETS["paper"]).lam == 30.0
    theirs = maze.with_authors_settings()
    assert (theirs.lam, theirs.dm_architecture) == (30.0, registry.AUTHORS_DM_ARCHITECTURE)
    assert registry.Training.of(theirs, BUDGETS["book"]).lam == 30.0
    assert registry.lam_in_force(theirs, BUDGETS["book"]) == (30.0, "authors")
    assert registry.lam_in_force(registry.TASKS["fetch_pick"], BUDGETS["book"]) == (
        0.5, "authors")  # the book takes the authors' λ outside MAZE
    assert config_hash(theirs) != config_hash(maze)
    # The named fields added no hashed setting: the entry hashes as the stored results do.
    assert "authors_lam" not in config_dict(maze) and config_dict(maze)["lam"] == 5.0
    assert registry.dm_architecture_name(None) == "the book's ε-network"
    for task in registry.TASKS.values():  # outside MAZE the book takes the authors' λ
        assert task.lam == task.authors_lam or task.id == "maze"


# ------------------------------------------------------------ configurations, budget


def test_protocols_are_opt_in_and_leave_stored_hashes_alone():
    for task_id in ("maze", "fetch_pick", "fetch_push"):
        entry = registry.TASKS[task_id]
        assert entry.protocol is None and entry.rules.name == "dbc-lite-v1"
        assert "protocol" not in config_dict(entry)  # as the stored results hashed it
        assert config_dict(entry.under("dbc-lite-v1")) == config_dict(entry)
        authors = entry.under("authors")
        assert authors.rules.name == "authors"
        assert config_hash(authors) != config_hash(entry)
    assert registry.TASKS["walker"].rules is None
    with pytest.raises(ValueError, match="no protocol"):
        protocols.get_protocol("maze", "nope")


def test_paper_budget_takes_the_authors_settings_per_task():
    tasks = BUDGETS["paper"].benchmark.tasks
    pick, maze, walker = tasks["fetch_pick"], tasks["maze"], tasks["walker"]
    assert (pick.steps, pick.lr, pick.policy, pick.lam) == (5000 * 78, 5e-6, NetSize(750, 2), 0.5)
    assert (pick.dm_steps, pick.dm_lr, pick.dm_width) == (10_000 * 79, 1e-3, 1024)
    assert (maze.steps, maze.dm_steps, maze.lam) == (2000 * 144, 8000 * 145, 30.0)
    assert (walker.steps, walker.lr, walker.lam, walker.dm_lr) == (1000 * 39, 1e-4, 0.2, 2e-4)
    assert tasks["fetch_push"] == pick
    assert all(t.eval_episodes == 100 for t in tasks.values())
    assert BUDGETS["book"].benchmark.tasks is None  # the book budget: common sizes
    assert "tasks" not in config_dict(BUDGETS["book"].benchmark)
    t = registry.Training.of(registry.TASKS["fetch_pick"], BUDGETS["paper"])
    assert (t.steps, t.lr, t.dm_lr, t.policy, t.lam) == (390_000, 5e-6, 1e-3, NetSize(750, 2),
                                                        0.5)
    b = registry.Training.of(registry.TASKS["fetch_pick"], BUDGETS["book"])
    assert (b.steps, b.lr, b.dm_width) == (10_000, 1e-3, 256)


def test_normalizer_mask_survives_its_stats():
    x = np.random.default_rng(0).normal(size=(50, 3)).astype(np.float32)
    x[:, 1] = 0.5
    n = Normalizer(x, protocols.MIN_STD)
    again = Normalizer.from_stats(**n.stats())
    z = torch.as_tensor(x)
    assert torch.equal(again.normalize(z), n.normalize(z)) and (n.normalize(z)[:, 1] == 0).all()
    assert Normalizer.from_stats(**Normalizer(x).stats()).keep is None


def test_each_stored_table_says_which_protocol_produced_it():
    """Until the chapters' MAZE experiments are rerun under the authors' rules, their
    provenance line names 'dbc-lite-v1'; Table 1's names the authors'."""
    from dbc_book import chapters
    from dbc_book.budget import get_budget
    from dbc_book.experiments import get_experiment

    def names(name):
        experiment = get_experiment(name)
        return experiment.protocol_names(experiment.config.from_budget(get_budget("book")))

    assert names("maze") == names("lambda") == names("benchmark_v1") == ["dbc-lite-v1"]
    assert names("benchmark") == names("inference") == ["authors"]
    assert names("generalization") == names("spiral") == []  # their own arenas
    line = chapters.provenance({"budget": "book", "seeds": [1]}, names("benchmark"))
    assert "the authors' protocol," in line and "'authors'" not in line
    several = {"budget": "book", "seeds": [1], "config": {"tasks": ["maze", "walker"]}}
    assert "the authors' protocols," in chapters.provenance(several, names("benchmark"))


# ------------------------------------------------------------------ reader names

def _rates(task: str, variants: dict[str, list[float]], method: str = "BC") -> pd.DataFrame:
    return pd.DataFrame([{"task": task, "method": method, "variant": v, "seed": s + 1,
                          "metric": "success_rate", "value": x}
                         for v, xs in variants.items() for s, x in enumerate(xs)])


def test_a_protocol_id_is_replaced_only_where_it_stands_as_a_word():
    assert protocols.in_words("(d) authors") == "(d) the authors' protocol"
    assert protocols.in_words("dbc-lite-v1") == "our first protocol"
    for kept in ("(b) v1 data and observation, authors' evaluation",
                 "authors-rules-no-offset", "dbc-lite-v10"):
        assert protocols.in_words(kept) == kept
    assert protocols.reader_name(protocols.AUTHORS, across_tasks=True) == (
        "the authors' protocols")  # theirs differ per task
    assert protocols.reader_name(protocols.LEGACY, across_tasks=True) == "our first protocol"


def test_every_page_names_the_protocols_from_one_table(monkeypatch):
    """Chapter "The benchmark"'s table, figure and study, and every provenance line, read
    :data:`dbc_lite.protocols.READER_NAMES`."""
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dbc_book import chapters, plotting
    from dbc_book.experiments import protocol_study, table1
    from dbc_book.paper_numbers import TABLE1

    first = pd.concat([_rates("maze", {"v1": [90.0, 94.0, 98.0]}),
                       _rates("maze", {"v1": [92.0, 94.0, 96.0]}, "DBC")])
    rerun = first.assign(value=first.value - 4)
    columns = list(table1.protocols_table(first, rerun).columns)
    assert columns == ["task", "method", "our first protocol (3 seeds)",
                       "the authors' protocols (3 seeds)", "paper"]
    fig = plotting.plot_protocols(first, rerun, TABLE1, ["maze"])
    assert sorted(fig.axes[0].get_legend_handles_labels()[1]) == [
        "our first protocol (3 seeds)", "paper", "the authors' protocols (3 seeds)"]
    plt.close(fig)
    study = _rates("maze", {"dbc-lite-v1": [94.0, 97.0], "authors": [85.0, 91.0]})
    assert list(protocol_study.protocol_table(study).condition) == [
        "our first protocol", "the authors' protocol"]
    every = pd.concat([_rates(c.task.id, {c.label: [90.0, 92.0]})
                       for c in protocol_study.CONDITIONS])
    named = " ".join(protocol_study.protocol_table(every).condition)
    assert not re.search(r"\bv1\b|dbc-lite|\(d\) authors|, authors'", named), named

    monkeypatch.setitem(protocols.READER_NAMES, protocols.LEGACY, "protocol one")
    assert "protocol one (3 seeds)" in table1.protocols_table(first, rerun).columns
    fig = plotting.plot_protocols(first, rerun, TABLE1, ["maze"])
    assert "protocol one (3 seeds)" in fig.axes[0].get_legend_handles_labels()[1]
    plt.close(fig)
    assert protocol_study.protocol_table(study).condition[0] == "protocol one"
    meta = {"budget": "book", "seeds": [1, 2], "date": "2026-12-01"}
    assert "seeds [1, 2], protocol one, 2026" in chapters.provenance(meta, [protocols.LEGACY])


def test_dm_depth_table_names_the_eps_networks_in_reader_words():
    """Chapter "The benchmark"'s ε-network check: the book's network first, each by a
    reader's name, with its mean ± std and per-seed rates in seed order."""
    from dbc_book.experiments import protocol_study

    df = pd.concat([_rates("maze", {"ε-network: authors": [87.0, 93.0, 93.0]}, "DBC"),
                    _rates("maze", {"ε-network: dbc-lite-v1": [94.0, 94.0, 93.0]}, "DBC")])
    df = pd.concat([df, df.assign(metric="train_seconds", value=1.0)]).iloc[::-1]
    table = protocol_study.dm_depth_table(df)
    assert table.to_dict("list") == {
        "ε-network": ["the book's", "the authors' (MLPDiffusion)"],
        "success rate (%)": ["93.7 ± 0.6", "91.0 ± 3.5"],
        "per seed": ["94, 94, 93", "87, 93, 93"]}
    with pytest.raises(ValueError, match="not an ε-network of dm_depth"):
        protocol_study.dm_depth_table(df.assign(variant="ε-network: wide"))
