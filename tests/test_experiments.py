"""Experiments, stored results and their provenance, and the command line."""

from __future__ import annotations

import hashlib
import json
import re
import subprocess
import sys

import pandas as pd
import pytest
import torch

import dbc_lite
from dbc_lite import experiments
from dbc_lite.__main__ import main
from dbc_lite.budget import BUDGETS, get_budget

KNOWN = str(sorted(experiments.EXPERIMENTS))  # "['maze', ...]"
PROVENANCE_KEYS = {"config", "config_hash", "budget", "seeds", "dbc_lite_version",
                   "git_commit", "date", "machine", "wall_seconds", "runs"}


# -------------------------------------------------------------------- config hash


def test_config_hash_is_the_canonical_json_sha256():
    config = {"b": [1, 2], "a": {"y": 1.5, "x": "s"}}
    canonical = '{"a": {"x": "s", "y": 1.5}, "b": [1, 2]}'
    assert experiments.config_hash(config) == hashlib.sha256(canonical.encode()).hexdigest()[:16]


def test_config_hash_is_stable_and_changes_with_the_config():
    config = experiments.maze_config(get_budget("smoke"))
    h = experiments.config_hash(config)
    assert len(h) == 16 and all(c in "0123456789abcdef" for c in h)
    # Same content, freshly built and with keys in another order: same hash.
    assert experiments.config_hash(experiments.maze_config(get_budget("smoke"))) == h
    assert experiments.config_hash(dict(reversed(list(config.items())))) == h
    # Any change of a number that determines the results changes it.
    changed = json.loads(json.dumps(config))
    changed["runs"][1]["lam"] = 6.0
    assert experiments.config_hash(changed) != h
    changed = json.loads(json.dumps(config))
    changed["budget"]["policy_steps"] += 1
    assert experiments.config_hash(changed) != h
    hashes = {experiments.config_hash(experiments.maze_config(b)) for b in BUDGETS.values()}
    assert len(hashes) == len(BUDGETS)


def test_maze_config_records_the_budget_and_sizes():
    b = get_budget("book")
    config = experiments.maze_config(b)
    assert config["budget"] == b.to_dict()
    assert config["policy"] == {"width": 256, "depth": 3}
    assert config["dm"]["width"] == 128 and config["dm"]["n_steps"] == 1000
    assert [r["lam"] for r in config["runs"]] == [0.0, 5.0, 30.0]
    json.dumps(config)  # serializable


def test_get_experiment_unknown():
    assert "maze" in experiments.EXPERIMENTS
    with pytest.raises(ValueError, match=re.escape(f"unknown experiment 'nope'; known: {KNOWN}")):
        experiments.get_experiment("nope")
    with pytest.raises(ValueError, match="unknown data source 'x'"):
        experiments.maze_demonstrations(get_budget("smoke"), "x")


# ------------------------------------------------------------------ stored results


def _write_stored(directory, budget_name, config_hash):
    csv_path, json_path = experiments.stored_paths("maze", budget_name, directory)
    pd.DataFrame([["maze", "maze", "BC", "ours data", 1, "success_rate", 50.0]],
                 columns=experiments.COLUMNS).to_csv(csv_path, index=False)
    json_path.write_text(json.dumps({"config_hash": config_hash}))
    return csv_path, json_path


def test_load_stored_checks_the_config_hash(tmp_path):
    assert experiments.load_stored("maze", "smoke", directory=tmp_path) is None  # absent
    good = experiments.config_hash(experiments.maze_config(get_budget("smoke")))
    _write_stored(tmp_path, "smoke", "0123456789abcdef")
    assert experiments.load_stored("maze", "smoke", directory=tmp_path) is None
    _write_stored(tmp_path, "smoke", good)
    df, provenance = experiments.load_stored("maze", "smoke", directory=tmp_path)
    assert list(df.columns) == experiments.COLUMNS
    assert provenance["config_hash"] == good
    # A stored result of one budget is not valid for another.
    assert experiments.load_stored("maze", "book", directory=tmp_path) is None


def test_load_stored_needs_both_files(tmp_path):
    good = experiments.config_hash(experiments.maze_config(get_budget("smoke")))
    csv_path, _ = _write_stored(tmp_path, "smoke", good)
    csv_path.unlink()
    assert experiments.load_stored("maze", "smoke", directory=tmp_path) is None


def test_results_dir_env(monkeypatch, tmp_path):
    monkeypatch.delenv(experiments.RESULTS_ENV, raising=False)
    assert experiments.results_dir() == experiments.REPO_ROOT / "results"
    monkeypatch.setenv(experiments.RESULTS_ENV, str(tmp_path))
    assert experiments.results_dir() == tmp_path


