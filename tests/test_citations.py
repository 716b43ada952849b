"""The book, the README and the library cite only what a reader can open: the paper
(section, equation, table), the authors' code (a file), or a page of the book. Notes the
developers keep outside the repository (their "REFERENCE" and "DESIGN" documents) are
never cited."""

import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
UNREADABLE = re.compile(r"\bREFERENCE\b|\bDESIGN\b")


def reader_facing_texts():
    for path in sorted((ROOT / "book").glob("*.md")):
        yield path, path.read_text()
    yield ROOT / "README.md", (ROOT / "README.md").read_text()
    for path in sorted((ROOT / "notebooks").glob("*.ipynb")):
        cells = json.loads(path.read_text())["cells"]
        yield path, "\n".join("".join(c["source"]) for c in cells)
    for package in ("dbc_lite", "dbc_book"):
        for path in sorted((ROOT / package).rglob("*.py")):
            yield path, path.read_text()


@pytest.mark.parametrize("path,text", list(reader_facing_texts()),
                         ids=lambda v: v.name if isinstance(v, Path) else "")
def test_no_citation_a_reader_cannot_follow(path, text):
    hits = [f"line {text[:m.start()].count(chr(10)) + 1}: "
            f"{text[max(0, m.start() - 30):m.end() + 10]!r}" for m in UNREADABLE.finditer(text)]
    assert not hits, f"{path.relative_to(ROOT)} cites a document outside the repository: {hits}"
