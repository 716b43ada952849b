"""The page "Claims": all eleven of the paper's claims, each part's verdict the rule's.

The expected parts are written out here, independently of ``dbc_book.paper_claims``: for each
testable part, the stored experiment, the metric and the rows of its two sides. The test
recomputes the rule (``dbc_book.stats.decide``) from those stored rows and fails when a
claim or a part is missing, or when the page shows another verdict, interval or number of
seeds than the rule gives.
"""

from __future__ import annotations

import re
from pathlib import Path

import pandas as pd
import pytest

from dbc_book import claims_markdown, paper_claims, paper_numbers, stats
from dbc_book.stats import interval_on_one_line
from dbc_book.results import load_stored

ROOT = Path(__file__).resolve().parent.parent
TIE = 0.05 * paper_numbers.WALKER_EXPERT_RETURN


def _side(method, variant=None, prefix=None, task=None):
    return {"method": method, "variant": variant, "prefix": prefix, "task": task}


def _t1(task, other, metric="success_rate", margin=None):
    return ("benchmark", metric, _side("DBC", task=task), _side(other, task=task), margin)


def _gm(a, b, kind, experiment="generative_models"):
    return (experiment, "success_rate", _side(a, prefix=kind), _side(b, prefix=kind), None)


UNSEEN, SEEN = "unseen", "seen"
# Table 2's two runs (the parts' label prefix, the experiment), as the page has them
TABLE2_RUNS = (("", "generative_models"),
               ("authors' protocol, ", "generative_models_authors_protocol"))
# C1 with the authors' own λ, DDPM and training length (chapter 3): the parts of
# ``authors_settings`` by their rows' variant; part (c) is stored at the paper budget.
AUTHORS_PARTS = {
    "(a) the authors' λ = 30 and DDPM architecture, full budget":
        "λ = 30 (the authors'), the authors' DDPM architecture, trained here, the book "
        "budget's training",
    "(b) the authors' λ = 30 and trained maze_ddpm.pt, full budget":
        "λ = 30 (the authors'), the authors' maze_ddpm.pt, the book budget's training",
    "(c) the authors' λ, maze_ddpm.pt and training length":
        "λ = 30 (the authors'), the authors' maze_ddpm.pt, the authors' training length",
    "(b2) (b) at the authors' learning rate, full budget":
        "λ = 30 (the authors'), the authors' maze_ddpm.pt, the book budget's training at the "
        "authors' learning rate (5e-05)",
    "(d) (c) trained by the authors' own loop: their optimizer, initialization and "
    "minibatches":
        "λ = 30 (the authors'), the authors' maze_ddpm.pt, the authors' training length, "
        "their optimizer, initialization and minibatches",
}
PAPER_BUDGET = {("C1", "(c) the authors' λ, maze_ddpm.pt and training length"),
                ("C1", "(d) (c) trained by the authors' own loop: their optimizer, "
                       "initialization and minibatches")}