def _stored_jsons():
    directory = experiments.results_dir()
    files = sorted(directory.glob("*.json")) if directory.is_dir() else []
    if not files:
        return [pytest.param(None, marks=pytest.mark.skip(
            reason=f"no stored results (*.json) in {directory} yet"), id="none")]
    return [pytest.param(f, id=f.name) for f in files]


@pytest.mark.parametrize("json_path", _stored_jsons())
def test_stored_results_match_the_current_configuration(json_path):
    """Every committed result was made by the configuration the code would run now."""
    provenance = json.loads(json_path.read_text())
    name, budget_name = provenance["experiment"], provenance["budget"]
    assert json_path.name == f"{name}-{budget_name}.json"
    make_config, _ = experiments.get_experiment(name)
    expected = experiments.config_hash(make_config(get_budget(budget_name)))
    assert provenance["config_hash"] == expected, (
        f"{json_path.name} is stale: rerun `python -m dbc_lite reproduce {name} "
        f"--budget {budget_name}`")
    assert PROVENANCE_KEYS <= set(provenance)
    csv_path = json_path.with_suffix(".csv")
    assert csv_path.exists(), f"{csv_path.name} missing beside {json_path.name}"
    df = pd.read_csv(csv_path)
    assert list(df.columns) == experiments.COLUMNS
    assert len(df) > 0 and (df.experiment == name).all()


# ---------------------------------------------------------------- reproduce, smoke


@pytest.mark.slow
def test_reproduce_smoke_writes_results_with_provenance(tmp_path, monkeypatch, official_dir):
    monkeypatch.setenv("DBC_LITE_DATA_DIR", str(official_dir))
    csv_path, json_path = experiments.reproduce("maze", "smoke", directory=tmp_path,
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
    assert provenance["config"] == experiments.maze_config(smoke)
    assert provenance["config_hash"] == experiments.config_hash(experiments.maze_config(smoke))
    assert provenance["budget"] == "smoke" and provenance["seeds"] == [1]
    assert provenance["dbc_lite_version"] == dbc_lite.__version__
    assert len(provenance["runs"]) == 6
    assert provenance["machine"]["cpu_count"] >= 1

    # What reproduce wrote is a valid stored result for this configuration.
    stored = experiments.load_stored("maze", "smoke", directory=tmp_path)
    assert stored is not None
    pd.testing.assert_frame_equal(stored[0], df)


def test_run_maze_trains_dbc_rows_with_the_guide(monkeypatch, maze_demos_20):
    """Each DBC row of the MAZE experiment is trained on L_BC + λ L_DM with its own λ and
    the seed's fitted diffusion model: its recorded L_DM is positive and its weights
    differ from the BC policy's of the same seed; BC's L_DM is 0."""
    from dataclasses import replace

    from dbc_lite import policy as policy_module

    trained = []

    def spy_train_policy(demos, steps, lr, **kwargs):
        p, history = policy_module.train_policy(demos, steps, lr, **kwargs)
        trained.append((kwargs["lam"], kwargs["guide"], p.state_dict(), history))
        return p, history

    monkeypatch.setattr(experiments, "train_policy", spy_train_policy)
    # The scripted expert's episodes stand in for both data sources (no dataset needed).
    monkeypatch.setattr(experiments, "maze_demonstrations", lambda b, source, p=False:
                        maze_demos_20)
    tiny = replace(get_budget("smoke"), eval_episodes=2, dm_steps=5, policy_steps=20,
                   batch_size=32)
    df, runs = experiments.run_maze(tiny, progress=False)
    assert len(trained) == 6 and len(runs) == 6  # 2 sources x (BC, λ=5, λ=30)
    for first in (0, 3):
        (lam_bc, guide_bc, w_bc, h_bc), *dbc = trained[first:first + 3]
        assert lam_bc == 0.0 and guide_bc is None and h_bc["dm_loss"] == [0.0] * 20
        assert [lam for lam, *_ in dbc] == [5.0, 30.0]
        for lam, guide, weights, history in dbc:
            assert guide is not None and guide.ddpm is not None
            assert max(history["dm_loss"]) > 0, f"λ={lam}: L_DM was 0 at every step"
            assert any(not torch.equal(weights[k], w_bc[k]) for k in w_bc), (
                f"λ={lam}: the DBC policy's weights equal BC's")
    rates = df[df.metric == "success_rate"]
    assert list(rates.method) == ["BC", "DBC", "DBC"] * 2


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
    proc = subprocess.run([sys.executable, "-m", "dbc_lite", "reproduce", "nope",
                           "--results-dir", str(tmp_path)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode != 0
    assert f"unknown experiment 'nope'; known: {KNOWN}" in proc.stderr
    assert list(tmp_path.iterdir()) == []
