"""Bad input and faults, as a careful user would try them: each gets an error of the
library's classes (all ``ValueError``) whose one-line message names the offending
parameter, raised before any work is done; a fault of the results store leaves the
previous stored files byte-identical and no temporary file behind. Saved models load
back acting exactly as they did, and refuse to load as another kind or task.

Set ``BAD_INPUTS_LOG=<file>`` to collect every case's message in that file.
"""

from __future__ import annotations

import contextlib
import errno
import io
import os
import threading
import time
import urllib.error
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import torch

from dbc_lite import data, files, reproduction, results
from dbc_lite.__main__ import main
from dbc_lite.baselines import DiffusionPolicy, ImplicitBC, train_diffusion_policy, train_ibc
from dbc_lite.speed import evaluation_benchmark
from dbc_lite.checkpoint import CheckpointError
from dbc_lite.data import DatasetError
from dbc_lite.core.demonstrations import Demonstrations, normalized_pairs
from dbc_lite.core.evaluate import evaluate
from dbc_lite.task_evaluation import evaluate_task
from dbc_lite.experiments.base import COLUMNS, Recorder, saving_models
from dbc_lite.guides import DiffusionGuide, EBMGuide, VAEGuide, dm_loss
from dbc_lite.stacked_training import Member, train_policies_batched
from dbc_lite.core.policy import Policy, train_policy
from dbc_lite.results import StoredResultError
from dbc_lite.validate import InputError

TINY = {"width": 16, "depth": 1, "batch_size": 32, "progress": False}
LOG = os.environ.get("BAD_INPUTS_LOG")


def _log(message: str) -> None:
    if LOG:
        name = os.environ.get("PYTEST_CURRENT_TEST", "?").split(" ")[0].split("::")[-1]
        with open(LOG, "a") as f:
            f.write(f"{name}: {message}\n")


@contextlib.contextmanager
def fails(cls, *names):
    """The block raises ``cls`` (exactly), in one line naming each of ``names``."""
    with pytest.raises(cls) as info:
        yield info
    message = str(info.value)
    assert type(info.value) is cls, (type(info.value), message)
    assert isinstance(info.value, ValueError)
    assert "\n" not in message, message
    for name in names:
        assert name in message, (name, message)
    _log(message)


def cli_fails(capsys, argv, *names) -> str:
    """The command line exits with status 2 and one line on stderr naming ``names``."""
    with pytest.raises(SystemExit) as info:
        main(argv)
    err = capsys.readouterr().err
    assert info.value.code == 2, err
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    for name in names:
        assert name in err, (name, err)
    _log(err.strip())
    return err


def no_training(monkeypatch):
    """Fail the test if an experiment starts to run."""
    def run(*args, **kwargs):
        pytest.fail("the run started: the error came after work was spent")
    monkeypatch.setattr(results, "run", run)


@pytest.fixture(scope="module")
def demos() -> Demonstrations:
    rng = np.random.default_rng(0)
    obs = rng.normal(size=(200, 6)).astype(np.float32)
    return Demonstrations(obs, np.tanh(obs[:, :2] - obs[:, 4:]), [100, 200])


@pytest.fixture(scope="module")
def guide(demos) -> DiffusionGuide:
    states, actions, obs_norm, act_norm = normalized_pairs(demos)
    g = DiffusionGuide(6, 2, width=16, depth=1)
    g.fit(states, actions, 5, 1e-3, 32, progress=False)
    g.obs_normalizer, g.action_normalizer = obs_norm, act_norm
    return g


def snapshot(directory: Path) -> dict[str, bytes]:
    """Every file of a folder, temporary ones included, but the merge lock (empty)."""
    return {p.name: p.read_bytes() for p in sorted(directory.iterdir())
            if not p.name.endswith(".lock")}


@pytest.fixture
def stored(tmp_path) -> Path:
    """A verified stored pair of the benchmark (smoke budget) in a results folder."""
    directory = tmp_path / "results"
    df = pd.DataFrame([["benchmark", "fetch_push", "BC", "", 1, "success_rate", 50.0]],
                      columns=COLUMNS)
    config = results.get_experiment("benchmark").config.from_budget(results.get_budget("smoke"))
    provenance = {"config_hash": results.config_hash(config), "wall_seconds": 1.0,
                  "completed": [["fetch_push", "BC"]],
                  "runs": [{"task": "fetch_push", "method": "BC", "seed": 1}]}
    results.write_pair("benchmark", "smoke", df, provenance, directory)
    return directory


# ------------------------------------------------------------ training: numbers