# (claim, part) -> (experiment, metric, side A, side B, margin) for "A > B" (or A ≈ B).
TESTABLE = {
    ("C1", "our expert's data, our MAZE rules"): (
        "maze", "success_rate", _side("DBC", "ours data, λ=5"), _side("BC", "ours data"), None),
    ("C1", "the authors' data (maze.pt), our MAZE rules"): (
        "maze", "success_rate", _side("DBC", "authors data, λ=5"), _side("BC", "authors data"),
        None),
    ("C1", "the authors' data, the authors' protocol (Table 1, chapter 8)"): _t1("maze", "BC"),
    ("C1", "the authors' data, the authors' protocol, 10 seeds"): (
        "maze_power", "success_rate", _side("DBC", "authors' maze.pt, authors"),
        _side("BC", "authors' maze.pt, authors"), None),
    **{("C1", label): ("authors_settings", "success_rate", _side("DBC", variant),
                       _side("BC", variant), None) for label, variant in AUTHORS_PARTS.items()},
    **{("C2", f"{name}: DBC > {other}"): _t1(task, other)
       for task, name in (("fetch_pick", "FETCHPICK"), ("fetch_push", "FETCHPUSH"))
       for other in ("BC", "Implicit BC", "Diffusion Policy")},
    ("C3", "WALKER: DBC ≈ BC (return)"): _t1("walker", "BC", "return", TIE),
    ("C4", "WALKER (6-D actions): DBC > Implicit BC (return)"): _t1("walker", "Implicit BC",
                                                                    "return"),
    **{("C5", f"{where}{kind}: DM > {g}"): _gm("DM", g, kind, experiment)
       for where, experiment in TABLE2_RUNS
       for kind in ("with BC", "without BC") for g in ("EBM", "VAE", "GAN")},
    **{("C6", f"{where}{g}: with BC > without BC"): (
        experiment, "success_rate", _side(g, prefix="with BC"),
        _side(g, prefix="without BC"), None)
       for where, experiment in TABLE2_RUNS for g in ("EBM", "VAE", "GAN", "DM")},
    **{("C7", f"λ=5 > λ={lam}"): ("lambda", "success_rate", _side("DBC", "λ=5"),
                                  _side("DBC", f"λ={lam}"), None) for lam in (1, 2, 10, 20)},
    ("C8", "DBC with L_DM > DBC with L_agent alone"): (
        "normalization", "success_rate", _side("DBC"), _side("DBC, unnormalized"), None),
    ("C8", "the same, the authors' data and MAZE protocol"): (
        "normalization_authors_protocol", "success_rate", _side("DBC"),
        _side("DBC, unnormalized"), None),
    ("C9", "π_BC: success on seen goals > on unseen goals"): (
        "generalization", "success_rate", _side("BC", prefix=SEEN), _side("BC", prefix=UNSEEN),
        None),
    ("C9", "unseen goals: π_DM > π_BC"): (
        "generalization", "success_rate", _side("DM only", prefix=UNSEEN),
        _side("BC", prefix=UNSEEN), None),
    ("C9", "stricter test: π_BC, seen goals > unseen goals"): (
        "generalization_strict", "success_rate", _side("BC", prefix=SEEN),
        _side("BC", prefix=UNSEEN), None),
    ("C9", "stricter test: unseen goals, π_DM > π_BC"): (
        "generalization_strict", "success_rate", _side("DM only", prefix=UNSEEN),
        _side("BC", prefix=UNSEEN), None),
    ("C10", "distance to the expert's trajectories: π_DM > π_BC (training starts)"): (
        "spiral", "trajectory_distance", _side("DM only", "training starts"),
        _side("BC", "training starts"), None),
}
# Experiments whose book results have not been run yet: until they are stored, the page
# must say "not stored yet" for their parts (and give no verdict); once stored, their
# parts are checked against the rule like every other.
NOT_RUN_YET = {"maze_power", "generalization_strict", "authors_settings",
               "generative_models_authors_protocol"}
NOT_TESTABLE = {
    ("C4", "HANDROTATE (20-D actions): DBC > Implicit BC"),
    ("C10", "the diffusion model's action samples miss the four action points"),
    ("C11", "evaluation episodes per second, DBC / Implicit BC"),
    ("C11", "evaluation episodes per second, DBC / Diffusion Policy"),
}


def _per_seed(df: pd.DataFrame, metric: str, side: dict) -> pd.Series:
    rows = df[(df.metric == metric) & (df.method == side["method"])]
    if side["task"] is not None:
        rows = rows[rows.task == side["task"]]
    if side["variant"] is not None:
        rows = rows[rows.variant == side["variant"]]
    if side["prefix"] is not None:
        rows = rows[rows.variant.str.startswith(side["prefix"])]
    assert not rows.empty, side
    return rows.groupby("seed")["value"].mean()


@pytest.fixture(scope="module")
def overview() -> pd.DataFrame:
    return paper_claims.claims_overview()


def test_the_page_lists_all_eleven_claims_and_every_part(overview):
    assert list(dict.fromkeys(overview.claim)) == [f"C{i}" for i in range(1, 12)]
    parts = set(zip(overview.claim, overview.part))
    assert parts == set(TESTABLE) | NOT_TESTABLE
    assert len(parts) == len(overview)  # no part twice


