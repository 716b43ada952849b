"""The experiments that pair DBC with BC (:mod:`dbc_book.experiments.paired_studies`): the 10-seed
MAZE comparison is Table 1's MAZE cell with more seeds, the budget study really multiplies
the steps, the data-size study really trains the diffusion model and both policies on the
first episodes, every pair shares its seed and evaluation, points run alone merge into one
stored result, and bad input is refused before any training."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from dbc_book import smoke_references, registry, stats, reproduction, results
from dbc_book.__main__ import main
from dbc_book.budget import get_budget
from dbc_book.experiments import differences, paired_studies
from dbc_book.experiments.base import COLUMNS
from dbc_lite.guides import DiffusionGuide
from dbc_lite.validate import InputError

SMOKE = get_budget("smoke")
KEY = ["task", "method", "seed", "metric"]


@pytest.fixture(autouse=True)
def _datasets(official_dir, monkeypatch):
    monkeypatch.setenv("DBC_LITE_DATA_DIR", str(official_dir))


def _reference(name: str) -> pd.DataFrame:
    return results.read_pair(*results.stored_paths(name, results.REFERENCE_BUDGET))[0]


def _numbers(df: pd.DataFrame, metrics=("success_rate", "mean_episode_length")):
    rows = df[df.method.isin(paired_studies.PAIR) & df.metric.isin(metrics)]
    return rows[KEY + ["value"]].sort_values(KEY).reset_index(drop=True)


# ------------------------------------------------- the same cell as Table 1's


def test_maze_power_is_table1s_maze_cell():
    """Its smoke reference holds the numbers (and variant) of the benchmark's MAZE BC and
    DBC rows: the same train functions, sizes, demonstrations and evaluation."""
    ours, bench = _reference("maze_power"), _reference("benchmark")
    bench = bench[bench.task == "maze"]
    pd.testing.assert_frame_equal(_numbers(ours), _numbers(bench))
    assert set(ours.variant) == set(bench[bench.method.isin(paired_studies.PAIR)].variant)


@pytest.mark.parametrize("name,variant", [("budget_study", "1x steps"),
                                          ("data_size", "100 episodes")])
def test_the_studies_table1_point_repeats_maze_power(name, variant):
    ref = _reference(name)
    pd.testing.assert_frame_equal(_numbers(ref[ref.variant == variant]),
                                  _numbers(_reference("maze_power")))


def test_stored_book_runs_agree_with_table1s_cell_on_their_common_seeds():
    """Once both are stored at the book budget, maze_power's seeds 1-5 are Table 1's MAZE
    runs again, number for number (until then there is nothing to compare)."""
    ours, bench = (results.load_stored(n, "book") for n in ("maze_power", "benchmark"))
    if ours is None or bench is None or not {("maze", "BC"), ("maze", "DBC")} <= {
            tuple(c) for c in bench[1].get("completed", [])}:
        return
    table1 = bench[0][bench[0].task == "maze"]
    common = ours[0][ours[0].seed.isin(set(table1.seed))]
    pd.testing.assert_frame_equal(_numbers(common), _numbers(table1))


def test_seeds_per_budget():
    book = get_budget("book")
    assert paired_studies.MazePowerConfig.from_budget(book).seeds == tuple(range(1, 11))
    assert paired_studies.BudgetStudyConfig.from_budget(book).seeds == (1, 2, 3, 4, 5)
    # 10 seeds at the budget study's points whose 5-seed interval straddled 0
    assert {p.name: p.seeds for p in paired_studies.BudgetStudyConfig.from_budget(book).points()} == {
        "1x": (1, 2, 3, 4, 5), "2x": tuple(range(1, 11)), "4x": tuple(range(1, 11))}
    assert {p.seeds for p in paired_studies.BudgetStudyConfig.from_budget(SMOKE).points()} == {
        SMOKE.seeds}
    sizes = paired_studies.DataSizeConfig.from_budget(book)
    assert sizes.maze_seeds == tuple(range(1, 11)) and sizes.fetch_seeds == (1, 2, 3, 4, 5)
    assert sizes.fetch.id == "fetch_pick" and sizes.fetch.rules.name == "authors"
    smoke = paired_studies.DataSizeConfig.from_budget(SMOKE)
    assert smoke.maze_seeds is None and smoke.seeds == SMOKE.seeds  # the budget's


# ------------------------------------------------------------- what trains


@pytest.fixture
def spies(monkeypatch):
    """Record what every policy, diffusion model and evaluation of a run gets; train two
    steps only and skip the rollouts (these tests are about what is trained on)."""
    calls = {"policy": [], "ddpm": [], "eval": []}
    real_train, real_fit = registry.train_policy, DiffusionGuide.fit

    def train_policy(demos, steps, lr, **kw):
        calls["policy"].append({"dbc": kw.get("guide") is not None, "steps": steps,
                                "seed": kw["seed"], "obs": demos.obs,
                                "episodes": demos.n_episodes})
        return real_train(demos, 2, lr, **kw)

    def fit(self, states, actions, steps, lr, batch_size, seed, progress=False):
        calls["ddpm"].append({"steps": steps, "pairs": len(states), "seed": seed})
        return real_fit(self, states, actions, 2, lr, batch_size, seed, progress)

    def evaluate_method(model, task, n_episodes, seed):
        calls["eval"].append((task.id, n_episodes, seed))
        return {"success_rate": 50.0, "episodes_per_second": 1.0, "mean_episode_length": 9.0,
                "eval_seconds": 0.0}

    monkeypatch.setattr(registry, "train_policy", train_policy)
    monkeypatch.setattr(DiffusionGuide, "fit", fit)
    monkeypatch.setattr(registry, "evaluate_method", evaluate_method)
    return calls


def test_the_budget_study_multiplies_the_steps_and_pairs_by_seed(spies):
    config = paired_studies.BudgetStudyConfig(SMOKE, factors=(1, 3), seeds=(4, 7))
    df, _ = paired_studies.run_budget_study(config, progress=False)
    steps, dm_steps = SMOKE.benchmark.steps, SMOKE.benchmark.dm_steps
    runs = [(k, seed) for k in (1, 3) for seed in (4, 7)]
    # Per point and seed: BC, then DBC (its diffusion model first), from the same seed.
    assert [(c["dbc"], c["steps"], c["seed"]) for c in spies["policy"]] == [
        (dbc, k * steps, seed) for k, seed in runs for dbc in (False, True)]
    assert [(c["steps"], c["seed"]) for c in spies["ddpm"]] == [
        (k * dm_steps, seed) for k, seed in runs]
    episodes = SMOKE.benchmark.eval_episodes  # Table 1's MAZE cell's
    assert spies["eval"] == [("maze", episodes, seed) for _, seed in runs for _ in range(2)]
    recorded = df[df.metric == "policy_steps"].groupby("variant").value.unique()
    assert {v: list(x) for v, x in recorded.items()} == {"1x steps": [steps],
                                                         "3x steps": [3 * steps]}
    assert set(df[df.metric == "dm_steps"].method) == {"DBC"}  # BC fits no DDPM


def test_scaled_budget_multiplies_the_benchmark_steps_or_the_tasks_epochs():
    book = get_budget("book")
    scaled = paired_studies.scaled_budget(book, "maze", 4)
    assert (scaled.benchmark.steps, scaled.benchmark.dm_steps) == (
        4 * book.benchmark.steps, 4 * book.benchmark.dm_steps)
    assert scaled.benchmark.lr == book.benchmark.lr and scaled.seeds == book.seeds
    paper = get_budget("paper")  # the authors' epochs per task
    maze = registry.TASKS["maze"]
    one, two = (registry.Training.of(maze, paired_studies.scaled_budget(paper, "maze", k))
                for k in (1, 2))
    assert (two.steps, two.dm_steps) == (2 * one.steps, 2 * one.dm_steps)
    assert (two.lr, two.lam, two.policy) == (one.lr, one.lam, one.policy)
    pick = registry.TASKS["fetch_pick"]  # another task's settings stay
    assert registry.Training.of(pick, paired_studies.scaled_budget(paper, "maze", 2)) == \
        registry.Training.of(pick, paper)


def test_the_data_size_study_trains_the_ddpm_and_policies_on_the_first_episodes(spies):
    config = paired_studies.DataSizeConfig(SMOKE, maze_episodes=(10, 25), fetch_shares=(0.5,),
                                  maze_seeds=(2,), fetch_seeds=(3,))
    df, _ = paired_studies.run_data_size(config, progress=False)
    maze = config.maze.load_demonstrations(SMOKE)
    fetch = paired_studies.point_demonstrations(paired_studies.Point("all", config.fetch, "", (3,), SMOKE))
    within = int((fetch.episode_ends <= 0.5 * len(fetch)).sum())
    expected = [(10, maze.episode_ends[9], maze, 2), (25, maze.episode_ends[24], maze, 2),
                (within, fetch.episode_ends[within - 1], fetch, 3)]
    assert 1 <= within < fetch.n_episodes
    policy, ddpm = spies["policy"], spies["ddpm"]
    assert len(policy) == 6 and len(ddpm) == 3
    for k, (n, pairs, full, seed) in enumerate(expected):
        for call in policy[2 * k:2 * k + 2]:  # BC and DBC: the same first n episodes
            assert call["episodes"] == n and call["seed"] == seed
            np.testing.assert_array_equal(call["obs"], full.obs[:pairs])
        assert ddpm[k]["pairs"] == pairs and ddpm[k]["seed"] == seed  # the same data
    rows = df[df.metric == "demo_pairs"]
    assert list(rows.value) == [float(p) for _, p, _, _ in expected for _ in range(2)]


def test_first_episodes():
    maze = registry.TASKS["maze"].under("authors").load_demonstrations(SMOKE)
    head = maze.first(3)
    assert head.n_episodes == 3 and len(head) == maze.episode_ends[2]
    np.testing.assert_array_equal(head.actions, maze.actions[:maze.episode_ends[2]])
    assert maze.first(maze.n_episodes).n_episodes == maze.n_episodes
    for bad in (0, maze.n_episodes + 1, 2.5, True):
        with pytest.raises(InputError, match="n_episodes"):
            maze.first(bad)


# ------------------------------------------------------------- bad input


@pytest.mark.parametrize("make,name", [
    (lambda: paired_studies.BudgetStudyConfig(SMOKE, factors=(0, 2)), "factors"),
    (lambda: paired_studies.BudgetStudyConfig(SMOKE, factors=(2, 2)), "factors"),
    (lambda: paired_studies.BudgetStudyConfig(SMOKE, factors=(1.5,)), "factors"),
    (lambda: paired_studies.BudgetStudyConfig(SMOKE, factor_seeds={3: (1, 2)}), "factor_seeds"),
    (lambda: paired_studies.BudgetStudyConfig(SMOKE, factor_seeds={2: (1, 1)}), "factor_seeds"),
    (lambda: paired_studies.MazePowerConfig(SMOKE, seeds=()), "seeds"),
    (lambda: paired_studies.MazePowerConfig(SMOKE, seeds=(1, 1)), "seeds"),
    (lambda: paired_studies.DataSizeConfig(SMOKE, maze_episodes=(0,)), "maze_episodes"),
    (lambda: paired_studies.DataSizeConfig(SMOKE, fetch_shares=(0.0, 1.0)), "fetch_shares"),
    (lambda: paired_studies.DataSizeConfig(SMOKE, fetch_shares=(1.5,)), "fetch_shares"),
    (lambda: paired_studies.DataSizeConfig(SMOKE, fetch_seeds=(-1,)), "fetch_seeds"),
    (lambda: paired_studies.scaled_budget(SMOKE, "maze", 0), "factor"),
])
def test_bad_configurations_are_refused(make, name):
    with pytest.raises(InputError, match=name) as info:
        make()
    assert "\n" not in str(info.value)


def test_a_size_the_data_cannot_give_fails_before_any_training(spies):
    config = paired_studies.DataSizeConfig(SMOKE, maze_episodes=(10, 500))
    with pytest.raises(InputError, match="n_episodes must be an integer from 1 to 100"):
        paired_studies.run_data_size(config, progress=False)
    assert not spies["policy"] and not spies["ddpm"]


@pytest.mark.parametrize("argv,names", [
    (["reproduce", "budget_study", "--point", "3x"], ["unknown point '3x'", "'4x'"]),
    (["reproduce", "data_size", "--point", "maze:11"], ["maze:11", "maze:10"]),
    (["reproduce", "maze", "--point", "1x"], ["--point applies", "budget_study"]),
    (["reproduce", "budget_study", "--task", "maze"], ["--task and --method"]),
])
def test_cli_refuses_bad_points(argv, names, capsys, tmp_path, monkeypatch):
    monkeypatch.setattr(paired_studies, "train_pair", lambda *a, **k: pytest.fail("it trained"))
    with pytest.raises(SystemExit) as info:
        main(argv + ["--budget", "smoke", "--results-dir", str(tmp_path)])
    err = capsys.readouterr().err
    assert info.value.code == 2 and len(err.strip().splitlines()) == 1, err
    for name in names:
        assert name in err, err
    assert not list(tmp_path.glob("*.csv"))


# ------------------------------------------------- one point at a time


def _fake_pair(rec, point, seed, demos, progress=False):
    for method in paired_studies.PAIR:  # one row per method, no training
        rec.add(point.task.id, method, point.variant, seed,
                {"success_rate": 50.0 + seed + (method == "DBC")})
        rec.run(task=point.task.id, method=method, variant=point.variant, seed=seed)


def test_points_run_alone_merge_into_one_stored_result(tmp_path, monkeypatch):
    monkeypatch.setattr(paired_studies, "train_pair", _fake_pair)
    for points in (["4x"], ["1x"], ["1x"]):  # the second "1x" replaces the first's rows
        reproduction.reproduce("budget_study", "smoke", tmp_path, progress=False, points=points)
    df, meta = results.load_stored("budget_study", "smoke", tmp_path)
    assert sorted(meta["completed"]) == [["maze", "1x steps"], ["maze", "4x steps"]]
    assert sorted(df.variant) == sorted(["1x steps", "4x steps"] * 2 * len(SMOKE.seeds))
    assert len(meta["runs"]) == 2 * 2 * len(SMOKE.seeds)
    reproduction.reproduce("budget_study", "smoke", tmp_path, progress=False)  # a full run
    df, meta = results.load_stored("budget_study", "smoke", tmp_path)
    assert sorted(meta["completed"]) == [["maze", f"{k}x steps"] for k in (1, 2, 4)]
    assert len(df) == 3 * 2 * len(SMOKE.seeds)


@pytest.mark.parametrize("how", ["its point hash", "no point hashes"])
def test_a_point_does_not_merge_where_a_kept_points_settings_changed(how, tmp_path,
                                                                     monkeypatch):
    """Another configuration's result takes a point's rows only where every point it keeps
    has the code's point hash: else those rows would stand beside rows of other settings."""
    monkeypatch.setattr(paired_studies, "train_pair", _fake_pair)
    reproduction.reproduce("budget_study", "smoke", tmp_path, progress=False, points=["4x"])
    json_path = results.stored_paths("budget_study", "smoke", tmp_path)[1]
    meta = json.loads(json_path.read_text())
    meta["config_hash"] = "0" * 16
    if how == "its point hash":
        meta["point_hashes"]["4x"] = "0" * 16
    else:
        del meta["point_hashes"]
    json_path.write_text(json.dumps(meta))
    with pytest.raises(results.StoredResultError, match="4x steps"):
        reproduction.reproduce("budget_study", "smoke", tmp_path, progress=False, points=["1x"])