@pytest.mark.parametrize("kwargs, names", [
    ({"lam": float("nan")}, ["lam", "nan", ">= 0"]),
    ({"lam": float("inf")}, ["lam", "inf", "finite number"]),
    ({"lam": -1.0}, ["lam", "-1.0", ">= 0"]),
    ({"lr": float("inf")}, ["lr", "inf", "> 0"]),
    ({"lr": 0.0}, ["lr", "0.0", "> 0"]),
    ({"batch_size": 0}, ["batch_size", "0", ">= 1"]),
    ({"steps": 0}, ["steps", "0", ">= 1"]),
    ({"steps": 2.5}, ["steps", "2.5", "integer"]),
    ({"width": 0}, ["width", "0"]),
])
def test_train_policy_rejects_bad_numbers(demos, guide, kwargs, names):
    args = {"steps": 3, "lr": 1e-3, "guide": guide, "lam": 1.0, **TINY, **kwargs}
    with fails(InputError, *names):
        train_policy(demos, **args)


def test_train_policy_rejects_an_unfitted_guide(demos):
    with fails(InputError, "DiffusionGuide is not fitted", "fit("):
        train_policy(demos, 3, 1e-3, guide=DiffusionGuide(6, 2), lam=1.0, **TINY)


def test_train_policy_stops_at_a_non_finite_loss(demos):
    with fails(InputError, "diverged at step", "bc_loss=", "dm_loss=", "total="):
        train_policy(demos, 50, 1e30, **TINY)


def test_train_policy_rejects_a_guide_of_other_data(demos, guide):
    other = Demonstrations(demos.obs * 3.0, demos.actions, demos.episode_ends)
    with fails(InputError, "guide", "obs normalizer"):
        train_policy(other, 3, 1e-3, guide=guide, lam=1.0, **TINY)


def test_train_policies_batched_names_the_member(demos, guide):
    with fails(InputError, "members[1].lam", "nan"):
        train_policies_batched(demos, 3, 1e-3, [Member(1, 1.0), Member(1, float("nan"))],
                               guide, **TINY)
    with fails(InputError, "members", "empty"):
        train_policies_batched(demos, 3, 1e-3, [], guide, **TINY)
    with fails(InputError, "batch_size", "0"):
        train_policies_batched(demos, 3, 1e-3, [Member(1)], None, **{**TINY, "batch_size": 0})


def test_demos_must_be_demonstrations(demos):
    with fails(InputError, "demos", "Demonstrations", "ndarray"):
        train_policy(demos.obs, 3, 1e-3, **TINY)


# ------------------------------------------------- generative models, baselines


def test_guide_fit_rejects_zero_steps_and_bad_pairs(demos):
    states, actions, _, _ = normalized_pairs(demos)
    g = DiffusionGuide(6, 2, width=16, depth=1)
    with fails(InputError, "steps", "0", ">= 1"):
        g.fit(states, actions, 0, 1e-3)
    with fails(InputError, "states", "size 6", "(200, 5)"):
        g.fit(states[:, :5], actions, 5, 1e-3)
    bad = actions.clone()
    bad[3, 1] = float("nan")
    with fails(InputError, "actions", "NaN"):
        g.fit(states, bad, 5, 1e-3)
    with fails(InputError, "actions", "200 rows"):
        g.fit(states, actions[:-1], 5, 1e-3)
    assert not g.fitted  # nothing was trained


@pytest.mark.parametrize("make", [lambda: DiffusionGuide(6, 2), lambda: EBMGuide(6, 2),
                                  lambda: VAEGuide(6, 2)])
def test_a_guide_used_before_fit_says_so(make):
    g = make()
    s, a = torch.zeros(4, 6), torch.zeros(4, 2)
    with fails(InputError, type(g).__name__, "not fitted", "fit("):
        g.loss(s, a, a)


def test_dm_loss_rejects_a_missing_model_and_bad_shapes(guide):
    s, a = torch.zeros(8, 6), torch.zeros(8, 2)
    with fails(InputError, "ddpm", "NoneType", "fit"):
        dm_loss(None, s, a, a)
    with fails(InputError, "agent_actions", "(8, 2)", "(8, 1)"):
        dm_loss(guide.ddpm, s, a[:, :1], a)
    with fails(InputError, "expert_actions", "8 rows"):
        dm_loss(guide.ddpm, s, a, a[:-1])
    with fails(InputError, "size 8", "make 7"):
        dm_loss(guide.ddpm, s[:, :5], a, a)
    bad = s.clone()
    bad[0, 0] = float("inf")
    with fails(InputError, "states", "NaN or infinite"):
        dm_loss(guide.ddpm, bad, a, a)


