"""A stopped run resumes where it stopped (dbc_book.resume): the finished pieces of a run are
kept on disk as they finish, a rerun takes them and runs only the others, its rows are
those of one uninterrupted run, the provenance names the code that made each piece taken,
and reproduce removes the pieces once the result is written."""

from __future__ import annotations

from dataclasses import replace

import pandas as pd
import pytest

from dbc_book import loss_traces, reproduction, results, resume
from dbc_book.budget import get_budget
from dbc_book.experiments import get_experiment, maze
from dbc_book.experiments.base import COLUMNS

SMOKE = get_budget("smoke")
# Two seeds of the ablations' normalization study, a few steps each: two pieces, seconds.
TINY = replace(SMOKE, seeds=(1, 2), eval_episodes=2, demo_episodes=4, dm_steps=5,
               policy_steps=10, batch_size=16)
NAME = "normalization"


def _run(store=None):
    """The study at TINY, as a fresh process runs it (no DDPM kept from an earlier run)."""
    maze._DDPM_CACHE.clear()
    experiment = get_experiment(NAME)
    config = experiment.config.from_budget(TINY)
    with resume.keeping(store), loss_traces.recording() as traces:
        df, runs = experiment.run(config, False)
    return df, runs, traces


def _count_pieces(monkeypatch, stop_at=None) -> list:
    """Record each piece the experiment runs; raise at the piece ``stop_at`` (a stop)."""
    experiment = get_experiment(NAME)
    ran, real = [], experiment.run_piece

    def counted(config, piece, rec):
        if piece == stop_at:
            raise KeyboardInterrupt
        ran.append(piece)
        return real(config, piece, rec)

    # run_normalization calls its module's piece function: patch it there
    import dbc_book.experiments.ablations as ablations
    monkeypatch.setattr(ablations, "run_normalization_piece", counted)
    return ran


def test_a_stopped_run_resumes_with_the_rows_of_one_run(tmp_path, monkeypatch):
    whole, whole_runs, whole_traces = _run()
    store = resume.PieceStore(tmp_path / "pieces")
    ran = _count_pieces(monkeypatch, stop_at=2)
    with pytest.raises(KeyboardInterrupt):
        _run(store)
    assert ran == [1] and store.count() == 1  # seed 1 finished and kept, seed 2 stopped
    monkeypatch.undo()
    ran = _count_pieces(monkeypatch)
    resumed = resume.PieceStore(tmp_path / "pieces")
    df, runs, traces = _run(resumed)
    assert ran == [2] and [p["piece"] for p in resumed.taken] == ["1"]  # only seed 2 ran
    assert results.same_rows(df, whole) and len(df) == len(whole)
    assert [r["seed"] for r in runs] == [r["seed"] for r in whole_runs]
    assert [(k, label, len(x)) for k, label, x in traces] == \
        [(k, label, len(x)) for k, label, x in whole_traces]
    assert [x for *_, x in traces] == [x for *_, x in whole_traces]  # the losses, exactly


def test_a_taken_piece_names_the_code_that_made_it(tmp_path, monkeypatch):
    store = resume.PieceStore(tmp_path / "pieces")
    store.commit, store.code = "abc123", "an earlier version"
    _run(store)
    assert store.count() == 2
    later = resume.PieceStore(tmp_path / "pieces")
    ran = _count_pieces(monkeypatch)
    _, runs, _ = _run(later)
    assert ran == [] and later.taken == [
        {"piece": str(seed), "git_commit": "abc123", "code": "an earlier version"}
        for seed in (1, 2)]
    assert runs and {r["git_commit"] for r in runs} == {"abc123"}  # not this process's


def test_a_run_of_some_points_records_the_commit_of_each_piece_it_took(
        tmp_path, official_dir, monkeypatch):
    """A run of some points stamps its runs with its commit, but a run it took from a kept
    piece keeps the commit that trained it."""
    monkeypatch.setenv("DBC_LITE_DATA_DIR", str(official_dir))
    earlier = resume.PieceStore(tmp_path / "pieces")
    earlier.commit = "abc123"
    with resume.keeping(earlier):
        results.run("authors_settings", TINY, progress=False, points=["a"])
    later = resume.PieceStore(tmp_path / "pieces")
    with resume.keeping(later):
        _, provenance = results.run("authors_settings", TINY, progress=False, points=["a"])
    assert len(later.taken) == len(provenance["runs"]) // 2 > 0  # BC and DBC per piece
    assert {r["git_commit"] for r in provenance["runs"]} == {"abc123"}