def test_a_point_whose_settings_changed_reruns_alone_beside_the_kept_points(tmp_path,
                                                                           monkeypatch):
    """A new point (here 8x) changes the configuration's hash but not the kept points':
    it runs alone, the stored 1x and 4x rows stay, and the result is the new
    configuration's, as check-results sees it."""
    monkeypatch.setattr(paired_studies, "train_pair", _fake_pair)
    for point in ("1x", "4x"):
        reproduction.reproduce("budget_study", "smoke", tmp_path, progress=False, points=[point])
    before, old = results.load_stored("budget_study", "smoke", tmp_path)
    wider = paired_studies.BudgetStudyConfig(SMOKE, factors=(1, 2, 4, 8))
    monkeypatch.setattr(paired_studies.BudgetStudyConfig, "from_budget", classmethod(lambda c, b: wider))
    assert results.config_hash(wider) != old["config_hash"]
    reproduction.reproduce("budget_study", "smoke", tmp_path, progress=False, points=["8x"])
    df, meta = results.load_stored("budget_study", "smoke", tmp_path)
    assert sorted(meta["completed"]) == [["maze", f"{k}x steps"] for k in (1, 4, 8)]
    kept = df[df.variant != "8x steps"].reset_index(drop=True)
    pd.testing.assert_frame_equal(kept, before.reset_index(drop=True))
    assert meta["config_hash"] == results.config_hash(wider)
    assert meta["point_hashes"] == results.point_hashes(wider)
    assert [p for p in reproduction.check_results(tmp_path) if "budget_study" in p] == []