def test_baselines_reject_bad_numbers(demos):
    with fails(InputError, "batch_size", "0"):
        train_ibc(demos, 3, 1e-3, batch_size=0, progress=False)
    with fails(InputError, "lr", "nan"):
        train_diffusion_policy(demos, 3, float("nan"), progress=False)
    with fails(InputError, "n_counter", "0"):
        train_ibc(demos, 3, 1e-3, n_counter=0, progress=False)


# ------------------------------------------------------------------- evaluation


@pytest.mark.parametrize("shape", [lambda b: (b, 1), lambda b: (b,), lambda b: (b, 3)])
def test_evaluate_refuses_actions_of_another_shape(shape):
    with fails(InputError, "act returned actions of shape", ", 2)"):
        evaluate(lambda obs: np.zeros(shape(len(obs))), "maze", 3, seed=0)


@pytest.mark.parametrize("bad", [float("nan"), float("inf")])
def test_evaluate_names_the_episode_and_step_of_a_non_finite_action(bad):
    def act(obs):
        a = np.zeros((len(obs), 2))
        if calls.append(1) or len(calls) == 4:
            a[1, 0] = bad
        return a
    calls: list = []
    with fails(InputError, "non-finite action", "episode 1", "step 3"):
        evaluate(act, "maze", 3, seed=0)


def test_evaluate_rejects_bad_arguments():
    act = lambda obs: np.zeros((len(obs), 2))  # noqa: E731
    with fails(InputError, "n_episodes", "0", ">= 1"):
        evaluate(act, "maze", 0)
    with fails(InputError, "n_envs", "0"):
        evaluate(act, "maze", 2, n_envs=0)
    with fails(InputError, "act", "function"):
        evaluate(np.zeros(2), "maze", 2)
    with fails(InputError, "task_id", "fetch_push", "evaluate_task"):
        evaluate(act, "fetch_push", 2)
    with fails(InputError, "n_episodes", "0"):
        evaluate_task(lambda obs: np.zeros((len(obs), 4)), "fetch_push", 0)


def test_evaluate_task_refuses_actions_of_another_shape():
    with fails(InputError, "act returned actions of shape (2, 1)", "(2, 4)"):
        evaluate_task(lambda obs: np.zeros((len(obs), 1)), "fetch_push", 2)


# ------------------------------------------------------------------ data loaders


def test_demonstrations_reject_fractional_episode_ends(demos):
    with fails(InputError, "episode_ends", "integer", "100.5"):
        Demonstrations(demos.obs, demos.actions, [100.5, 200.0])
    Demonstrations(demos.obs, demos.actions, [100.0, 200.0])  # whole numbers are fine


def test_demonstrations_load_of_a_wrong_file(tmp_path, demos):
    other = tmp_path / "other.npz"
    np.savez(other, x=np.zeros(3))
    with fails(DatasetError, "other.npz", "lacks the arrays", "episode_ends"):
        Demonstrations.load(other)
    text = tmp_path / "notes.npz"
    text.write_text("not numpy")
    with fails(DatasetError, "notes.npz", "not a demonstrations file"):
        Demonstrations.load(text)
    with fails(DatasetError, "missing.npz", "does not exist"):
        Demonstrations.load(tmp_path / "missing.npz")


