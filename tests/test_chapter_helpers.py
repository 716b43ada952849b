"""The helpers the chapters show results with (dbc_book.chapters)."""

import html

import numpy as np
import pandas as pd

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
    assert len(shown) == 1 and "smoke budget" in shown[0].text
    assert "not a result" in shown[0].title


def test_show_source_starts_at_the_def_line(capsys):
    chapters.show_source(policy.bc_loss)
    assert capsys.readouterr().out.startswith("def bc_loss(")
    chapters.show_source(stacked_training.train_policies_batched, start="    for step in tqdm")
    out = capsys.readouterr().out
    assert out.startswith("def train_policies_batched(") and "\n    ...\n    for step in tqdm" in out


def test_results_at_a_glance_reads_every_stored_experiment():
    df = landing_page.results_at_a_glance().df
    assert set(df.chapter) == {"3", "4", "5", "6", "7", "8"}
    assert (df["ours (mean ± std)"] != chapters.MISSING).all(), \
        df[df["ours (mean ± std)"] == chapters.MISSING]
    assert not df.isna().any().any()
    markdown = landing_page.glance_markdown()
    assert "{doc}`chapter 8 <../notebooks/08_benchmark>`" in markdown
    assert markdown.count("\n") == len(df) + 1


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