def test_reproduce_keeps_pieces_while_it_runs_and_removes_them_once_stored(
        tmp_path, monkeypatch):
    """A book-budget reproduce runs inside a store of its results folder and clears it
    after writing its pair; a smoke run keeps nothing."""
    seen = {}

    def fake_run(name, budget, *args, **kwargs):
        store = resume.current()
        seen[get_budget(budget).name] = store
        if store is not None:  # one piece kept by "an earlier run", and taken
            store.put("a piece", [], [], [])
            assert store.count() == 1 and store.get("a piece") == ([], [], [])
        config = get_experiment(name).config.from_budget(get_budget(budget))
        df = pd.DataFrame([[name, "maze", "DBC", "x", 1, "success_rate", 50.0]],
                          columns=COLUMNS)
        return df, {"config_hash": results.config_hash(config), "wall_seconds": 0.0,
                    "runs": [], "loss_traces": []}

    monkeypatch.setattr(results, "run", fake_run)
    monkeypatch.setattr(reproduction, "preflight", lambda name, *a, **k: (None, None))
    monkeypatch.setattr(reproduction, "check_reference", lambda *a, **k: _Checked())
    reproduction.reproduce(NAME, "book", tmp_path, progress=False)
    assert seen["smoke"] is None
    store = seen["book"]
    assert store.folder.parent == tmp_path / resume.FOLDER
    assert store.folder.name.startswith(f"{NAME}-book-")
    assert not store.folder.exists()  # the result is written: the pieces are gone
    _, provenance = results.read_pair(tmp_path / f"{NAME}-book.csv",
                                      tmp_path / f"{NAME}-book.json")
    assert provenance["resumed_pieces"] == [{"piece": "'a piece'", "git_commit": store.commit,
                                             "code": store.code}]


class _Checked:
    def notice(self):
        return ""

    def as_provenance(self):
        return {"outcome": "identical"}


def test_a_book_or_paper_store_keeps_rows_and_runs_not_training_losses(tmp_path):
    """At book and paper the losses of a piece would be most of its file (12 MB a seed at
    the paper budget's MAZE) and no provenance keeps them; at smoke they are kept."""
    traces = [("1", "policy", [0.5] * 1000)]
    for budget_name, kept in (("paper", []), ("smoke", traces)):
        store = resume.store_for(tmp_path, NAME, budget_name, "0123")
        store.put(1, [[NAME, "maze", "BC", "", 1, "success_rate", 90.0]], [{"seed": 1}], traces)
        assert store.get(1)[2] == [tuple(t) for t in kept]


def _store_one_seed_run(directory, budget, commit="abc123") -> None:
    """The study at ``budget`` stored in ``directory`` as a smoke pair, made by ``commit``."""
    maze._DDPM_CACHE.clear()
    experiment = get_experiment(NAME)
    config = experiment.config.from_budget(budget)
    df, runs = experiment.run(config, False)
    results.write_pair(NAME, "smoke", df, {
        "experiment": NAME, "seeds": list(budget.seeds), "config_hash":
        results.config_hash(config), "git_commit": commit, "runs": runs}, directory)


def test_a_run_with_more_seeds_takes_the_seeds_a_stored_result_has(tmp_path, monkeypatch):
    """A stored result of the same configuration at seed 1 gives the two-seed run its seed
    1: only seed 2 trains, the rows are those of one two-seed run, and the provenance names
    the commit that made seed 1."""
    whole, whole_runs, _ = _run()
    _store_one_seed_run(tmp_path, replace(TINY, seeds=(1,)))
    store = resume.PieceStore(tmp_path / "pieces")
    assert reproduction.pieces_of_other_seeds(NAME, TINY, store, tmp_path) == 1
    ran = _count_pieces(monkeypatch)
    df, runs, _ = _run(store)
    assert ran == [2] and store.taken == [{"piece": "1", "git_commit": "abc123", "code": None}]
    assert results.same_rows(df, whole) and len(df) == len(whole)
    assert [r["seed"] for r in runs] == [r["seed"] for r in whole_runs]