@pytest.mark.parametrize("corruption", ["truncated", "foreign"])
def test_a_corrupt_or_foreign_dataset_copy_fails_its_checksum(official_dir, tmp_path,
                                                              corruption):
    raw = (official_dir / "maze.pt").read_bytes()
    (tmp_path / "maze.pt").write_bytes(raw[: len(raw) // 2] if corruption == "truncated"
                                       else (official_dir / "walker.pt").read_bytes())
    with fails(DatasetError, "maze.pt", "sha256", "not the authors' dataset"):
        data.load_official("maze", tmp_path)


def test_a_missing_dataset_names_the_folder_and_the_url(tmp_path):
    with fails(DatasetError, "maze.pt does not exist", "DBC_LITE_DATA_DIR", "https://",
               "or unset DBC_LITE_DATA_DIR to download it"):
        data.load_official("maze", tmp_path)


def test_a_failed_download_is_actionable_and_leaves_nothing(tmp_path, monkeypatch):
    cache = tmp_path / "cache" / "dbc_lite"
    monkeypatch.setattr(data, "CACHE_DIR", cache)

    def offline(url, timeout=None):
        raise urllib.error.URLError("[Errno -3] Temporary failure in name resolution")
    monkeypatch.setattr(data.urllib.request, "urlopen", offline)
    with fails(DatasetError, data.OFFICIAL_URL.format(name="maze"), "DBC_LITE_DATA_DIR",
               str(cache / "maze.pt")):
        data.load_official("maze")
    assert list(tmp_path.iterdir()) == []  # no empty cache folder, no partial file


def test_a_download_with_a_wrong_checksum_is_not_cached(tmp_path, monkeypatch):
    cache = tmp_path / "dbc_lite"
    monkeypatch.setattr(data, "CACHE_DIR", cache)
    monkeypatch.setattr(data.urllib.request, "urlopen",
                        lambda url, timeout=None: io.BytesIO(b"not the dataset"))
    with fails(DatasetError, "maze.pt", "sha256", "not cached"):
        data.official_path("maze")
    assert list(tmp_path.iterdir()) == []


# ------------------------------------------------------------------ command line


def test_cli_budget_from_the_environment(capsys, monkeypatch, tmp_path):
    monkeypatch.setenv("DBC_LITE_BUDGET", "garbage")
    no_training(monkeypatch)
    cli_fails(capsys, ["reproduce", "maze", "--results-dir", str(tmp_path)],
              "'garbage'", "DBC_LITE_BUDGET")


def test_cli_benchmark_with_zero_episodes_fails_before_training(capsys, monkeypatch):
    monkeypatch.setattr("dbc_lite.speed.train_policy",
                        lambda *a, **k: pytest.fail("trained before checking --episodes"))
    cli_fails(capsys, ["benchmark", "evaluation", "--episodes", "0"], "argument --episodes",
              "0")
    with fails(InputError, "n_episodes", "--episodes", "0"):
        evaluation_benchmark(0)


def test_cli_results_dir_that_is_a_file(capsys, monkeypatch, tmp_path):
    no_training(monkeypatch)
    target = tmp_path / "results.txt"
    target.write_text("keep me")
    cli_fails(capsys, ["reproduce", "maze", "--budget", "smoke", "--results-dir", str(target)],
              "--results-dir", str(target), "is a file, not a folder")
    cli_fails(capsys, ["reproduce", "maze", "--budget", "smoke", "--results-dir",
                       str(target / "sub")], "--results-dir", "is a file")
    cli_fails(capsys, ["reproduce", "maze", "--budget", "smoke", "--results-dir",
                       str(tmp_path), "--save-models", str(target)], "--save-models")
    assert target.read_text() == "keep me" and sorted(tmp_path.iterdir()) == [target]


def test_cli_missing_dataset_fails_before_training(capsys, monkeypatch, tmp_path):
    no_training(monkeypatch)
    monkeypatch.setenv("DBC_LITE_DATA_DIR", str(tmp_path / "empty"))
    cli_fails(capsys, ["reproduce", "maze", "--budget", "smoke", "--results-dir",
                       str(tmp_path / "results")], "maze.pt", "DBC_LITE_DATA_DIR")
    assert not (tmp_path / "results").exists()


def _truncate_json(folder):
    path = folder / "benchmark-smoke.json"
    path.write_text(path.read_text()[:40])


def _edit_csv(folder):
    path = folder / "benchmark-smoke.csv"
    path.write_text(path.read_text().replace("50.0", "99.0"))


@pytest.mark.parametrize("corrupt,file,problem", [
    (_truncate_json, "benchmark-smoke.json", "does not parse"),
    (_edit_csv, "benchmark-smoke.csv", "sha256"),
], ids=["corrupt-json", "edited-csv"])
def test_cli_damaged_stored_file_fails_before_training(capsys, monkeypatch, stored, corrupt,
                                                       file, problem):
    no_training(monkeypatch)
    corrupt(stored)
    before = snapshot(stored)
    cli_fails(capsys, ["reproduce", "benchmark", "--budget", "smoke", "--task", "fetch_push",
                       "--method", "bc", "--results-dir", str(stored)], file, problem)
    assert snapshot(stored) == before


def test_cli_interrupted_run_leaves_the_stored_results(capsys, monkeypatch, stored):
    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt
    monkeypatch.setattr(results, "run", interrupted)
    before = snapshot(stored)
    with pytest.raises(SystemExit) as info:
        try:
            main(["reproduce", "benchmark", "--budget", "smoke", "--task", "fetch_push",
                  "--results-dir", str(stored)])
        except KeyboardInterrupt:
            pytest.fail("the interrupt escaped the command line as a traceback")
    err = capsys.readouterr().err
    assert info.value.code == 130 and "interrupted" in err and "Traceback" not in err
    _log(err.strip())
    assert snapshot(stored) == before


# ------------------------------------------------------------ the results store


def _cell(task: str, method: str, value: float = 60.0):
    def fake_run(name, budget, progress, tasks, methods, *args, **kwargs):  # no training
        config = results.get_experiment(name).config.from_budget(results.get_budget(budget))
        rows = [["benchmark", t, m, "", 1, "success_rate", value] for t in tasks for m in methods]
        return pd.DataFrame(rows, columns=COLUMNS), {
            "config_hash": results.config_hash(config), "wall_seconds": 0.0,
            "completed": [[t, m] for t in tasks for m in methods],
            "runs": [{"task": t, "method": m, "seed": 1} for t in tasks for m in methods]}
    return fake_run


@pytest.mark.parametrize("fault", ["disk full on the JSON", "disk full on the CSV",
                                   "interrupted while writing"])
def test_a_failed_write_leaves_the_stored_pair_byte_identical(monkeypatch, stored, fault):
    before = snapshot(stored)
    real = files.staged

    def staged(path, write):
        def failing(f):
            f.write(b'{"partial')
            if fault.startswith("interrupted"):
                raise KeyboardInterrupt
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        hit = path.suffix == (".csv" if "CSV" in fault or "interrupted" in fault else ".json")
        return real(path, failing if hit else write)
    monkeypatch.setattr(files, "staged", staged)
    monkeypatch.setattr(results, "run", _cell("fetch_push", "BC", 70.0))
    with pytest.raises(KeyboardInterrupt if fault.startswith("interrupted") else OSError):
        reproduction.reproduce("benchmark", "smoke", stored, False, ["fetch_push"], ["bc"])
    assert snapshot(stored) == before  # the same files, byte for byte, no .tmp left


def test_a_disk_full_write_in_the_cli_is_one_line(capsys, monkeypatch, stored):
    before = snapshot(stored)

    real = files.staged

    def full(f):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
    monkeypatch.setattr(files, "staged", lambda path, write: real(path, full))
    monkeypatch.setattr(results, "run", _cell("fetch_push", "BC"))
    cli_fails(capsys, ["reproduce", "benchmark", "--budget", "smoke", "--task", "fetch_push",
                       "--method", "bc", "--results-dir", str(stored)],
              "could not write", "benchmark-smoke.csv", "No space left on device")
    assert snapshot(stored) == before


def test_two_writers_keep_each_others_cells(monkeypatch, stored):
    real_read = results.read_pair

    def slow_read(*args):  # widen the read-merge-write window
        stored_pair = real_read(*args)
        time.sleep(0.3)
        return stored_pair
    monkeypatch.setattr(results, "run", _cell("x", "y"))
    monkeypatch.setattr(results, "read_pair", slow_read)
    threads = [threading.Thread(target=reproduction.reproduce,
                                args=("benchmark", "smoke", stored, False, ["fetch_push"], [m]))
               for m in ("dp", "ibc")]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    df, meta = real_read(*results.stored_paths("benchmark", "smoke", stored))
    assert sorted(map(tuple, meta["completed"])) == [
        ("fetch_push", "BC"), ("fetch_push", "Diffusion Policy"), ("fetch_push", "Implicit BC")]
    assert len(df) == 3 and not list(stored.glob("*.tmp")) and not list(stored.glob(".*.tmp"))


def test_check_results_names_a_corrupt_json(stored, capsys):
    (stored / "benchmark-smoke.json").write_text("{not json")
    assert main(["check-results", "--results-dir", str(stored)]) == 1
    err = capsys.readouterr().err
    assert "benchmark-smoke.json does not parse" in err and "Traceback" not in err
    _log(err.strip().splitlines()[0])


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


def test_a_run_beside_no_smoke_reference_says_how_to_make_one(tmp_path, official_dir,
                                                               monkeypatch):
    """A book-budget run into a results folder without the smoke reference it is checked
    against stops before any work, naming the reference and the command that makes it."""
    from dbc_lite.preflight import preflight

    monkeypatch.setenv("DBC_LITE_DATA_DIR", str(official_dir))

    with pytest.raises(InputError, match=r"maze-smoke\.csv is missing.*reproduce maze "
                                         r"--budget smoke --results-dir"):
        preflight("maze", "book", tmp_path)
    assert not list(tmp_path.iterdir())
