"""The results store: configuration hashes, stored pairs that verify themselves,
check-results, restricted runs, smoke references, and the command line."""

from __future__ import annotations

import hashlib
import json
import re
import shutil
import subprocess
import sys
from dataclasses import replace

import pandas as pd
import pytest

import dbc_lite
from dbc_book import loss_traces, smoke_references, reproduction, results
from dbc_book.__main__ import main
from dbc_book.budget import BUDGETS, get_budget
from dbc_book.experiments import EXPERIMENTS, maze
from dbc_book.experiments.base import COLUMNS

KNOWN = str(sorted(EXPERIMENTS))  # "['maze', ...]"
PROVENANCE_KEYS = {"config", "config_hash", "budget", "seeds", "dbc_lite_version",
                   "git_commit", "date", "machine", "wall_seconds", "runs", "csv_sha256",
                   "csv_rows"}


def maze_config(budget_name="smoke"):
    return maze.MazeConfig.from_budget(get_budget(budget_name))


# -------------------------------------------------------------------- config hash


def test_config_hash_is_the_canonical_json_sha256():
    config = {"b": [1, 2], "a": {"y": 1.5, "x": "s"}}
    canonical = '{"a": {"x": "s", "y": 1.5}, "b": [1, 2]}'
    assert results.config_hash(config) == hashlib.sha256(canonical.encode()).hexdigest()[:16]


def test_config_hash_is_stable_and_changes_with_the_config():
    config = maze_config()
    h = results.config_hash(config)
    assert len(h) == 16 and all(c in "0123456789abcdef" for c in h)
    # Same content, freshly built: same hash; the dataclass hashes as its JSON.
    assert results.config_hash(maze_config()) == h
    assert results.config_hash(results.config_dict(config)) == h
    # Any change of a number that determines the results changes it.
    runs = (config.runs[0], replace(config.runs[1], lam=6.0), config.runs[2])
    assert results.config_hash(replace(config, runs=runs)) != h
    budget = replace(config.budget, policy_steps=config.budget.policy_steps + 1)
    assert results.config_hash(replace(config, budget=budget)) != h
    hashes = {results.config_hash(maze.MazeConfig.from_budget(b)) for b in BUDGETS.values()}
    assert len(hashes) == len(BUDGETS)


def test_maze_config_records_the_budget_and_sizes():
    b = get_budget("book")
    config = results.config_dict(maze.MazeConfig.from_budget(b))
    assert config["budget"] == b.to_dict()
    assert config["policy"] == {"width": 256, "depth": 3}
    assert config["dm"] == {"width": 128, "depth": 4}
    assert [r["lam"] for r in config["runs"]] == [0.0, 5.0, 30.0]
    json.dumps(config)  # serializable


def test_config_records_the_expert_gains_that_run():
    from dbc_book.experiments import generalization

    config = generalization.GeneralizationConfig.from_budget(get_budget("smoke"))
    expert = config.expert()
    assert (expert.kp, expert.kd) == (config.expert_kp, config.expert_kd)
    changed = replace(config, expert_kp=5.0)
    assert changed.expert().kp == 5.0
    assert results.config_hash(changed) != results.config_hash(config)


def test_get_experiment_unknown():
    assert "maze" in EXPERIMENTS
    with pytest.raises(ValueError, match=re.escape(f"unknown experiment 'nope'; known: {KNOWN}")):
        results.get_experiment("nope")
    with pytest.raises(ValueError, match="unknown data source 'x'"):
        maze.maze_demonstrations(get_budget("smoke"), "x")


# ------------------------------------------------------------------ stored results


def _write_stored(directory, budget_name, config_hash):
    df = pd.DataFrame([["maze", "maze", "BC", "ours data", 1, "success_rate", 50.0]],
                      columns=COLUMNS)
    return results.write_pair("maze", budget_name, df, {"config_hash": config_hash},
                              directory)


def test_load_stored_checks_the_config_hash(tmp_path):
    assert results.load_stored("maze", "smoke", directory=tmp_path) is None  # absent
    good = results.config_hash(maze_config())
    _write_stored(tmp_path, "smoke", "0123456789abcdef")
    assert results.load_stored("maze", "smoke", directory=tmp_path) is None
    _write_stored(tmp_path, "smoke", good)
    df, provenance = results.load_stored("maze", "smoke", directory=tmp_path)
    assert list(df.columns) == COLUMNS
    assert provenance["config_hash"] == good and provenance["csv_rows"] == 1
    # A stored result of one budget is not valid for another.
    assert results.load_stored("maze", "book", directory=tmp_path) is None