@pytest.mark.parametrize("key", sorted(TESTABLE))
def test_each_verdict_is_the_rules_on_the_stored_rows(key, overview):
    experiment, metric, a, b, margin = TESTABLE[key]
    budget = "paper" if key in PAPER_BUDGET else paper_claims.STORED_BUDGET
    found = load_stored(experiment, budget)
    row = overview[(overview.claim == key[0]) & (overview.part == key[1])].iloc[0]
    if found is None and experiment in NOT_RUN_YET:
        assert row.verdict == paper_claims.NOT_STORED, row.verdict
        assert f"results/{experiment}-{budget}.csv" in row.reason
        assert row["95% interval"] == paper_claims.MISSING
        return
    assert found is not None, f"results/{experiment}-{budget}.csv is missing or stale"
    df, provenance = found
    if "point_hashes" in provenance:  # stored point by point: a point may not be run yet
        if a["variant"] not in {v for _, v in provenance.get("completed", [])}:
            assert row.verdict == paper_claims.NOT_STORED, (key, row.verdict)
            return
    elif "completed" in provenance:  # Table 1, stored cell by cell: a cell may not be run yet
        done = {tuple(c) for c in provenance["completed"]}
        absent = [s["method"] for s in (a, b) if (s["task"], s["method"]) not in done]
        if absent:
            assert row.verdict == paper_claims.NOT_STORED, (key, row.verdict)
            assert all(m in row.reason for m in absent), row.reason
            return
    expected = stats.decide(_per_seed(df, metric, a), _per_seed(df, metric, b), margin)
    # the rule's own verdict; the evidence rule may then mark the part superseded
    assert row["rule verdict"] == expected.verdict, (key, row["95% interval"])
    if row["superseded by"]:
        assert row.verdict == paper_claims.SUPERSEDED_VERDICT
    else:
        assert row.verdict == expected.verdict
    assert row.seeds == expected.n_seeds
    digits = 3 if metric == "trajectory_distance" else 0 if metric == "return" else 1
    assert row["95% interval"].startswith(
        f"[{expected.low:+.{digits}f}, {expected.high:+.{digits}f}]")
    assert row["mean difference"] == f"{expected.mean_difference:+.{digits}f}"
    assert row["rule verdict"] in stats.VERDICTS


def test_parts_the_stored_results_cannot_test_say_why_and_get_no_verdict(overview):
    rows = overview[overview.verdict == paper_claims.NOT_TESTABLE]
    assert set(zip(rows.claim, rows.part)) == NOT_TESTABLE
    assert (rows.reason.str.len() > 20).all()
    assert (rows["95% interval"] == "—").all()
    speed = rows[rows.claim == "C11"]
    assert speed.ours.str.contains("one run").all()  # what we measured, without a verdict


def test_the_page_markdown_links_every_claim_to_its_chapter(overview):
    text = claims_markdown.claims_markdown()
    for c in paper_claims.CLAIMS:
        assert f"**{c.id}** {c.text}" in text
        assert f"<../notebooks/{c.chapter}>" in text
    assert text.count("**not testable here** [") == len(NOT_TESTABLE)
    for verdict in set(overview.verdict):
        assert f"**{verdict}**" in text
    assert f"Of the {len(overview)} parts" in text
    decided = overview[overview["95% interval"] != paper_claims.MISSING].iloc[0]
    assert decided["95% interval"].replace(", ", ",\u00a0") in text  # one line in a cell


def test_the_page_is_in_the_book_and_linked_from_the_landing_page():
    import yaml

    toc = yaml.safe_load((ROOT / "_toc.yml").read_text())
    assert "book/claims" in [ch["file"] for part in toc["parts"] for ch in part["chapters"]]
    assert "{claims-table}" in (ROOT / "book" / "claims.md").read_text()
    assert "{doc}`claims`" in (ROOT / "book" / "intro.md").read_text()


def test_a_run_repeated_by_a_larger_one_is_superseded_and_not_counted(overview):
    """The evidence rule: C1's 5-seed Table 1 cell is seeds 1-5 of the 10-seed run, which
    decides; the page does not count the smaller one among the verdicts."""
    old = overview[overview.part.isin(list(paper_claims.SUPERSEDED))]
    assert not old.empty and (old.verdict == paper_claims.SUPERSEDED_VERDICT).all()
    assert old["family-wise verdict"].eq(paper_claims.MISSING).all()
    text = claims_markdown.claims_markdown()
    counted = overview.verdict.isin(paper_claims.DECIDED).sum()
    assert f"with {counted} parts tested" in text  # the family-wise sentence counts them


