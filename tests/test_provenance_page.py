"""The appendix "Where the numbers come from" (dbc_book.provenance_page): one row per stored
result a page shows, with the provenance that lets a reader check it."""

from __future__ import annotations

import json

import pytest

from dbc_book import provenance_page
from dbc_book.results import StoredResultError, results_dir


def _write(directory, name, budget, **fields):
    record = {"experiment": name, "budget": budget, "seeds": [1, 2, 3],
              "git_commit": "0123456789abcdef0123", "config_hash": f"hash-{name}",
              "date": "2026-12-20T10:00:00+00:00", "wall_seconds": 5400.0,
              "machine": {"name": "AMD EPYC, 1 torch threads, no GPU"}, "csv_rows": 12,
              **fields}
    (directory / f"{name}-{budget}.json").write_text(json.dumps(record))


def test_each_shown_result_has_one_row_with_what_checks_it(tmp_path):
    _write(tmp_path, "lambda", "book")
    _write(tmp_path, "authors_settings", "paper", wall_seconds=600.0, machine={})
    _write(tmp_path, "lambda", "smoke")  # the tests' reference: not a page's number
    rows = provenance_page.stored_results(tmp_path)
    assert [(r["result"], r["settings"]) for r in rows] == [
        ("authors_settings", "the authors' settings"), ("lambda", "the full budget")]
    lam = rows[1]
    assert (lam["seeds"], lam["run time"], lam["commit"], lam["configuration"]) == (
        3, "1.5 h", "0123456789ab", "hash-lambda")
    assert rows[0]["run time"] == "10 min" and rows[0]["machine"] == "machine not recorded"
    text = provenance_page.appendix_markdown(tmp_path)
    assert "`python -m dbc_book reproduce lambda --budget book`" in text
    assert "smoke" not in text


def test_every_stored_result_of_the_book_is_listed():
    names = {p.stem for p in results_dir().glob("*.json")
             if not p.stem.endswith("-smoke")}
    rows = provenance_page.stored_results()
    assert {f"{r['result']}-{'book' if 'full' in r['settings'] else 'paper'}"
            for r in rows} == names


def test_a_corrupt_record_is_named(tmp_path):
    (tmp_path / "maze-book.json").write_text("[1, 2]")
    with pytest.raises(StoredResultError, match="maze-book.json"):
        provenance_page.stored_results(tmp_path)


def test_a_pages_machine_reads_in_words(monkeypatch):
    """A stored machine name as a page shows it: one thread in the singular, also in names
    stored before the singular was mended; a record without a name says so."""
    import torch

    from dbc_book.provenance import machine_name, machine_words

    assert machine_words({"name": "AMD EPYC, 1 torch threads, no GPU"}) == \
        "AMD EPYC, 1 torch thread, no GPU"
    assert machine_words("Intel, 2 torch threads, no GPU") == "Intel, 2 torch threads, no GPU"
    assert machine_words({"processor": "x86_64"}) == "machine not recorded (x86_64)"
    assert machine_words(None) == "machine not recorded"
    monkeypatch.setattr(torch, "get_num_threads", lambda: 1)
    assert ", 1 torch thread, " in machine_name()
