"""The helpers the chapters show results with (dbc_book.chapters)."""

import html

import numpy as np
import pandas as pd
import pytest

from dbc_book import chapters, landing_page

from dbc_lite import stacked_training
from dbc_lite.core import policy
from dbc_book.budget import get_budget


def test_table_drops_a_plain_index_and_shows_missing_values_as_a_dash():
    df = pd.DataFrame({"method": ["BC", "DBC"], "ours": ["94.0 ± 1.0", "93.7 ± 0.6"],
                       "paper": [79.35, np.nan]})
    html = chapters.table(df)._repr_html_()
    assert "<th></th>" not in html and ">0<" not in html, "the index is not a column"
    assert ">—<" in html and "nan" not in html.lower()
    assert "94.0\u00a0±\u00a01.0" in html, "mean ± std must not wrap"


def test_table_keeps_an_interval_on_one_line_and_the_claim_column_readable():
    df = pd.DataFrame({"the paper's claim": ["EBM: with BC > without BC"],
                       "difference [95% interval]": ["+91.0 [+88.8, +92.8]"]})
    html = chapters.table(df)._repr_html_()
    assert "[+88.8,\u00a0+92.8]" in html, "an interval must not wrap"
    assert "td:first-child {min-width" in html


def test_table_keeps_row_labels_as_a_named_column():
    df = pd.DataFrame({"success": [1.0, 2.0]}, index=pd.Index(["BC", "DBC"], name="method"))
    shown = chapters.table(df).df
    assert list(shown.columns) == ["method", "success"] and list(shown.method) == ["BC", "DBC"]


def test_table_never_truncates_long_text():
    claim = "DM without BC > the best other guide without BC (paper: GAN; ours: GAN) " * 2
    shown = chapters.table(pd.DataFrame({"claim": [claim.strip()]}))._repr_html_()
    assert html.escape(claim.strip()) in shown


def test_live_notice_only_warns_at_smoke(capsys, monkeypatch):
    shown = []
    monkeypatch.setattr(chapters, "_show", shown.append)
    chapters.live_notice(get_budget("smoke"))
    chapters.live_notice(get_budget("paper"))
    assert len(shown) == 1 and "a quick check" in shown[0].text
    assert "not a result" in shown[0].title


def test_show_source_starts_at_the_def_line(capsys):
    chapters.show_source(policy.bc_loss)
    assert capsys.readouterr().out.startswith("def bc_loss(")
    chapters.show_source(stacked_training.train_policies_batched, start="    for step in tqdm")
    out = capsys.readouterr().out
    assert out.startswith("def train_policies_batched(") and "\n    ...\n    for step in tqdm" in out


def test_results_at_a_glance_is_twelve_rows_of_the_claims_page():
    """At most 12 rows, each a part of the page "Claims" with its numbers and verdict
    as that page decides them, the first the headline's MAZE comparison."""
    from dbc_book.paper_claims import claims_overview

    df = landing_page.results_at_a_glance().df
    assert len(df) <= 12
    assert (df["ours"] != chapters.MISSING).all(), df[df["ours"] == chapters.MISSING]
    assert not df.isna().any().any()
    overview = claims_overview()
    for (_, label), row in zip(landing_page.GLANCE_PARTS, df.itertuples(index=False)):
        part = landing_page._overview_row(overview, label)
        assert part is not None, label
        assert row.verdict == part.verdict and row.ours.startswith(part.ours)
    first = landing_page.maze_settings().iloc[0]
    assert df.verdict.iloc[0] == first.verdict
    assert df["difference [95% interval]"].iloc[0].startswith(f"{first.difference:+.1f} "
                                                          f"[{first.low:+.1f}, ")
    markdown = landing_page.glance_markdown()
    assert "{doc}`chapter 8 <../notebooks/08_benchmark>`" in markdown
    assert markdown.count("\n") == len(df) + 1


