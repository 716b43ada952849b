"""The Table 1 tasks, scripted Fetch experts, WALKER data and the benchmark's command line
(chapter "The benchmark")."""

from __future__ import annotations

import shutil

import numpy as np
import pandas as pd
import pytest

from dbc_book import __main__ as cli
from dbc_book import smoke_references, registry, reproduction, results
from dbc_lite import data, envs, experts, evaluation
from dbc_lite import evaluation
from dbc_book.experiments import table1
from dbc_book.experiments.base import COLUMNS
from dbc_lite.core.policy import train_policy


@pytest.mark.parametrize("task_id", ["fetch_push", "fetch_pick", "walker"])
def test_benchmark_task_shapes(task_id):
    task = envs.get_task(task_id)
    env = envs.make_env(task_id)
    obs = envs.observe(env.reset(seed=0)[0])
    assert obs.shape == (task.obs_dim,) and obs.dtype == np.float32
    assert env.action_space.shape == (task.action_dim,)
    assert env.spec.max_episode_steps == task.max_steps
    env.close()


def test_hand_rotate_is_defined_without_an_expert():
    task = envs.get_task("hand_rotate")
    assert (task.obs_dim, task.action_dim, task.max_steps) == (68, 20, 100)
    with pytest.raises(ValueError, match="no scripted expert"):
        experts.collect_fetch("hand_rotate", 10)


@pytest.mark.parametrize("task_id", ["fetch_push", "fetch_pick"])
def test_scripted_fetch_expert_succeeds(task_id):
    assert experts.fetch_expert_success_rate(task_id, 50) >= 95.0


def test_collect_fetch_gives_whole_successful_episodes():
    demos = experts.collect_fetch("fetch_pick", 120, progress=False)
    assert len(demos) >= 120 and demos.n_episodes == len(demos) // 50
    assert demos.obs.shape[1] == 28 and demos.actions.shape[1] == 4
    assert np.abs(demos.actions).max() <= 1.0 + 1e-6


def test_evaluate_task_scores_the_expert_and_is_seeded():
    expert = experts.FetchPushExpert()
    act = lambda obs: np.stack([expert.act(o) for o in obs])  # noqa: E731 (stateless)
    first = evaluation.evaluate_task(act, "fetch_push", 6, seed=3, n_envs=4)
    again = evaluation.evaluate_task(act, "fetch_push", 6, seed=3, n_envs=2)
    assert first.success_rate == 100.0 and (first.lengths == 50).all()
    np.testing.assert_allclose(first.returns, again.returns)
    with pytest.raises(ValueError, match="maze task"):
        evaluation.evaluate_task(act, "maze", 2)


def test_evaluate_task_starts_episode_k_from_its_evaluation_seed():
    """Episode k starts where ``reset(seed=episode_seed(seed, k))`` puts it: another
    evaluation seed gives other first observations."""
    first_obs = []

    def still(obs):  # records the first observations it is shown
        if not first_obs:
            first_obs.append(obs.copy())
        return np.zeros((len(obs), 4), dtype=np.float32)

    evaluation.evaluate_task(still, "fetch_push", 2, seed=3, n_envs=2)
    env = envs.make_env("fetch_push")
    expected = np.stack([envs.observe(env.reset(seed=evaluation.episode_seed(3, k))[0])
                         for k in range(2)])
    other = np.stack([envs.observe(env.reset(seed=evaluation.episode_seed(4, k))[0])
                      for k in range(2)])
    env.close()
    np.testing.assert_allclose(first_obs[0], expected, rtol=0, atol=1e-6)
    # The object and goal positions (not the gripper's) depend on the seed.
    assert np.abs(first_obs[0] - other).max() > 1e-3


def test_walker_loader_rejects_a_wrong_checksum(walker_dir, tmp_path):
    shutil.copy(walker_dir / "walker.pt", tmp_path / "walker.pt")
    with open(tmp_path / "walker.pt", "ab") as f:
        f.write(b"\0")
    with pytest.raises(data.DatasetError, match="sha256"):
        data.load_official("walker", data_dir=tmp_path)


