"""The experiment ``authors_settings`` (chapter "DBC"): its parts train what they
say (the authors' λ, their DDPM architecture or their trained model, their training
length), and the page "Claims" reads each part where it is stored."""

from __future__ import annotations

import pytest

import pandas as pd

from dbc_book import paper_claims, registry, results
from dbc_book.budget import BUDGETS
from dbc_lite.task_settings import NetSize
from dbc_book.experiments import authors_settings as au
from dbc_book.experiments import get_experiment
from dbc_book.experiments.base import COLUMNS
from dbc_lite.validate import InputError


def _config(budget: str) -> au.AuthorsSettingsConfig:
    return au.AuthorsSettingsConfig.from_budget(BUDGETS[budget])


def test_its_parts_train_with_the_authors_lambda_architecture_and_length():
    book, paper = _config("book"), _config("paper")
    assert [p.name for p in book.points()] == ["a", "b", "b2"]
    assert [p.name for p in paper.points()] == ["c", "c2", "d"]
    assert book.task.rules.name == "authors" and book.task.official_dataset == "maze"
    assert (book.task.lam, book.task.dm_architecture) == (30.0, "authors")
    assert all(p.seeds == tuple(range(1, 11)) for p in book.points())
    assert all(p.seeds == tuple(range(1, 11)) for p in paper.points() if p.name != "d")
    t = registry.Training.of(book.task, book.budget)
    assert (t.steps, t.lr, t.lam, t.policy) == (10_000, 1e-3, 30.0, NetSize(256, 3))
    c = registry.Training.of(paper.task, paper.budget)  # the authors' MAZE configuration
    assert (c.steps, c.lr, c.lam, c.policy, c.dm_steps) == (288_000, 5e-5, 30.0,
                                                            NetSize(256, 3), 1_160_000)
    assert paper.budget.batch_size == 128
    variants = {p.name: p.variant for p in book.points() + paper.points()}
    assert "λ = 30" in variants["a"] and "architecture" in variants["a"]
    assert "maze_ddpm.pt" in variants["b"] and "maze_ddpm.pt" in variants["c"]
    assert "the authors' training length" in variants["c"]
    assert len(set(variants.values())) == 6


def test_the_smoke_reference_records_the_lambda_and_steps_of_each_part():
    df, meta = results.read_pair(*results.stored_paths("authors_settings", "smoke"))
    dbc = df[df.method == "DBC"]
    assert set(dbc[dbc.metric == "lam"].value) == {30.0}
    # Only the part that trains a DDPM records its steps.
    steps = dbc[dbc.metric == "dm_steps"]
    assert list(steps.variant.str.contains("architecture")) == [True]
    assert meta["config"]["task"]["lam"] == 30.0
    assert meta["config"]["task"]["dm_architecture"] == "authors"
    assert get_experiment("authors_settings").official_datasets(_config("smoke")) == [
        "maze", "maze_ddpm"]


def test_bad_settings_are_refused():
    with pytest.raises(InputError, match="guide_actions must be one of"):
        au.AuthorsSettingsConfig(BUDGETS["book"], guide_actions="normalized")
    with pytest.raises(InputError, match="seeds must be distinct"):
        au.AuthorsSettingsConfig(BUDGETS["book"], seeds=(1, 1))


def test_the_claims_page_reads_a_part_only_where_it_is_stored(monkeypatch):
    smoke = [paper_claims.Part(f"smoke {name}", "authors_settings", au.claims,
                         au.claim_text("smoke", name), budget="smoke") for name in ("a", "b")]
    monkeypatch.setattr(paper_claims, "CLAIMS", (paper_claims.PaperClaim("C1", "DBC > BC on MAZE",
                                                            "Table 1", "03_dbc", tuple(smoke)),))
    overview = paper_claims.claims_overview()
    # One seed at smoke: a verdict needs more, but each row is found and read.
    assert list(overview.part) == ["smoke a", "smoke b"]
    assert (overview.seeds == 1).all()
    found = results.read_pair(*results.stored_paths("authors_settings", "smoke"))
    only_a = (found[0], {**found[1], "completed": [found[1]["completed"][0]]})
    monkeypatch.setattr(paper_claims, "load_stored", lambda name, budget: only_a)
    overview = paper_claims.claims_overview()
    assert overview.verdict.tolist()[1] == paper_claims.NOT_STORED
    assert "does not hold this part yet" in overview.reason.tolist()[1]


