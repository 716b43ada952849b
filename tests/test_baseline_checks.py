"""The checks behind Table 1's baseline rows: Diffusion Policy trained longer, Implicit
BC searched harder (chapter "The benchmark")."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from dbc_book import loss_traces, smoke_references, registry
from dbc_lite.core import demonstrations
from dbc_book.experiments import baseline_checks, table1
from dbc_lite.baselines import ibc, train_diffusion_policy
from dbc_book.budget import get_budget
from dbc_book.experiments.base import COLUMNS


def test_dp_steps_trains_the_benchmarks_diffusion_policy_longer():
    budget = get_budget("smoke")
    with loss_traces.recording() as traces:
        df, runs = baseline_checks.run_dp_steps(baseline_checks.DpStepsConfig.from_budget(budget),
                                              progress=False)
    # the code still makes the stored numbers
    smoke_references.check_reference("dp_steps", df, loss_traces.stored(traces))
    steps = baseline_checks.DP_STEPS_FACTOR * budget.benchmark.steps
    assert set(df.task) == set(baseline_checks.DP_STEPS_TASKS) and len(runs) == 2
    assert set(df.variant) == {f"{steps} steps"}
    # Same data and network as the Table 1 row, so the only change is the step count:
    # the longer run ends with a lower loss than the benchmark's.
    demos = registry.demonstrations("fetch_pick", budget)
    size = budget.benchmark
    _, short = train_diffusion_policy(demos, size.steps, 1e-3, width=size.baseline.width,
                                      depth=size.baseline.depth, seed=1, progress=False)
    long_loss = df[(df.task == "fetch_pick") & (df.metric == "final_loss")].value.item()
    assert long_loss < np.mean(short[-5:])


def test_dp_steps_table_puts_both_step_counts_beside_the_paper():
    short = pd.DataFrame([["benchmark", "fetch_pick", "Diffusion Policy", "", s,
                           "success_rate", v] for s, v in ((1, 5.0), (2, 7.0))],
                         columns=COLUMNS)
    longer = pd.DataFrame(
        [["dp_steps", "fetch_pick", "Diffusion Policy", "400 steps", s, m, v]
         for s, (rate, loss) in ((1, (90.0, 0.02)), (2, (96.0, 0.04)))
         for m, v in (("success_rate", rate), ("final_loss", loss))], columns=COLUMNS)
    row = baseline_checks.dp_steps_table(short, longer).loc["fetch_pick"]
    assert row["Table 1's steps"] == "6.0 ± 1.4"
    assert row["400 steps"] == "93.0 ± 4.2"
    assert row["final loss at 400 steps"] == 0.03
    assert row["paper"] == "74.4 ± 3.8"


def _recording_evaluate_method(log: list):
    """table1.evaluate_method, also keeping every action the model took (a continuous
    output: success rates at the smoke budget are all 0)."""
    real = table1.evaluate_method

    def evaluate_method(model, task_id, n_episodes, seed):
        act, actions = model.act, []
        model.act = lambda obs: actions.append(act(obs)) or actions[-1]
        try:
            metrics = real(model, task_id, n_episodes, seed)
        finally:
            del model.act  # the instance attribute; the class's method again
        log.append((model.n_samples, np.concatenate(actions)))
        return metrics

    return evaluate_method


@pytest.mark.slow
def test_ibc_search_repeats_table1s_cell_at_the_budgets_own_search_size(monkeypatch):
    budget = get_budget("smoke")
    searched, benchmarked = [], []
    monkeypatch.setattr(baseline_checks, "evaluate_method", _recording_evaluate_method(searched))
    monkeypatch.setattr(table1, "evaluate_method", _recording_evaluate_method(benchmarked))
    with loss_traces.recording() as traces:
        df, runs = baseline_checks.run_ibc_search(
            baseline_checks.IbcSearchConfig.from_budget(budget), progress=False)
    # the code still makes the stored numbers
    smoke_references.check_reference("ibc_search", df, loss_traces.stored(traces))
    samples = baseline_checks.ibc_search_samples(budget)
    own = budget.benchmark.ibc_samples
    assert own in samples and samples == sorted(samples) and len(runs) == 1
    assert set(df.variant) == {f"{n} samples" for n in samples} | {"training"}
    missed = df[df.metric == "search_missed"].value
    assert len(missed) == len(samples) and missed.between(0, 100).all()
    cell, _ = table1.run_benchmark(table1.BenchmarkV1Config.from_budget(budget), progress=False,
                                   tasks=["fetch_pick"], methods=["Implicit BC"])
    ours = df[(df.variant == f"{own} samples") & (df.metric == "success_rate")]
    theirs = cell[cell.metric == "success_rate"]
    assert ours.value.tolist() == theirs.value.tolist()
    # The same episodes and the same actions, step by step: the same search size, the
    # same weights and the same search draws as Table 1's evaluation.
    assert [n for n, _ in searched] == samples and [n for n, _ in benchmarked] == [own]
    own_actions = searched[samples.index(own)][1]
    np.testing.assert_array_equal(own_actions, benchmarked[0][1])
    # A smaller search acts otherwise (so the comparison above can fail).
    assert not np.array_equal(searched[0][1][:len(own_actions)], own_actions[:len(searched[0][1])])


def test_ibc_search_restarts_the_search_generator_for_each_size():
    # Without the restart, each evaluation would start where the previous one's random
    # draws ended, and the sizes would not be compared on the same draws.
    budget = get_budget("smoke")
    demos = registry.demonstrations("fetch_pick", budget)
    model = registry.train_method("Implicit BC", "fetch_pick", demos, budget, seed=1)
    obs = demos.obs[:8]
    first = model.act(obs)
    assert not np.allclose(model.act(obs), first)  # the generator moved on
    model.generator.manual_seed(1)
    np.testing.assert_array_equal(model.act(obs), first)


def test_ibc_search_table_has_a_row_per_search_size_beside_the_paper():
    rows = [["ibc_search", "fetch_pick", "Implicit BC", f"{n} samples", s, m, v]
            for n, rates in ((128, (20.0, 30.0)), (512, (40.0, 60.0)))
            for s, rate in zip((1, 2), rates)
            for m, v in (("success_rate", rate), ("episodes_per_second", 2.0),
                         ("search_missed", 5.0))]
    rows.append(["ibc_search", "fetch_pick", "Implicit BC", "training", 1, "train_seconds", 9.0])
    table = baseline_checks.ibc_search_table(pd.DataFrame(rows, columns=COLUMNS))
    assert list(table.index) == ["128 samples", "512 samples"]
    assert table.loc["512 samples", "success rate (%)"] == "50.0 ± 14.1"
    assert table.loc["128 samples", "per seed"] == "20 / 30"
    assert table.loc["128 samples", "paper (1,000 samples)"] == "72.3 ± 6.7"


def _line_demos(n=500):
    """One state dimension, expert action = state: normalized, both spread over [-1.7, 1.7]."""
    s = np.linspace(-1.0, 1.0, n, dtype=np.float32)[:, None]
    return demonstrations.Demonstrations(s, s.copy(), np.array([n]))


def test_search_missed_is_all_states_when_the_expert_sits_at_the_energys_minimum():
    demos = _line_demos()
    states, actions, obs_norm, act_norm = demonstrations.normalized_pairs(demos)
    model = ibc.ImplicitBC(obs_norm, act_norm, actions.min(0).values, actions.max(0).values)
    # The expert's action is the exact minimum: no finite search can match it.
    model.energy = lambda s, a: ((a - s) ** 2).sum(-1)
    assert baseline_checks.search_missed(model, demos, 256, 200, seed=0) > 95
    # Minimum at the mirrored action: the search finds it, and the expert's energy is
    # higher wherever the state is not near 0: the energy, not the search, is wrong.
    model.energy = lambda s, a: ((a + s) ** 2).sum(-1)
    assert baseline_checks.search_missed(model, demos, 256, 200, seed=0) < 10