def test_a_stored_result_of_another_configuration_gives_no_seeds(tmp_path):
    _store_one_seed_run(tmp_path, replace(TINY, seeds=(1,), policy_steps=11))
    store = resume.PieceStore(tmp_path / "pieces")
    assert reproduction.pieces_of_other_seeds(NAME, TINY, store, tmp_path) == 0
    assert store.count() == 0


def test_the_authors_training_length_at_more_seeds_takes_the_ten_stored(tmp_path,
                                                                        monkeypatch):
    """Part (c) of authors_settings, stored at 10 seeds: a 15-seed run takes those 10
    pieces, each with its own rows and runs and the commit that made it."""
    import shutil

    from dbc_book.experiments.authors_settings import AuthorsSettingsConfig

    for suffix in ("csv", "json"):
        shutil.copy(results.results_dir() / f"authors_settings-paper.{suffix}", tmp_path)
    stored, old = results.read_pair(tmp_path / "authors_settings-paper.csv",
                                    tmp_path / "authors_settings-paper.json")
    monkeypatch.setattr(AuthorsSettingsConfig, "SEEDS",
                        {**AuthorsSettingsConfig.SEEDS, "paper": tuple(range(1, 16))})
    store = resume.PieceStore(tmp_path / "pieces")
    paper = get_budget("paper")
    # part (c)'s 10 seeds and part (d)'s 10 (its own seeds, unchanged here)
    assert reproduction.pieces_of_other_seeds("authors_settings", paper, store, tmp_path) == 20
    c = next(p.variant for p in AuthorsSettingsConfig.from_budget(paper).points()
             if p.name == "c")
    made = {r["seed"]: r["git_commit"] for r in old["runs"] if r["variant"] == c}
    for seed in range(1, 11):
        rows, runs, _ = store.get(("c", seed))
        assert pd.DataFrame(rows, columns=COLUMNS).equals(
            stored[(stored.seed == seed) & (stored.variant == c)].reset_index(drop=True))
        assert [(r["method"], r["seed"]) for r in runs] == [("BC", seed), ("DBC", seed)]
        assert {r["git_commit"] for r in runs} == {made[seed]}  # the commit that trained it
    assert [p["git_commit"] for p in store.taken if str(p["piece"]).startswith("('c',")] == [
        made[s] for s in range(1, 11)]
    assert store.get(("c", 11)) is None


def test_a_part_given_seeds_of_its_own_takes_its_stored_seeds(tmp_path, monkeypatch):
    """Part (d) of authors_settings has seeds of its own (not the configuration's): given
    more, a run takes the ones stored, and those of the parts that did not change."""
    import shutil

    from dbc_book.experiments import authors_settings

    for suffix in ("csv", "json"):
        shutil.copy(results.results_dir() / f"authors_settings-paper.{suffix}", tmp_path)
    stored, _ = results.read_pair(tmp_path / "authors_settings-paper.csv",
                                  tmp_path / "authors_settings-paper.json")
    config = authors_settings.AuthorsSettingsConfig.from_budget(get_budget("paper"))
    d = next(p for p in config.points() if p.name == "d")
    had = sorted(int(s) for s in stored[stored.variant == d.variant].seed.unique())
    more = tuple(range(1, max(had) + 3))
    monkeypatch.setattr(authors_settings, "PART_SEEDS", {"d": {"paper": more}})
    store = resume.PieceStore(tmp_path / "pieces")
    taken = reproduction.pieces_of_other_seeds("authors_settings", get_budget("paper"),
                                               store, tmp_path)
    assert [s for s in more if store.has(("d", s))] == had
    c = next(p for p in config.points() if p.name == "c")
    assert [s for s in c.seeds if store.has(("c", s))] == list(c.seeds)
    assert taken == store.count() >= len(had) + len(c.seeds)