def test_load_stored_refuses_half_a_pair_or_an_edited_csv(tmp_path):
    csv_path, json_path = _write_stored(tmp_path, "smoke", results.config_hash(maze_config()))
    csv_path.write_text(csv_path.read_text().replace("50.0", "60.0"))
    with pytest.raises(results.StoredResultError, match="sha256"):
        results.load_stored("maze", "smoke", directory=tmp_path)
    csv_path.unlink()
    with pytest.raises(results.StoredResultError, match="missing"):
        results.load_stored("maze", "smoke", directory=tmp_path)


def test_results_dir_env(monkeypatch, tmp_path):
    monkeypatch.delenv(results.RESULTS_ENV, raising=False)
    assert results.results_dir() == results.REPO_ROOT / "results"
    monkeypatch.setenv(results.RESULTS_ENV, str(tmp_path))
    assert results.results_dir() == tmp_path


# ------------------------------------------------------------------ check-results


def test_check_results_passes_on_the_stored_results(capsys):
    """Every committed result verifies: its configuration hash is the code's, its CSV is
    the one its JSON records, and its smoke reference is the stored one."""
    assert main(["check-results"]) == 0, capsys.readouterr().err
    assert "verifies" in capsys.readouterr().out


def _corrupt(directory, how):
    csv_path, json_path = results.stored_paths("lambda", "book", directory)
    if how == "deleted row":
        lines = csv_path.read_text().splitlines(keepends=True)
        csv_path.write_text("".join(lines[:5] + lines[6:]))
    elif how == "edited value":
        csv_path.write_text(csv_path.read_text().replace(",success_rate,9", ",success_rate,8", 1))
    elif how == "edited hash":
        meta = json.loads(json_path.read_text())
        meta["csv_sha256"] = "0" * 64
        json_path.write_text(json.dumps(meta))
    elif how == "missing csv":
        csv_path.unlink()
    elif how == "stale config":
        meta = json.loads(json_path.read_text())
        meta["config_hash"] = "0123456789abcdef"
        json_path.write_text(json.dumps(meta))
    return json_path


@pytest.mark.parametrize("how", ["deleted row", "edited value", "edited hash", "missing csv",
                                 "stale config"])
def test_check_results_fails_naming_the_file_and_the_fix(tmp_path, capsys, how):
    shutil.copytree(results.results_dir(), tmp_path / "results")
    json_path = _corrupt(tmp_path / "results", how)
    assert main(["check-results", "--results-dir", str(tmp_path / "results")]) == 1
    err = capsys.readouterr().err
    assert json_path.stem in err and "python -m dbc_book reproduce lambda --budget book" in err
    assert len(err.strip().splitlines()) == 1  # only the corrupted result


def test_check_results_fails_where_a_points_hash_is_not_the_codes(tmp_path, capsys):
    """The per-point hashes a study's result records (what lets a point rerun alone with
    new settings) must be the code's, as its configuration hash must."""
    shutil.copytree(results.results_dir(), tmp_path / "results")
    json_path = results.stored_paths("budget_study", "book", tmp_path / "results")[1]
    meta = json.loads(json_path.read_text())
    meta["point_hashes"]["2x"] = "0" * 16
    json_path.write_text(json.dumps(meta))
    assert main(["check-results", "--results-dir", str(tmp_path / "results")]) == 1
    err = capsys.readouterr().err
    assert "budget_study-book.json" in err and "point hashes" in err
    assert len(err.strip().splitlines()) == 1


def test_regenerated_smoke_reference_makes_its_book_result_fail(tmp_path, capsys):
    """A smoke reference regenerated after a numbers-changing code edit no longer matches
    the numbers hash its book result recorded: that result must be rerun too."""
    directory = tmp_path / "results"
    shutil.copytree(results.results_dir(), directory)
    df, meta = results.read_pair(*results.stored_paths("lambda", "smoke", directory))
    df.loc[df.metric == "success_rate", "value"] += 10.0  # other numbers, same code hash
    meta.pop("replaces", None)  # regenerated, not repinned: it replaces no reference
    results.write_pair("lambda", "smoke", df, meta, directory)
    assert main(["check-results", "--results-dir", str(directory)]) == 1
    err = capsys.readouterr().err
    assert "lambda-book.json" in err and "smoke reference" in err