def _said_words(markdown: str) -> list[str]:
    """The words a reader sees of ``markdown`` (a link's target dropped, its text kept)."""
    import re

    text = re.sub(r"\{doc\}`([^`<]*?)\s*<[^>]*>`", r"\1", markdown)
    return re.sub(r"\{doc\}`([^`]*)`", r"\1", text).replace("**", "").split()


def test_what_we_found_is_five_short_bullets_with_its_figure(tmp_path):
    """Issue 38: at most 5 bullets, 250 words and 15 numbers, then the figure; every
    setting of the figure read from the stored results, and the headline's first
    numbers are the figure's first row."""
    import re

    text = landing_page.what_we_found(figure="fig.png")
    bullets, figure = text.split("\n\n```{figure} fig.png")
    assert 1 <= bullets.count("\n- ") + 1 <= 5 and bullets.startswith("- ")
    words = _said_words(bullets)
    numbers = [w for w in words if re.search(r"\d", w)]
    assert len(words) <= 250, len(words)
    assert len(numbers) <= 15, numbers
    settings = landing_page.maze_settings()
    assert len(settings) >= 4  # the book's own and the authors' settings, as stored
    first = settings.iloc[0]
    for value in (first.difference, first.low, first.high, landing_page.paper_maze_gain()):
        assert f"{value:+.1f}" in bullets
    path = landing_page.draw_maze_settings(tmp_path / "maze_settings.png")
    assert path.stat().st_size > 10_000


def test_the_headlines_figure_moves_with_the_stored_results(monkeypatch):
    """The figure's rows are the stored runs' paired differences (no number of its own):
    other stored rows give other rows."""
    from dbc_book.experiments.base import COLUMNS

    rows = [("maze_power", "maze", m, "v", seed, "success_rate", v)
            for seed, pair in {1: (80, 90), 2: (82, 91), 3: (81, 93)}.items()
            for m, v in zip(("BC", "DBC"), pair)]
    df = pd.DataFrame(rows, columns=COLUMNS)
    meta = {"config": {"budget": {"policy_steps": 500}}}
    monkeypatch.setattr(landing_page, "load_stored",
                        lambda name, budget: (df, meta) if name == "maze_power" else None)
    t = landing_page.maze_settings()
    assert len(t) == 1 and t.difference.iloc[0] == pytest.approx(31 / 3)
    assert t.verdict.iloc[0] == "reproduced"
    assert t.steps.iloc[0] == 500  # no steps rows: the budget's length


def test_the_figures_caption_says_how_long_each_setting_trained():
    lengths = landing_page.training_lengths
    assert lengths(pd.DataFrame({"steps": [10_000] * 2})) == \
        "Policies train 10,000 steps in every setting."
    assert lengths(pd.DataFrame({"steps": [10_000] * 3 + [288_000] * 2})) == (
        "Policies train 10,000 steps in the top 3 settings and 288,000 in the bottom 2 "
        "settings.")
    stored = landing_page.maze_settings()
    assert f"{stored.steps.iloc[0]:,} steps" in landing_page.what_we_found(figure="f.png")


def test_a_verdict_is_shown_right_after_its_claim():
    claims = pd.DataFrame({"task": ["maze"], "the paper's claim": ["DBC > BC"],
                           "paper": ["86.99 vs 79.35"], "ours": ["94.3 vs 94.0"], "seeds": [3],
                           "mean difference": ["+0.3"], "95% interval": ["[-1.0, +3.0]"],
                           "verdict": ["inconclusive"]})
    view = chapters.verdict_view(claims, prefix="task")
    assert list(view.columns)[:4] == ["task", "the paper's claim", "verdict",
                                      "difference [95% interval]"]
    assert view["difference [95% interval]"].item() == "+0.3 [-1.0, +3.0]"
    claims["family-wise"] = ["inconclusive"]  # a claims table's own column: after the verdict
    assert list(chapters.verdict_view(claims).columns)[:3] == [
        "the paper's claim", "verdict", "family-wise"]


