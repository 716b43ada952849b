"""The smoke references: every experiment's stored smoke-budget run is recomputed by some
test and compared (:func:`dbc_book.smoke_references.check_reference`: the rows, else the
training losses), so that a code change that changes an experiment's numbers fails until
its reference is regenerated. ``make test`` runs the notebooks and the unit tests on
simulated other kinds of CPU (``ATEN_CPU_CAPABILITY=default``, ``MKL_CBWR=AUTO``),
where the rows may differ by rounding and the training losses decide.

Most of them are recomputed by runs the suite does anyway: the notebooks, executed at the
smoke budget under nbmake, run their experiments through :func:`dbc_book.chapters.live`,
which checks the reference; a few unit tests check it after their own smoke runs. The
rest run here.
"""

from __future__ import annotations

import pytest

from dbc_book import smoke_references, results
from dbc_book.experiments import EXPERIMENTS

# Experiment -> where its smoke run is compared with its reference.
CHECKED_BY = {
    "maze": "tests/test_results.py::test_reproduce_smoke_writes_results_with_provenance "
            "and notebooks/03_dbc.ipynb",
    "generalization": "notebooks/04_generalization.ipynb",
    "generalization_strict": "notebooks/04_generalization.ipynb",
    "spiral": "notebooks/05_manifold_overfitting.ipynb",
    "generative_models": "notebooks/06_generative_models.ipynb",
    "lambda": "notebooks/07_ablations.ipynb",
    "normalization": "notebooks/07_ablations.ipynb",
    "dp_steps": "tests/test_baseline_checks.py",
    "ibc_search": "tests/test_baseline_checks.py",
    "benchmark": "here",
    "benchmark_v1": "here",
    "inference": "here",
    "protocol_study": "here",
    "dm_depth": "here",
    "maze_power": "here",
    "budget_study": "notebooks/03_dbc.ipynb",
    "data_size": "notebooks/09_where_dbc_helps.ipynb",
    "authors_settings": "here",
    "lambda_authors_protocol": "here",
    "normalization_authors_protocol": "here",
    "generative_models_authors_protocol": "here",
}


def test_every_experiment_has_a_reference_and_a_check():
    assert set(CHECKED_BY) == set(EXPERIMENTS)
    for name in EXPERIMENTS:
        csv_path, json_path = results.stored_paths(name, results.REFERENCE_BUDGET)
        results.read_pair(csv_path, json_path)  # present, and verifies


@pytest.mark.slow
@pytest.mark.parametrize("name", [n for n, where in CHECKED_BY.items() if where == "here"])
def test_smoke_run_reproduces_the_stored_reference(name, official_dir, monkeypatch):
    monkeypatch.setenv("DBC_LITE_DATA_DIR", str(official_dir))
    df, meta = results.run(name, results.REFERENCE_BUDGET, progress=False)
    smoke_references.check_reference(name, df, meta["loss_traces"])


def _trace(trained: str, losses: list[float], piece: str = "1") -> dict:
    return {"piece": piece, "trained": trained, "steps": len(losses), "losses": losses}


def test_a_guided_policy_is_compared_tightly_only_after_a_model_that_did_not_move():
    """Rounding that moved a guide by 8e-5 of its loss moves the policy it guides by 1e-3
    (generative_models' VAE under ATen's default kernels): that policy is compared for its
    kind and length. After a guide that agrees to 1e-7, a policy 5% off at its first step
    (Eq. 5 without its hinge) is a change of method."""
    from dbc_book.loss_traces import GUIDED_POLICY

    guide = [1.0 - 0.01 * i for i in range(20)]
    policy = [0.3368 - 0.001 * i for i in range(20)]
    moved = [x * (1 + 8e-5) for x in guide]
    ref = [_trace("VAE", guide), _trace(GUIDED_POLICY, policy)]
    off_by_1e3 = [x * (1 + 1e-3) for x in policy]
    assert smoke_references.compare_traces(
        [_trace("VAE", moved), _trace(GUIDED_POLICY, off_by_1e3)], ref) == ([], 1)
    exact = [x * (1 + 1e-7) for x in guide]
    off_by_5pc = [x * 1.05 for x in policy]
    problems, loose = smoke_references.compare_traces(
        [_trace("VAE", exact), _trace(GUIDED_POLICY, off_by_5pc)], ref)
    assert len(problems) == 1 and "policy with a guide" in problems[0] and loose == 0
    assert smoke_references.compare_traces(
        [_trace("VAE", exact), _trace(GUIDED_POLICY, [x * (1 + 1e-7) for x in policy])],
        ref) == ([], 0)