def test_reference_differences_name_the_rows_that_changed():
    df, _ = results.read_pair(*results.stored_paths("lambda", "smoke"))
    assert smoke_references.reference_differences("lambda", df) == []
    timing = df.assign(value=df.value.where(df.metric != "train_seconds", 1e6))
    assert smoke_references.reference_differences("lambda", timing) == []  # timings are not compared
    changed = df.copy()
    changed.loc[changed.index[0], "value"] += 10.0
    diff = smoke_references.reference_differences("lambda", changed)
    assert len(diff) == 1 and "'metric': 'success_rate'" in diff[0]
    with pytest.raises(smoke_references.ReferenceMismatch, match="reproduce lambda --budget smoke"):
        smoke_references.check_reference("lambda", changed, [])  # no losses to tell rounding by


# ------------------------------------------------------------------ restricted runs


def test_restricted_run_refuses_to_drop_stale_cells(tmp_path):
    df = pd.DataFrame([["benchmark", "maze", "BC", "", 1, "success_rate", 50.0]],
                      columns=COLUMNS)
    stale = {"config_hash": "0123456789abcdef", "completed": [["maze", "BC"]], "runs": []}
    csv_path, json_path = results.write_pair("benchmark", "smoke", df, stale, tmp_path)
    before = csv_path.read_bytes(), json_path.read_bytes()
    with pytest.raises(results.StoredResultError, match=re.escape("[['maze', 'BC']]")):
        reproduction.reproduce("benchmark", "smoke", tmp_path, progress=False,
                          tasks=["fetch_push"], methods=["bc"])
    assert (csv_path.read_bytes(), json_path.read_bytes()) == before  # nothing dropped


# ---------------------------------------------------------------- reproduce, smoke


@pytest.mark.slow
def test_reproduce_smoke_writes_results_with_provenance(tmp_path, monkeypatch, official_dir):
    monkeypatch.setenv("DBC_LITE_DATA_DIR", str(official_dir))
    csv_path, json_path = reproduction.reproduce("maze", "smoke", directory=tmp_path,
                                            progress=False)
    assert (csv_path, json_path) == (tmp_path / "maze-smoke.csv", tmp_path / "maze-smoke.json")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["maze-smoke.csv", "maze-smoke.json"]

    df = pd.read_csv(csv_path)
    assert list(df.columns) == ["experiment", "task", "method", "variant", "seed", "metric",
                                "value"]
    smoke = get_budget("smoke")
    # 2 data sources x 1 seed x 3 runs (BC, DBC λ=5, DBC λ=30) x 4 metrics.
    assert len(df) == 2 * len(smoke.seeds) * 3 * 4
    assert set(df.method) == {"BC", "DBC"}
    assert set(df.variant) == {"ours data", "ours data, λ=5", "ours data, λ=30",
                               "authors data", "authors data, λ=5", "authors data, λ=30"}
    assert set(df.metric) == {"success_rate", "episodes_per_second", "mean_episode_length",
                              "train_seconds"}
    rates = df[df.metric == "success_rate"].value
    assert ((rates >= 0) & (rates <= 100)).all()
    # Rates are multiples of 100 / eval_episodes.
    assert ((rates * smoke.eval_episodes / 100).round(6) % 1 == 0).all()

    provenance = json.loads(json_path.read_text())
    assert PROVENANCE_KEYS <= set(provenance)
    assert provenance["config"] == results.config_dict(maze_config())
    assert provenance["config_hash"] == results.config_hash(maze_config())
    assert provenance["csv_rows"] == len(df)
    assert provenance["numbers_sha256"] == results.numbers_hash(df)
    assert provenance["budget"] == "smoke" and provenance["seeds"] == [1]
    assert provenance["dbc_lite_version"] == dbc_lite.__version__
    assert len(provenance["runs"]) == 6
    assert provenance["machine"]["cpu_count"] >= 1

    # What reproduce wrote is a valid stored result for this configuration.
    stored = results.load_stored("maze", "smoke", directory=tmp_path)
    assert stored is not None
    pd.testing.assert_frame_equal(stored[0], df)
    trained = [t["trained"] for t in provenance["loss_traces"]]
    assert (trained.count("policy"), trained.count("policy with a guide")) == (2, 4)
    # And the code still makes the numbers of the stored smoke reference.
    smoke_references.check_reference("maze", df, provenance["loss_traces"])