def test_bc_on_walker_beats_a_random_policy(walker_dir):
    demos = data.load_official("walker", data_dir=walker_dir)
    assert demos.obs.shape[1] == 17 and demos.actions.shape[1] == 6
    policy, _ = train_policy(demos, 1500, 1e-3, width=256, depth=2, seed=1, progress=False)
    bc = evaluation.evaluate_task(policy.act, "walker", 3, seed=1)
    rng = np.random.default_rng(0)
    random = evaluation.evaluate_task(lambda o: rng.uniform(-1, 1, (len(o), 6)), "walker", 3,
                                    seed=1)
    assert bc.mean_return > random.mean_return + 500, (bc.returns, random.returns)


@pytest.mark.parametrize("argv, message", [
    (["reproduce", "benchmark", "--task", "cartpole"], "unknown benchmark task 'cartpole'"),
    (["reproduce", "benchmark", "--task", "hand_rotate"], "no expert"),
    (["reproduce", "benchmark", "--method", "gail"], "unknown method 'gail'"),
    (["reproduce", "maze", "--task", "maze"], "'benchmark' and 'benchmark_v1' experiments only"),
])
def test_cli_rejects_unknown_tasks_and_methods(argv, message, capsys, tmp_path):
    with pytest.raises(SystemExit) as exit_info:
        cli.main(argv + ["--budget", "smoke", "--results-dir", str(tmp_path)])
    assert exit_info.value.code == 2
    assert message in capsys.readouterr().err
    assert not list(tmp_path.iterdir())  # nothing written


def test_method_aliases():
    assert registry.resolve(["walker"], ["dbc", "IBC", "Diffusion Policy"]) == (
        ["walker"], ["DBC", "Implicit BC", "Diffusion Policy"])


def test_benchmark_cells_run_alone_and_merge(walker_dir, tmp_path, monkeypatch):
    """Two (task, method) cells run one after the other end up in one stored table."""
    monkeypatch.setenv("DBC_LITE_DATA_DIR", str(walker_dir))
    reproduction.reproduce("benchmark", "smoke", tmp_path, progress=False, tasks=["walker"],
                      methods=["bc"])
    csv_path, json_path = reproduction.reproduce("benchmark", "smoke", tmp_path, progress=False,
                                            tasks=["walker"], methods=["dp"])
    df, meta = results.load_stored("benchmark", "smoke", tmp_path)
    # these cells still make the stored numbers
    smoke_references.check_reference("benchmark", df, meta["loss_traces"])
    assert sorted(meta["completed"]) == [["walker", "BC"], ["walker", "Diffusion Policy"]]
    assert set(df.method) == {"BC", "Diffusion Policy"}
    assert np.isfinite(df[df.metric == "return"].value).all()
    table = table1.table1(df)
    assert list(table.index) == ["BC", "Diffusion Policy"]
    assert table.loc["BC", ("walker", "paper")] == "7067 ± 23"


def test_inference_table_puts_the_paper_ratios_beside_ours():
    rows = [["inference", "maze", m, "", 1, "episodes_per_second", v]
            for m, v in (("BC", 30.0), ("Implicit BC", 10.0), ("Diffusion Policy", 2.0),
                         ("DBC", 30.0))]
    rows += [["inference", "maze", "DBC / Implicit BC", "", 1, "episodes_per_second_ratio", 3.0],
             ["inference", "maze", "DBC / Diffusion Policy", "", 1,
              "episodes_per_second_ratio", 15.0]]
    table = table1.inference_table(pd.DataFrame(rows, columns=COLUMNS))
    theirs = table["episodes/s (paper, RTX 3080 Ti)"]
    assert theirs["DBC / Implicit BC"] == pytest.approx(3.1, abs=0.01)
    assert theirs["DBC / Diffusion Policy"] == pytest.approx(22.31, abs=0.01)
    assert table.loc["DBC", "episodes/s (ours)"] == 30.0


