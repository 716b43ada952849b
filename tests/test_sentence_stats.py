"""``tools/sentence_stats.py`` counts only prose, and the book's prose stays plain: a chapter
median of at most 20 words a sentence, and at most 10 sentences over 45 words in the whole
book (issue 38)."""

from __future__ import annotations

import importlib.util
import statistics
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
_spec = importlib.util.spec_from_file_location("sentence_stats", ROOT / "tools" / "sentence_stats.py")
sentence_stats = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(sentence_stats)

MAX_MEDIAN = 20
MAX_LONG = 10  # sentences over LONG words, in the whole book
LONG = 45

PAGE = """(label)=
# A heading that is long enough to count as a sentence if headings were not skipped

The first sentence has six words. The second one, with $x = 1.5$ and `f(a.b)`, has ten words.

```python
x = 1  # Code. Is skipped. Entirely here.
```

$$L = \\lVert a - b \\rVert^2. Not prose.$$

| a table | row. Also skipped. |
|---|---|

:::{admonition} Title
:class: tip

Inside a box, prose counts. See Fig. 2 and Eq. 5 for more.
:::

- a list item without a full stop
- Another item. It has two sentences
"""


def test_only_prose_is_counted_and_split_at_sentence_ends(tmp_path):
    page = tmp_path / "page.md"
    page.write_text(PAGE)
    found = sentence_stats.chapter_sentences(page)
    assert found == [
        "The first sentence has six words.",
        "The second one, with $x = 1.5$ and `f(a.b)`, has ten words.",
        "Inside a box, prose counts.",
        "See Fig. 2 and Eq. 5 for more.",
        "a list item without a full stop",
        "Another item.",
        "It has two sentences",
    ]
    assert [len(sentence_stats.words(s)) for s in found[:2]] == [6, 10]


def test_a_bad_path_is_named(tmp_path):
    bad = tmp_path / "chapter.txt"
    bad.write_text("Some words.")
    with pytest.raises(SystemExit, match="chapter.txt: not a notebook"):
        sentence_stats.main_with([str(bad)])


def _book_counts() -> dict[str, list[int]]:
    return {p.name: [len(sentence_stats.words(s)) for s in sentence_stats.chapter_sentences(p)]
            for p in sentence_stats.default_chapters()}


def test_every_chapter_has_a_median_of_at_most_20_words_a_sentence():
    dense = {name: statistics.median(n) for name, n in _book_counts().items()
             if n and statistics.median(n) > MAX_MEDIAN}
    assert not dense, f"chapters with a median over {MAX_MEDIAN} words a sentence: {dense}"


def test_the_book_has_at_most_10_sentences_over_45_words():
    long = sum(1 for n in _book_counts().values() for k in n if k > LONG)
    assert long <= MAX_LONG, (f"{long} sentences run over {LONG} words (at most {MAX_LONG}): "
                              "python tools/sentence_stats.py lists them")
