"""A smoke reference renewed after a change of the smoke budget alone (``python -m dbc_book
repin``; dbc_book.reproduction.repin): the code must still make the stored reference at its
old sizes; then the new reference records the one it replaces, and the book and paper
results pinned to the old one still verify. A code change, or a configuration that changed
beyond the budget, is refused and leaves the stored reference as it was."""

from __future__ import annotations

import glob
import json
import shutil
from dataclasses import replace
from pathlib import Path

import pandas as pd
import pytest

from dbc_book import budget as budget_module
from dbc_book import reproduction, results
from dbc_book.budget import Budget, get_budget
from dbc_book.experiments import EXPERIMENTS, maze
from dbc_book.smoke_references import ReferenceMismatch

NAME = "normalization"
SMOKE = get_budget("smoke")
OLD, NEW = SMOKE.eval_episodes, SMOKE.eval_episodes + 1  # the reference's, and a change


def test_every_stored_budget_reads_back_into_its_configuration():
    """What repin rebuilds the old smoke budget from: each stored result's budget record,
    read back, gives the configuration (hash) the result records."""
    for path in sorted(glob.glob(str(results.results_dir() / "*.json"))):
        name, _, budget_name = Path(path).stem.rpartition("-")
        provenance = json.loads(Path(path).read_text())
        budget = Budget.from_dict(provenance["config"]["budget"])
        assert results.config_hash(EXPERIMENTS[name].config.from_budget(budget)) == \
            provenance["config_hash"], path


@pytest.fixture
def store(tmp_path, monkeypatch):
    """The study's stored reference and book result in a folder, and a smoke budget of
    fewer evaluation episodes (the change repin is for)."""
    for budget_name in ("smoke", "book"):
        for suffix in ("csv", "json"):
            shutil.copy(results.results_dir() / f"{NAME}-{budget_name}.{suffix}", tmp_path)
    monkeypatch.setitem(budget_module.BUDGETS, "smoke", replace(SMOKE, eval_episodes=NEW))
    return tmp_path


def _fake_runs(monkeypatch, directory, old_rows_shift=0.0):
    """results.run as this code would run it: at the old sizes, the stored reference's rows
    and training losses (shifted by ``old_rows_shift``: a code change); at the new, rows
    of its own. Returns the budgets it was run at."""
    ref, ref_meta = results.read_pair(directory / f"{NAME}-smoke.csv",
                                      directory / f"{NAME}-smoke.json")
    seen = []

    def run(name, budget, progress=True, *args, **kwargs):
        budget = get_budget(budget)
        seen.append(budget.eval_episodes)
        assert maze._DDPM_CACHE == {}, "a DDPM kept from an earlier experiment"
        config = EXPERIMENTS[name].config.from_budget(budget)
        meta = {"experiment": name, "budget": "smoke", "seeds": [1], "config_hash":
                results.config_hash(config), "config": results.config_dict(config),
                "runs": [], "git_commit": "new"}
        if budget.eval_episodes == OLD:  # the reference's sizes
            traces = [{**t, "losses": [x * (1 + old_rows_shift) for x in t["losses"]]}
                      for t in ref_meta["loss_traces"]]
            return ref.assign(value=ref.value + old_rows_shift), {**meta, "loss_traces": traces}
        return ref.assign(value=ref.value + 1.0), {**meta, "loss_traces": []}

    monkeypatch.setattr(results, "run", run)
    return seen


def _problems(directory) -> list[str]:
    """check-results' problems with the study's files (the folder holds no others)."""
    return [p for p in reproduction.check_results(directory) if f"{NAME}-" in p]


def test_repin_keeps_the_book_result_pinned_to_the_old_reference(store, monkeypatch):
    old = json.loads((store / f"{NAME}-smoke.json").read_text())
    assert _problems(store) != []  # today's budget: the reference is stale
    seen = _fake_runs(monkeypatch, store)
    monkeypatch.setitem(maze._DDPM_CACHE, "of an earlier experiment", None)  # repin all
    reproduction.repin(NAME, store, progress=False)
    assert seen == [OLD, NEW]  # the old sizes first, checked, then the new
    new = json.loads((store / f"{NAME}-smoke.json").read_text())
    assert new["numbers_sha256"] != old["numbers_sha256"]
    assert new["replaces"][0]["numbers_sha256"] == old["numbers_sha256"]
    assert new["replaces"][0]["reproduced"]["outcome"] == "identical"
    assert _problems(store) == []  # the book result still verifies
    # a regenerated reference (no record of what it replaces) would leave it stale
    new.pop("replaces")
    (store / f"{NAME}-smoke.json").write_text(json.dumps(new))
    assert [p for p in _problems(store) if f"{NAME}-book.json" in p]


def test_repin_refuses_code_that_no_longer_makes_the_old_reference(store, monkeypatch):
    before = (store / f"{NAME}-smoke.json").read_bytes()
    seen = _fake_runs(monkeypatch, store, old_rows_shift=0.05)
    with pytest.raises(ReferenceMismatch):
        reproduction.repin(NAME, store, progress=False)
    assert seen == [OLD] and (store / f"{NAME}-smoke.json").read_bytes() == before


def test_repin_refuses_a_configuration_changed_beyond_the_budget(store, monkeypatch):
    stored = json.loads((store / f"{NAME}-smoke.json").read_text())
    stored["config_hash"] = "0" * 16  # made by another configuration
    text = json.dumps(stored)
    (store / f"{NAME}-smoke.json").write_text(text)
    seen = _fake_runs(monkeypatch, store)
    with pytest.raises(results.StoredResultError, match="more than the smoke budget"):
        reproduction.repin(NAME, store, progress=False)
    assert seen == []


def test_repin_at_an_unchanged_smoke_budget_has_nothing_to_do(tmp_path, monkeypatch):
    for suffix in ("csv", "json"):
        shutil.copy(results.results_dir() / f"{NAME}-smoke.{suffix}", tmp_path)
    seen = _fake_runs(monkeypatch, tmp_path)
    with pytest.raises(ValueError, match="nothing to re-pin"):
        reproduction.repin(NAME, tmp_path, progress=False)
    assert seen == []


def test_the_command_names_an_unknown_experiment_before_any_run(monkeypatch, capsys,
                                                                 tmp_path):
    from dbc_book.__main__ import main

    monkeypatch.setattr(results, "run", lambda *a, **k: pytest.fail("a run started"))
    with pytest.raises(SystemExit) as exc:
        main(["repin", NAME, "nope", "--results-dir", str(tmp_path)])
    err = capsys.readouterr().err
    assert exc.value.code == 2 and len(err.splitlines()) == 1
    assert "unknown experiment 'nope'" in err and list(tmp_path.iterdir()) == []


def test_repin_all_skips_the_references_at_todays_budget(monkeypatch, capsys):
    """Today every stored reference is at today's smoke budget: `repin all` runs nothing
    (a stopped `repin all`, run again, goes on where it stopped)."""
    from dbc_book.__main__ import main

    monkeypatch.setattr(results, "run", lambda *a, **k: pytest.fail("a run started"))
    assert main(["repin", "all"]) == 0
    out = capsys.readouterr().out
    assert out.count("at today's smoke budget already") == len(EXPERIMENTS)