def test_table1_claims_decide_the_papers_orderings_by_the_rule():
    # MAZE: the paper has DBC 86.99 > BC 79.35 and DBC > Diffusion Policy 73.34.
    values = {"DBC": [90.0, 92.0, 94.0], "BC": [95.0, 96.0, 97.0],
              "Diffusion Policy": [91.0, 92.0, 93.0]}
    rows = [["benchmark", "maze", m, "", seed, "success_rate", v]
            for m, vs in values.items() for seed, v in enumerate(vs, 1)]
    claims = table1.table1_claims(pd.DataFrame(rows, columns=COLUMNS)).set_index(
        "the paper's claim")
    # DBC − BC is −5, −4, −3 on seeds 1-3: −4 ± t(0.975, 2) · 1/√3, below 0.
    assert claims.loc["DBC > BC", "verdict"] == "contradicted"
    assert claims.loc["DBC > BC", "95% interval"] == "[-6.5, -1.5]"
    # DBC − Diffusion Policy is −1, 0, +1: the interval straddles 0.
    assert claims.loc["DBC > Diffusion Policy", "verdict"] == "inconclusive"
    assert (claims["seeds"] == 3).all()
    assert "Implicit BC" not in " ".join(claims.index)  # not run, not claimed


def test_plot_table1_draws_a_panel_per_task_and_the_papers_values():
    import matplotlib

    matplotlib.use("Agg")
    from dbc_book import paper_numbers, plotting
    rows = [["benchmark", t, m, "", s, metric, v]
            for t, metric, v in (("maze", "success_rate", 90.0), ("walker", "return", 5000.0))
            for m in ("BC", "DBC") for s in (1, 2)]
    fig = plotting.plot_table1(pd.DataFrame(rows, columns=COLUMNS), paper_numbers.TABLE1,
                               list(registry.METHODS), ["maze", "walker"],
                               {"maze": "success_rate", "walker": "return"})
    maze_ax, walker_ax = fig.axes
    heights = [p.get_height() for p in maze_ax.patches]
    assert heights[0] == 90.0 and heights[3] == 90.0  # BC and DBC; IBC and DP not run
    diamonds = walker_ax.lines[-1].get_ydata()
    assert list(diamonds) == [paper_numbers.TABLE1[(m, "walker")][0] for m in registry.METHODS]


def test_cells_finishing_together_keep_each_others_rows(tmp_path, monkeypatch, official_dir):
    """Three cells reproduced at once into one folder: each waits for the others' writes,
    in the pre-flight read as in the merge, and the stored result has all three."""
    import os
    import threading
    import time

    real_read = results.read_pair

    def fake_run(name, budget, progress, tasks, methods, *args, **kwargs):  # no training
        rows = [["benchmark", t, m, "", 1, "success_rate", 50.0] for t in tasks for m in methods]
        config = results.get_experiment(name).config.from_budget(budget)
        provenance = {"config_hash": results.config_hash(config), "wall_seconds": 0.0,
                      "completed": [[t, m] for t in tasks for m in methods],
                      "runs": [{"task": tasks[0], "method": methods[0], "seed": 1}]}
        return pd.DataFrame(rows, columns=COLUMNS), provenance

    def slow_read(*args, **kwargs):  # widen the read-merge-write window
        stored = real_read(*args, **kwargs)
        time.sleep(0.3)
        return stored

    real_replace = os.replace

    def slow_replace(src, dst):  # and the window between a pair's CSV and its JSON
        real_replace(src, dst)
        if str(dst).endswith(".csv"):
            time.sleep(0.3)

    monkeypatch.setenv("DBC_LITE_DATA_DIR", str(official_dir))  # the pre-flight checks them
    monkeypatch.setattr(results, "run", fake_run)
    monkeypatch.setattr(results, "read_pair", slow_read)
    monkeypatch.setattr(os, "replace", slow_replace)
    cells = [("maze", "bc"), ("walker", "dbc"), ("fetch_push", "dp")]
    threads = [threading.Thread(target=reproduction.reproduce,
                                args=("benchmark", "smoke", tmp_path, False, [t], [m]))
               for t, m in cells]
    for thread in threads:  # each starts while the one before writes
        thread.start()
        time.sleep(0.1)
    for thread in threads:
        thread.join()
    df, meta = real_read(*results.stored_paths("benchmark", "smoke", tmp_path))
    assert sorted(map(tuple, meta["completed"])) == sorted(
        [("fetch_push", "Diffusion Policy"), ("maze", "BC"), ("walker", "DBC")])
    assert len(df) == 3
