"""The rendered book speaks a reader's words: no page shows the code's internal names.

Scans the built HTML of every page of the table of contents (the staged build of
``test_book.py``), its prose and its cells' visible output, for the words of
:data:`INTERNAL_WORDS` (issue 38), and fails naming each page and word. Left out: the
code a reader runs (code cells' sources and the shell commands), which must name the
code's budgets and variables; and the appendix "Where the numbers come from", whose
purpose is the commits, configuration hashes and commands of the stored results.
"""

import re
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from stage_book import ROOT, build_once  # noqa: E402

from dbc_book.budget import READER_NAMES  # noqa: E402

bs4 = pytest.importorskip("bs4")  # installed with the book's theme (pydata-sphinx-theme)

STAGE = ROOT / "_stage" / "book"

# Every internal word in one place: its pattern, and why a reader should not see it.
INTERNAL_WORDS: dict[str, str] = {
    r"\bsmoke\b": f"a budget's name in the code (readers read '{READER_NAMES['smoke']}')",
    r"\bbudget[ -]book\b|\bbook[ -]budget\b|\bbudget=book\b":
        f"a budget's name in the code (readers read '{READER_NAMES['book']}')",
    r"\bpaper[ -]budget\b|\bbudget[ -]paper\b":
        f"a budget's name in the code (readers read '{READER_NAMES['paper']}')",
    r"\bdbc-lite-v\d+\b": "a protocol id of the stored results",
    r"\b(?=[0-9a-f]*[0-9])(?=[0-9a-f]*[a-f])[0-9a-f]{7,40}\b":
        "a commit or configuration hash (provenance, not a result)",
    # (not a path such as the authors' configs/maze/dbc.yaml)
    r"(?<![\w/])(?:maze|fetch_pick|fetch_push|walker|spiral|open_maze)/[a-z_]+\b(?![./])":
        "a stored model's key (readers read what trained it)",
    r"\bpieces?\b": "the unit of a parallel run in the code (readers read 'runs')",
    r"\bBudget\(": "the code's budget object",
    r"\bDBC_LITE_[A-Z_]+\b": "an environment variable (only the commands name them)",
}

# The page that lists what checks a stored result: its commits and hashes are its content.
PROVENANCE_PAGE = "book/where_numbers_come_from"
# Pages where inline code may name the code's words: the page that tells how to run it.
CODE_NAMES_ALLOWED = {"book/run_it_yourself"}
# Inline code that is a command (or a command's option) a reader types.
COMMAND = re.compile(r"(python|make|pip|jupyter-book) |--[a-z]")


def reader_text(html: str, page: str) -> str:
    """What a reader of ``page`` reads: the article's prose and its cells' output, on one
    line (a code span's words are split over elements)."""
    soup = bs4.BeautifulSoup(html, "html.parser")
    article = soup.select_one("article.bd-article") or soup.body
    for node in article.select("div.cell_input"):
        node.decompose()
    for node in article.select("div.highlight, pre"):
        if node.find_parent("div", class_="cell_output") is None:
            node.decompose()  # a shell command or a listing outside a cell's output
    for node in article.select("code"):
        if page in CODE_NAMES_ALLOWED or COMMAND.match(" ".join(node.get_text(" ").split())):
            node.decompose()  # a command the reader types names the code's budgets
    return " ".join(article.get_text(" ").split())


def internal_words(text: str) -> list[tuple[str, str]]:
    """(word found, its context) for every internal word of :data:`INTERNAL_WORDS`."""
    found = []
    for pattern in INTERNAL_WORDS:
        for m in re.finditer(pattern, text):
            context = " ".join(text[max(m.start() - 40, 0):m.end() + 40].split())
            found.append((m.group(0), context))
    return found


def scan(html_dir: Path, pages: list[str]) -> dict[str, list[tuple[str, str]]]:
    """The internal words of every page of ``pages`` built under ``html_dir``."""
    return {page: internal_words(reader_text((html_dir / f"{page}.html").read_text(), page))
            for page in pages}


def test_the_word_list_finds_what_it_names():
    said = ("the budget smoke; the book budget; the paper budget; dbc-lite-v1; "
            "commit 3f9a2c1d; maze/bc; "
            "the pieces; Budget(name=...); DBC_LITE_BUDGET")
    assert len(internal_words(said)) == len(INTERNAL_WORDS)
    assert internal_words("the quick check, the book's settings, 10,000 steps, 1e-3, "
                          "λ = 5, seed 1, results, the authors' settings") == []


@pytest.mark.slow
@pytest.mark.xdist_group("book")  # reads test_book's build, in the same worker
def test_no_page_shows_internal_words():
    from test_browser import toc_pages

    if build_once(STAGE).returncode != 0:  # test_book_builds_without_warnings says why
        pytest.fail("the staged book does not build")
    found = {page: words for page, words in
             scan(STAGE / "_build" / "html",
                  [p for p in toc_pages() if p != PROVENANCE_PAGE]).items() if words}
    assert not found, "internal words on the rendered pages:\n" + "\n".join(
        f"{page}: {word!r} ({why_internal(word)}) in '…{context}…'"
        for page, words in found.items() for word, context in words)


def why_internal(word: str) -> str:
    """Why ``word`` is internal: the reason of the first pattern that matches it."""
    return next(why for pattern, why in INTERNAL_WORDS.items() if re.search(pattern, word))