def test_a_points_smoke_run_is_compared_with_that_points_reference_rows():
    ref = _reference("budget_study")
    point = ref[ref.variant == "2x steps"]
    assert smoke_references.reference_differences("budget_study", point) == []
    changed = point.copy()
    changed.loc[changed.metric == "success_rate", "value"] += 10.0
    assert len(smoke_references.reference_differences("budget_study", changed)) == 2


# ------------------------------------------------- differences and claims


def _study(differences: dict[str, list[float]], x: dict[str, int]) -> pd.DataFrame:
    rows = []
    for variant, diffs in differences.items():
        for seed, d in enumerate(diffs, 1):
            for method, value in (("BC", 80.0 + seed), ("DBC", 80.0 + seed + d)):
                rows += [["budget_study", "maze", method, variant, seed, "success_rate", value],
                         ["budget_study", "maze", method, variant, seed, "policy_steps",
                          x[variant]]]
            rows.append(["budget_study", "maze", "DBC", variant, seed, "dm_steps", x[variant]])
    return pd.DataFrame(rows, columns=COLUMNS)


def test_difference_curve_and_claims_decide_each_point_by_the_rule():
    diffs = {"1x steps": [-1.0, 0.0, 1.0, 2.0, -2.0], "2x steps": [3.0, 4.0, 5.0, 2.0, 6.0]}
    df = _study(diffs, {"1x steps": 100, "2x steps": 200})
    curve = differences.difference_curve(df, "policy_steps")
    claims = paired_studies.budget_claims(df)
    for k, (variant, d) in enumerate(diffs.items()):
        dbc = stats.seed_values(df, method="DBC", variant=variant)
        bc = stats.seed_values(df, method="BC", variant=variant)
        expected = stats.decide(dbc, bc)
        assert curve.loc[k, "x"] == (k + 1) * 100
        assert (curve.loc[k, "low"], curve.loc[k, "high"]) == (expected.low, expected.high)
        assert curve.loc[k, "difference"] == pytest.approx(np.mean(d))
        assert claims.loc[k, "verdict"] == curve.loc[k, "verdict"] == expected.verdict
    assert list(curve.verdict) == ["inconclusive", "reproduced"]
    assert claims.loc[1, "the paper's claim"] == \
        "DBC > BC at 2x the steps (200 policy, 200 diffusion-model)"


