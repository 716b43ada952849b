"""Every chapter notebook follows the book's conventions, so that people can teach from
it: opens with what the reader will learn and its run time, links to the notation page, ends with a summary and exercises whose
worked solutions are tagged, and is listed in the table of contents."""

import json
import re
from pathlib import Path

import pytest
import yaml

ROOT = Path(__file__).resolve().parent.parent
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))


def _text(cell) -> str:
    return "".join(cell["source"])


@pytest.mark.parametrize("path", NOTEBOOKS, ids=lambda p: p.name)
def test_chapter_conventions(path):
    cells = json.loads(path.read_text())["cells"]
    ids = [cell.get("id") for cell in cells]
    # nbformat 4.5 requires an id on every cell (a missing one is a warning now, an error
    # in later nbformat versions)
    assert None not in ids and len(set(ids)) == len(ids), \
        f"{path.name}: a cell id is missing or repeated"
    first = _text(cells[0])
    assert first.startswith("# "), "the first cell is the chapter title"
    assert "What you will learn" in first and "Run time" in first
    everything = "\n".join(_text(c) for c in cells)
    assert "{ref}`notation`" in everything, "link to the notation page"
    assert "## Summary" in everything and "## Exercises" in everything
    exercise_cell = next(_text(c) for c in cells if "## Exercises" in _text(c))
    n_exercises = len(re.findall(r"^\d+\. ", exercise_cell.split("## Exercises", 1)[1], re.M))
    solutions = [c for c in cells if "solution" in c["metadata"].get("tags", [])]
    assert 2 <= n_exercises <= 4, f"{n_exercises} exercises"
    assert len([c for c in solutions if c["cell_type"] == "markdown"]) >= n_exercises, \
        "each exercise has a worked solution"
    for cell in solutions:
        if cell["cell_type"] == "code":
            assert "hide-cell" in cell["metadata"]["tags"], "code solutions are hidden"
        else:
            assert ":::{dropdown}" in _text(cell), "markdown solutions are hidden dropdowns"


def test_every_notebook_is_in_the_table_of_contents():
    toc = yaml.safe_load((ROOT / "_toc.yml").read_text())
    files = {ch["file"] for part in toc["parts"] for ch in part["chapters"]}
    for path in NOTEBOOKS:
        assert f"notebooks/{path.stem}" in files, f"{path.name} is not in _toc.yml"


DRAWS = re.compile(r"plt\.show\(")
# What a reader must not meet in the prose: the budgets' code names, protocol
# ids and commit hashes belong in the collapsed provenance and on the page that names them.
BANNED = re.compile(r"\bsmoke\b|dbc-lite-v1|"
                    r"\b(?=[0-9a-f]*\d)(?=[0-9a-f]*[a-f])[0-9a-f]{7,40}\b", re.I)
GLOSSARY = "run_it_yourself.md"  # the page that names the budgets as the code does


def _prose(text: str) -> str:
    return re.sub(r"```.*?```", "", text, flags=re.S)  # commands may name them


def test_every_figure_has_a_caption_and_no_caption_is_used_twice():
    seen: dict[str, str] = {}
    missing = []
    for path in NOTEBOOKS:
        for i, cell in enumerate(json.loads(path.read_text())["cells"]):
            if cell["cell_type"] != "code" or not DRAWS.search(_text(cell)):
                continue
            figure = cell["metadata"].get("mystnb", {}).get("figure", {})
            caption = figure.get("caption", "").strip()
            if not caption or not figure.get("name"):
                missing.append(f"{path.name} cell {i}")
                continue
            assert caption not in seen, f"{path.name} cell {i}: caption also used by {seen[caption]}"
            seen[caption] = f"{path.name} cell {i}"
    assert not missing, f"figures without a caption (mystnb.figure.caption): {missing}"


def test_the_prose_names_no_budget_protocol_id_or_commit():
    hits = []
    for path in NOTEBOOKS:
        for i, cell in enumerate(json.loads(path.read_text())["cells"]):
            if cell["cell_type"] == "markdown":
                hits += [f"{path.name} cell {i}: {m.group()!r}"
                         for m in BANNED.finditer(_prose(_text(cell)))]
    for path in sorted((ROOT / "book").glob("*.md")):
        if path.name != GLOSSARY:
            hits += [f"{path.name}: {m.group()!r}" for m in BANNED.finditer(_prose(path.read_text()))]
    assert not hits, f"plumbing words in the prose: {hits}"
