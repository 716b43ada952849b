"""Bad input, as a careful user would try it: each gets an error of the library's classes
(all ``ValueError``) whose one-line message names the offending parameter, raised before
any work is done. Faults of the results store: test_store_faults.py; saved models:
test_checkpoints.py.
"""

from __future__ import annotations

import io
import sys
import urllib.error
from pathlib import Path

import numpy as np
import pytest
import torch

from dbc_book import results

from dbc_lite import data
from dbc_book.__main__ import main
from dbc_lite.baselines import train_diffusion_policy, train_ibc
from dbc_book.benchmarks import evaluation_benchmark
from dbc_lite.data import DatasetError
from dbc_lite.core.demonstrations import Demonstrations, normalized_pairs
from dbc_lite.evaluation import evaluate
from dbc_lite.evaluation import evaluate_task
from dbc_lite.guides import DiffusionGuide, EBMGuide, VAEGuide, dm_loss
from dbc_lite.stacked_training import Member, train_policies_batched
from dbc_lite.core.policy import train_policy
from dbc_lite.validate import InputError

sys.path.insert(0, str(Path(__file__).parent))
from expect import TINY, cli_fails, fails, log, no_training, snapshot  # noqa: E402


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
    monkeypatch.setattr("dbc_book.benchmarks.train_policy",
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
    log(err.strip())
    assert snapshot(stored) == before


def test_a_run_beside_no_smoke_reference_says_how_to_make_one(tmp_path, official_dir,
                                                               monkeypatch):
    """A book-budget run into a results folder without the smoke reference it is checked
    against stops before any work, naming the reference and the command that makes it."""
    from dbc_book.preflight import preflight

    monkeypatch.setenv("DBC_LITE_DATA_DIR", str(official_dir))

    with pytest.raises(InputError, match=r"maze-smoke\.csv is missing.*reproduce maze "
                                         r"--budget smoke --results-dir"):
        preflight("maze", "book", tmp_path)
    assert not list(tmp_path.iterdir())