# -------------------------------------------------------------------------- CLI


def test_cli_unknown_experiment_exits_nonzero(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["reproduce", "nope"])
    assert exc.value.code != 0
    err = capsys.readouterr().err
    assert f"unknown experiment 'nope'; known: {KNOWN}" in err


def test_cli_unknown_budget_exits_nonzero(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["reproduce", "maze", "--budget", "huge"])
    assert exc.value.code != 0
    assert "invalid choice: 'huge'" in capsys.readouterr().err


@pytest.mark.slow
def test_cli_as_a_module(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "dbc_book", "reproduce", "nope",
                           "--results-dir", str(tmp_path)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0
    assert f"unknown experiment 'nope'; known: {KNOWN}" in proc.stderr
    assert list(tmp_path.iterdir()) == []


def _reference(tmp_path, value, traces):
    rows = pd.DataFrame([["maze", "maze", "BC", "ours data", 1, "success_rate", value]],
                        columns=results.COLUMNS)
    results.write_pair("maze", "smoke", rows, {"machine": {"name": "CPU A"},
                                               "loss_traces": traces}, tmp_path)
    return rows


def _trace(losses, trained="policy", piece="('ours', 1)"):
    return {"piece": piece, "trained": trained, "steps": len(losses), "losses": list(losses)}


DECAY = [1.0 / (1 + i) for i in range(20)]  # 20 losses of a training
GUIDED = loss_traces.GUIDED_POLICY


def test_a_run_that_differs_only_by_rounding_agrees_within_rounding(tmp_path):
    """Another kind of CPU: outcome rows differ, the training losses agree to rounding
    (1e-6 of their size): the check passes, says so in one line, and records it."""
    stored = [_trace(DECAY, "diffusion model"), _trace(DECAY), _trace(DECAY, piece="2")]
    rows = _reference(tmp_path, 50.0, stored)
    same = smoke_references.check_reference("maze", rows, stored, tmp_path)
    assert same.outcome == smoke_references.IDENTICAL and same.notice() is None
    rounded = [{**t, "losses": [x * (1 + 1e-6) for x in t["losses"]]} for t in stored]
    check = smoke_references.check_reference("maze", rows.assign(value=60.0), rounded, tmp_path)
    assert check.outcome == smoke_references.WITHIN_ROUNDING
    assert (check.rows_differing, check.rows, check.trainings, check.loosely) == (1, 1, 3, 0)
    assert "CPU A" in check.notice() and "\n" not in check.notice()
    assert check.as_provenance()["outcome"] == "within rounding"
    # A restricted run trains some pieces of the reference: it agrees too.
    alone = smoke_references.check_reference("maze", rows.assign(value=60.0), rounded[2:], tmp_path)
    assert (alone.outcome, alone.trainings) == (smoke_references.WITHIN_ROUNDING, 1)


def test_a_training_that_drifts_after_its_first_steps_is_rounding(tmp_path):
    """A diffusion model that drifts by 1% after its first 10 steps (Adam turning one ulp
    into a step) is rounding; the policy it guides is then compared for kind and length
    only, since its guided loss moves far more."""
    stored = [_trace(DECAY, "diffusion model"), _trace(DECAY, GUIDED)]
    rows = _reference(tmp_path, 50.0, stored).assign(value=60.0)
    drifted = [_trace(DECAY[:10] + [x * 1.01 for x in DECAY[10:]], "diffusion model"),
               _trace([x * 1.5 for x in DECAY], GUIDED)]
    check = smoke_references.check_reference("maze", rows, drifted, tmp_path)
    assert (check.outcome, check.trainings, check.loosely) == (smoke_references.WITHIN_ROUNDING, 1, 1)
    assert "compared for their kind and length" in check.notice()
    # A policy guided by the next model, which did not move, is compared again in full.
    stored += [_trace(DECAY, "energy model"), _trace(DECAY, GUIDED)]
    rows = _reference(tmp_path, 50.0, stored).assign(value=60.0)
    off = [DECAY[0], DECAY[1] * 1.02, *DECAY[2:]]
    with pytest.raises(smoke_references.ReferenceMismatch, match="training 4 \\(policy"):
        smoke_references.check_reference("maze", rows, drifted + [stored[2], _trace(off, GUIDED)],
                                   tmp_path)
    # A model a cache kept from an earlier run (absent here) guides unchecked: loosely too.
    cached = smoke_references.check_reference("maze", rows,
                                        [_trace([x * 1.5 for x in DECAY], GUIDED)], tmp_path)
    assert (cached.trainings, cached.loosely) == (0, 1)
    # A drift in the first steps is a change, not rounding; and so is one beyond 5% of the
    # training's largest loss (a late loss that doubles; 10% of a late loss is rounding).
    late = _trace(DECAY[:10] + [x * 1.1 for x in DECAY[10:]], "diffusion model")
    assert smoke_references.check_reference("maze", rows, [late, drifted[1]], tmp_path).loosely == 1
    for bad in ([x * 1.01 for x in DECAY], DECAY[:10] + [x * 2 for x in DECAY[10:]]):
        with pytest.raises(smoke_references.ReferenceMismatch, match="diffusion model"):
            smoke_references.check_reference("maze", rows, [_trace(bad, "diffusion model")],
                                       tmp_path)


def test_a_run_whose_losses_changed_fails_naming_the_training(tmp_path):
    bc, dbc = DECAY, [x + 0.05 for x in DECAY]  # the guide's term on top of L_BC
    stored = [_trace(bc), _trace(dbc, GUIDED)]
    rows = _reference(tmp_path, 50.0, stored).assign(value=60.0)
    changed = [_trace(bc), _trace([dbc[0], dbc[1] * 1.02, *dbc[2:]], GUIDED)]  # 2% at step 2
    with pytest.raises(smoke_references.ReferenceMismatch, match=r"reproduce maze --budget smoke.*"
                       r"training 2 \(policy with a guide, 20 steps\)"):
        smoke_references.check_reference("maze", rows, changed, tmp_path)
    # DBC trained as BC: no guided policy where the reference has one.
    with pytest.raises(smoke_references.ReferenceMismatch, match="training 2"):
        smoke_references.check_reference("maze", rows, [_trace(bc), _trace(bc)], tmp_path)
    # Another kind of training, or a piece the reference does not have, is no match.
    for other in (_trace(bc, "diffusion model"), _trace(bc, piece="('ours', 9)")):
        with pytest.raises(smoke_references.ReferenceMismatch, match="trains nothing of that kind"):
            smoke_references.check_reference("maze", rows, [other], tmp_path)
    # Identical rows need no losses; differing rows with no losses to compare fail.
    smoke_references.check_reference("maze", rows.assign(value=50.0), [], tmp_path)
    with pytest.raises(smoke_references.ReferenceMismatch, match="recorded no training losses"):
        smoke_references.check_reference("maze", rows, [], tmp_path)


def test_every_smoke_reference_records_the_losses_of_its_trainings():
    for name in EXPERIMENTS:
        meta = results.read_json(results.stored_paths(name, "smoke")[1])
        traces = meta.get("loss_traces")
        assert traces, f"results/{name}-smoke.json records no loss_traces"
        assert all(len(t["losses"]) >= min(t["steps"], 10) and t["piece"] for t in traces)


def test_stored_traces_keep_the_first_steps_every_tenth_and_the_last():
    (trace,) = loss_traces.stored([("1", "policy", [float(i) for i in range(35)])])
    assert trace == {"piece": "1", "trained": "policy", "steps": 35,
                     "losses": [*map(float, range(10)), 10.0, 20.0, 30.0, 34.0]}
    with loss_traces.recording() as outer:
        loss_traces.record("a", [1.0])
        with loss_traces.recording() as inner, loss_traces.piece(("ours", 1)):
            loss_traces.record("b", [2.0])
    loss_traces.record("c", [3.0])  # outside any recording: kept nowhere
    assert outer == [(None, "a", [1.0])] and inner == [("('ours', 1)", "b", [2.0])]