def test_smoke_or_stored_never_trains_outside_the_smoke_budget(monkeypatch, tmp_path):
    """At the book budget an experiment of an hour is read from results/ or not at all: a
    notice names the command (chapters "DBC" and "Where DBC helps")."""
    from dbc_book import results

    shown = []
    monkeypatch.setattr(chapters, "_show", shown.append)
    monkeypatch.setenv(results.RESULTS_ENV, str(tmp_path))  # nothing stored there
    monkeypatch.setattr(results, "run", lambda *a, **k: (_ for _ in ()).throw(
        AssertionError("it trained")))
    assert chapters.smoke_or_stored("budget_study", get_budget("book")) is None
    assert "reproduce budget_study --budget book" in shown[0].text


def _stored_pair():
    """A small stored result: two methods over three seeds, and its provenance."""
    df = pd.DataFrame({"method": ["BC"] * 3 + ["DBC"] * 3, "seed": [1, 2, 3] * 2,
                       "metric": "success_rate", "value": [90.0, 92.0, 94.0, 95.0, 96.0, 97.0]})
    meta = {"budget": "book", "seeds": [1, 2, 3], "wall_seconds": 120.0, "date": "2026-12-01",
            "machine": {"cpu_count": 2, "torch_threads": 1},
            "config": {"budget": {"eval_episodes": 100, "policy_steps": 10_000,
                                  "dm_steps": 10_000}}}
    return df, meta


def _means(df):
    out = df.groupby("method", as_index=False)["value"].mean()
    return out.assign(note="internal")


def _claims(df):
    from dbc_book.stats import Claim, claims_table, seed_values

    return claims_table([Claim("DBC > BC", "—", seed_values(df, method="DBC"),
                               seed_values(df, method="BC"))])


def test_show_stored_shows_provenance_table_and_verdicts_in_order(monkeypatch):
    """Chapters "Which generative model?" and "Ablations": the line of provenance, the
    chosen columns of the experiment's table, then the verdicts; it hands back the rows,
    the provenance and the whole table for a figure."""
    from IPython.display import Markdown

    df, meta = _stored_pair()
    shown = []
    monkeypatch.setattr(chapters, "_show", shown.append)
    monkeypatch.setattr(chapters, "load_stored", lambda name, budget: (df, meta))
    got = chapters.show_stored("lambda", _means, ["method", "value"], _claims)
    assert isinstance(shown[0], Markdown) and shown[0].data.startswith(
        "Stored results, the full budget: seeds [1, 2, 3], 100 evaluation episodes")
    assert list(shown[1].df.columns) == ["method", "value"]
    assert list(shown[1].df.value) == [92.0, 96.0]
    assert list(shown[2].df["the paper's claim"]) == ["DBC > BC"]  # the verdict table
    assert isinstance(shown[3], Markdown) and "DBC > BC" in shown[3].data
    assert len(shown) == 4
    assert got.df is df and got.meta is meta and "note" in got.table  # the whole table

    shown.clear()
    assert chapters.show_stored("lambda", _means)[2].shape == (2, 3)
    assert len(shown) == 2, "no claims: no verdicts"


def test_show_stored_says_what_is_missing(monkeypatch):
    df, meta = _stored_pair()
    shown = []
    monkeypatch.setattr(chapters, "_show", shown.append)
    monkeypatch.setattr(chapters, "load_stored", lambda name, budget: (df, meta))
    with pytest.raises(KeyError, match=r"no columns \['paper'\]"):
        chapters.show_stored("lambda", _means, ["method", "paper"])
    assert shown == [], "nothing is shown before the error"
    monkeypatch.setattr(chapters, "load_stored", lambda name, budget: None)
    assert chapters.show_stored("lambda", _means) is None
    assert "reproduce lambda --budget book" in shown[0].text