def test_the_lambda_study_under_the_authors_protocol_runs_tables_3_grid_and_their_lambda():
    config = au.LambdaAuthorsConfig.from_budget(BUDGETS["book"])
    assert config.lambdas == (1.0, 2.0, 5.0, 10.0, 20.0, 30.0)
    assert config.task.rules.name == "authors" and config.task.dm_architecture is None
    assert au.study_seed_pieces(config) == [1, 2, 3, 4, 5]
    df, _ = results.read_pair(*results.stored_paths("lambda_authors_protocol", "smoke"))
    rates = df[df.metric == "success_rate"]
    assert sorted(rates.variant) == sorted(["λ=0", *(f"λ={v:g}" for v in config.lambdas)])
    assert set(rates[rates.variant == "λ=0"].method) == {"BC"}
    for bad in ((), (0.0,), (-1.0,), (True,)):
        with pytest.raises(InputError, match="lambdas must be"):
            au.LambdaAuthorsConfig(BUDGETS["book"], lambdas=bad)


def test_every_stored_table_says_which_lambda_and_ddpm_its_dbc_trained_with():
    from dbc_book import chapters

    def said(name, budget):
        e = get_experiment(name)
        return e.dbc_settings(e.config.from_budget(BUDGETS[budget]))

    assert said("maze_power", "book") == ["maze: DBC's λ = 5 (the book's), the book's ε-network"]
    assert said("maze_power", "paper") == [
        "maze: DBC's λ = 30 (the authors'), the book's ε-network"]
    assert said("authors_settings", "book") == [
        "maze: DBC's λ = 30 (the authors'), the authors' ε-network (MLPDiffusion)"]
    assert "fetch_pick: DBC's λ = 0.5 (the authors'), the book's ε-network" in said(
        "benchmark", "book")
    assert said("lambda_authors_protocol", "book") == []  # its rows name each λ
    line = chapters.provenance({"budget": "book", "seeds": [1]}, ["authors"],
                               said("maze_power", "book"))
    assert "the authors' protocol" in line and "λ = 5 (the book's)" in line


def test_the_two_guides_are_compared_seed_by_seed_where_both_are_stored():
    df, _ = results.read_pair(*results.stored_paths("authors_settings", "smoke"))
    table = au.guide_comparison(df)
    assert len(table) == 1 and table.seeds.tolist() == [1]
    assert table["the paper's claim"][0].endswith("the quick check's training")  # in words
    assert au.guide_comparison(df[~df.variant.str.contains("maze_ddpm")]).empty


def _success_rows(variant: str, rates: dict[int, tuple[float, float]]) -> pd.DataFrame:
    """Rows of authors_settings with a success rate per seed: {seed: (BC, DBC)}."""
    return pd.DataFrame(
        [("authors_settings", "maze", method, variant, seed, "success_rate", rate)
         for seed, pair in rates.items() for method, rate in zip(("BC", "DBC"), pair)],
        columns=COLUMNS)


def test_the_training_lengths_are_compared_seed_by_seed_over_the_shared_seeds():
    """(c) against (b): the longer part's per-seed DBC − BC minus the shorter's, over the
    seeds both ran (1 to 3 here), decided by the rule; then DBC and BC on their own."""
    guide = au.GUIDES["theirs"]
    short = _success_rows(f"λ = 30, {guide}, the book budget's training",
                          {1: (80, 70), 2: (80, 75), 3: (80, 72), 5: (80, 90)})
    long = _success_rows(f"λ = 30, {guide}, the authors' training length",
                         {1: (78, 85), 2: (70, 76), 3: (74, 82), 4: (50, 99)})
    table = au.length_comparison(short, long)
    assert table["the paper's claim"].str.split(":").str[0].tolist() == ["DBC − BC", "DBC",
                                                                          "BC"]
    assert table.seeds.tolist() == [3, 3, 3]
    # Per seed, DBC − BC gains 17, 11 and 16 points; DBC 15, 1 and 10; BC −2, −10 and −6.
    assert table["mean difference"].tolist() == ["+14.7", "+8.7", "-6.0"]
    # mean ± t(0.975, 2) · s / √3
    assert table["95% interval"].tolist() == ["[+6.7, +22.7]", "[-9.0, +26.3]",
                                              "[-15.9, +3.9]"]
    assert table.verdict.tolist() == ["reproduced", "inconclusive", "inconclusive"]
    assert au.length_comparison(short, short).empty  # no part at the authors' length
    # (b2), at the authors' rate, is neither (b) nor (c)
    rate = _success_rows(f"λ = 30, {guide}, the book budget's training {au.RATE_NOTE} (5e-05)",
                         {1: (60, 62), 2: (61, 60), 3: (59, 64)})
    both = au.rate_comparisons(pd.concat([short, rate]), long)
    assert both.seeds.tolist() == [3] * 6
    assert both["mean difference"].tolist()[::3] == ["+9.7", "+5.0"]  # rate, then length
    assert au.length_comparison(pd.concat([rate, short]), long).equals(table)