def test_holm_is_the_step_down_adjustment():
    from dbc_book.stats import holm

    adjusted = holm([0.01, 0.04, 0.03, 0.5])
    assert list(adjusted.round(6)) == [0.04, 0.09, 0.09, 0.5]


def _said(text: str, rows: pd.DataFrame) -> None:
    """Each row's difference and interval appear in ``text`` as the landing page writes
    them (the rule's numbers, read from the stored results, not typed in)."""
    for d, i in zip(rows["mean difference"], rows["95% interval"]):
        said = re.escape(d) + r"( points)? " + re.escape(stats.interval_on_one_line(i))
        assert re.search(said, text), (d, i)


def test_findings_in_detail_states_the_stored_comparisons():
    from dbc_book.experiments import ablations, authors_settings, paired_studies

    text = claims_markdown.findings_in_detail()
    ten = load_stored("maze_power", "book")
    _said(text, paired_studies.maze_power_claims(ten[0]))
    lam = ablations.lambda_claims(load_stored("lambda", "book")[0])
    gains = lam[lam["the paper's claim"].str.endswith("> BC") & (lam.verdict == "reproduced")]
    _said(text, gains)
    lap = load_stored("lambda_authors_protocol", "book")
    if lap is not None:  # under the authors' protocol: the same weights, and its own gains
        t = ablations.lambda_claims(lap[0])
        same = t[t["the paper's claim"].isin(gains["the paper's claim"])]
        assert len(same) == len(gains)
        _said(text, same)
        _said(text, t[t["the paper's claim"].str.endswith("> BC") & (t.verdict == "reproduced")])
    for budget in ("book", "paper"):  # C1 with the authors' settings: parts (a) to (d)
        found = load_stored("authors_settings", budget)
        if found is not None:  # (b2) is stated by what it does, the rate alone (below)
            parts = authors_settings.claims(found[0])
            _said(text, parts[~parts.point.str.contains(authors_settings.RATE_NOTE)])
    if found is not None:  # and what the training length and rate do, (c) against (b)
        book = load_stored("authors_settings", "book")[0]
        _said(text, authors_settings.length_comparison(book, found[0]).iloc[:1])
        apart = authors_settings.rate_comparisons(book, found[0])
        if len(apart) == 6:  # the rate alone (b2 − b) and the length alone (c − b2)
            _said(text, apart.iloc[[0, 3]])
    if load_stored("authors_settings", "paper") is None:
        assert "the authors' own training length is not yet stored" in text


def test_findings_in_detail_states_table2_and_the_normalization_under_the_authors_protocol():
    """The sentence on the reruns on maze.pt under the authors' MAZE protocol: the
    normalization's difference and interval, and Table 2's verdicts (C5, C6) counted from
    its own claims table, each where stored."""
    from dbc_book.experiments import ablations, generative_models

    text = claims_markdown.findings_in_detail()
    norm = load_stored("normalization_authors_protocol", "book")
    if norm is not None:
        r = ablations.normalization_claims(norm[0]).iloc[0]
        assert (f"the normalization's gain (C8) is {r['mean difference']} points "
                f"{interval_on_one_line(r['95% interval'])}, *{r.verdict}*") in text
    table2 = load_stored("generative_models_authors_protocol", "book")
    if table2 is not None:
        t = generative_models.table2_claims(table2[0])
        t = t[t["the paper's claim"].str.contains("DM is the best guide|with BC > without BC")]
        v = t.verdict.value_counts()
        assert (f"Table 2's {len(t)} orderings (C5, C6) come out {v.get('reproduced', 0)} "
                f"reproduced, {v.get('contradicted', 0)} contradicted, "
                f"{v.get('inconclusive', 0)} inconclusive") in text