def test_points_stored_out_of_order_read_from_the_shortest_to_the_longest():
    # points are stored one at a time, in the order they were run (here 4x before 1x)
    diffs = {"4x steps": [3.0, 4.0, 5.0], "1x steps": [-1.0, 0.0, 1.0], "2x steps": [1.0] * 3}
    df = _study(diffs, {"4x steps": 400, "1x steps": 100, "2x steps": 200})
    assert list(differences.difference_curve(df, "policy_steps").x) == [100, 200, 400]
    assert list(paired_studies.budget_claims(df).point) == ["1x steps", "2x steps", "4x steps"]


def test_plot_paired_differences_draws_each_interval_and_the_zero_line():
    import matplotlib

    matplotlib.use("Agg")
    from dbc_book import plotting

    df = _study({"1x steps": [1.0, 2.0, 3.0], "4x steps": [-3.0, -2.0, -1.0]},
                {"1x steps": 100, "4x steps": 400})
    curve = differences.difference_curve(df, "policy_steps")
    ax = plotting.plot_paired_differences(curve, xlabel="policy steps")
    bars = ax.containers[0].lines[2][0].get_segments()  # the vertical interval lines
    assert [tuple(np.round(s[:, 1], 6)) for s in bars] == [
        (round(lo, 6), round(hi, 6)) for lo, hi in zip(curve.low, curve.high)]
    assert any(list(line.get_ydata()) == [0.0, 0.0] for line in ax.lines)  # zero line
    assert ax.get_xlabel() == "policy steps" and "DBC − BC" in ax.get_ylabel()
    assert [t.get_text().split("\n")[0] for t in ax.texts] == list(curve.verdict)