@pytest.mark.parametrize("points, smoke", [(["c"], None), (["c2"], None), (["a"], ["a"])])
def test_a_part_is_checked_against_the_smoke_reference_of_its_points(points, smoke, tmp_path,
                                                                     monkeypatch):
    """`reproduce authors_settings --budget paper --point c` checks the code against the
    smoke reference first: the smoke budget has parts a and b only, so the whole reference
    (c is b, c2 is a, at the paper's length); a part the smoke budget has, against it."""
    from dbc_book import reproduction

    seen = []

    def stop(name, budget, *args, points=None, **kwargs):
        seen.append(points)
        raise KeyboardInterrupt  # the smoke run is all this test needs

    monkeypatch.setattr(results, "run", stop)
    monkeypatch.setattr(reproduction, "preflight", lambda name, *a, **k: (None, None))
    with pytest.raises(KeyboardInterrupt):
        reproduction.reproduce("authors_settings", "paper" if "c" in points[0] else "book",
                               tmp_path, progress=False, points=points)
    assert seen == [smoke]


def test_the_normalization_study_under_the_authors_protocol_scores_both_losses_with_one_ddpm(
        official_dir, monkeypatch):
    """Section 5.6.2 rerun on maze.pt: one DDPM fit per seed, and the policy of each loss
    trained on that same frozen model, from the same seed, at Table 1's MAZE settings
    (Eq. 5 for ``DBC``, L_agent alone for ``DBC, unnormalized``)."""
    from dataclasses import replace

    from dbc_book.experiments.base import Recorder

    monkeypatch.setenv("DBC_LITE_DATA_DIR", str(official_dir))
    tiny = replace(BUDGETS["smoke"], eval_episodes=1, dm_steps=5, policy_steps=10,
                   benchmark=replace(BUDGETS["smoke"].benchmark, steps=10, dm_steps=5,
                                     eval_episodes=1))
    config = au.NormalizationAuthorsConfig.from_budget(tiny)
    assert config.task.rules.name == "authors" and config.task.official_dataset == "maze"
    trained = []
    real = au.train_policy
    monkeypatch.setattr(au, "train_policy", lambda demos, steps, lr, **kw: (
        trained.append((steps, lr, kw)) or real(demos, steps, lr, **kw)))
    rec = Recorder("normalization_authors_protocol")
    au.run_normalization_piece(config, 3, rec)
    df, runs = rec.result()
    t = registry.Training.of(config.task, tiny)
    assert [r["method"] for r in runs if "fit_seconds" in r] == ["DM"]  # one model
    (_, _, eq5), (_, _, alone) = trained
    assert eq5["guide"].normalized and not alone["guide"].normalized
    assert alone["guide"].ddpm is eq5["guide"].ddpm
    assert all((s, lr, kw["lam"], kw["seed"]) == (t.steps, t.lr, t.lam, 3)
               for s, lr, kw in trained)
    rates = df[df.metric == "success_rate"]
    assert list(rates.method) == ["DBC", "DBC, unnormalized"]
    assert list(rates.variant) == [f"L_DM (Eq. 5), λ={t.lam:g}", f"L_agent alone, λ={t.lam:g}"]
    assert set(df[df.metric == "final_bc_loss"].method) == {"DBC", "DBC, unnormalized"}