def test_findings_in_detail_says_whether_the_authors_loop_explains_their_weaker_bc(monkeypatch):
    """Part (d), once stored: its DBC − BC, and BC under their loop against ours ((d)
    against (c), seed by seed), in words that follow the rule's verdict."""
    from dbc_book import claims_markdown
    from dbc_book.budget import get_budget
    from dbc_book.experiments import authors_settings as au
    from dbc_book.experiments.base import COLUMNS

    config = au.AuthorsSettingsConfig.from_budget(get_budget("paper"))
    variants = {p.name: p.variant for p in config.points()}

    def rows(variant, pairs):  # {seed: (BC, DBC)}
        return [("authors_settings", "maze", m, variant, seed, "success_rate", v)
                for seed, pair in pairs.items() for m, v in zip(("BC", "DBC"), pair)]

    c = {1: (90, 92), 2: (88, 91), 3: (91, 90), 4: (89, 93), 5: (90, 91)}
    for d_bc, said in (((80, 79, 81, 78, 82), "so their loop explains part"),
                       ((90, 89, 91, 90, 88), "cannot tell from zero")):
        d = {s: (bc, 90.0) for s, bc in zip(c, d_bc)}
        df = pd.DataFrame(rows(variants["c"], c) + rows(variants["d"], d), columns=COLUMNS)
        monkeypatch.setattr(claims_markdown, "load_stored", lambda name, budget: (df, {}))
        overview = pd.DataFrame([{"claim": "C1", "part": "(d) their loop", "verdict":
                                  "reproduced", "ours": "90.0 ± 0.0 vs 80.0 ± 1.6",
                                  "seeds": 5, "mean difference": "+10.0",
                                  "95% interval": "[+8.0, +12.0]"}])
        text = " ".join(claims_markdown._exact_pipeline(overview))
        assert "their Adam eps" in text and "*reproduced*" in text and said in text, text


def test_a_verdict_reads_the_same_on_every_page():
    """One rendering: the rule's verdict, or a superseded part with its run and its own
    verdict; the chapters' table marks the same row the Claims page supersedes."""
    from dbc_book import chapters
    from dbc_book.experiments import table1
    from dbc_book.paper_claims import superseded_rows, verdict_words
    from dbc_book.results import load_stored

    assert verdict_words("reproduced") == "reproduced"
    assert verdict_words("superseded", "contradicted", "the 10-seed run") == (
        "superseded by the 10-seed run (alone: contradicted)")
    assert superseded_rows("benchmark") == {("maze", "DBC > BC"): "the 10-seed run"}
    shown = []
    chapters._show, old = shown.append, chapters._show
    try:
        chapters.show_verdict(table1.table1_claims(load_stored("benchmark", "book")[0]),
                              prefix="task", experiment="benchmark")
    finally:
        chapters._show = old
    view, text = shown[0].df, shown[1].data
    maze_bc = view[(view.task == "maze") & (view["the paper's claim"] == "DBC > BC")]
    assert maze_bc.verdict.tolist() == [
        "superseded by the 10-seed run (alone: contradicted)"]
    contradicted = text.split("**Contradicted:**")[1].split("\n")[0]
    assert "maze: DBC > BC" not in contradicted and "maze: DBC > BC." in text.split(
        "**Superseded**")[1]


def test_superseded_rows_reads_the_stored_results_once_per_state_of_the_folder(
        monkeypatch, tmp_path):
    """Every verdict table of a chapter asks which rows are superseded: the overview of
    every stored result is computed once, and again only for another folder or a
    rewritten result."""
    from dbc_book.results import RESULTS_ENV

    calls = []
    overview = paper_claims.claims_overview

    def counted():
        calls.append(1)
        return overview()

    monkeypatch.setattr(paper_claims, "claims_overview", counted)
    paper_claims._superseded_by_experiment.cache_clear()
    by = {("maze", "DBC > BC"): "the 10-seed run"}
    assert paper_claims.superseded_rows("benchmark") == by
    paper_claims.superseded_rows("benchmark")["mutated"] = "by a caller"
    assert paper_claims.superseded_rows("benchmark") == by  # a copy each time
    assert paper_claims.superseded_rows("lambda") == {}
    assert len(calls) == 1
    monkeypatch.setenv(RESULTS_ENV, str(tmp_path))  # a new folder, nothing stored
    assert paper_claims.superseded_rows("benchmark") == {}
    assert len(calls) == 2
    import shutil

    from dbc_book.provenance import REPO_ROOT

    for suffix in (".csv", ".json"):  # a result stored there
        shutil.copy(REPO_ROOT / "results" / f"lambda-book{suffix}", tmp_path)
    assert paper_claims.superseded_rows("benchmark") == {}
    assert len(calls) == 3
    monkeypatch.delenv(RESULTS_ENV)
    assert paper_claims.superseded_rows("benchmark") == by and len(calls) == 3
