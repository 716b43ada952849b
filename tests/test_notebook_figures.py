"""Every figure the chapters draw is in their committed outputs, which the book renders
(made at the default settings by ``python -m dbc_book refresh-notebooks``). For each
chapter this checks that

- every cell that draws (calls ``plt.show``, a ``plotting.*`` function, or ends on a
  figure) has an ``image/png`` output, and no output is a figure's bare text repr
  (``<Figure size ...>``), which is what a non-inline backend leaves behind;
- the chapter renders at least as many images as its metadata declares
  (``"dbc_lite": {"figures": N}``), and every chapter declares at least one.

The declared counts are the teacher edition's; the student edition drops the solution
cells (``make test`` checks it without running it:
:func:`dbc_book.student.names_only_solutions_define`).
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
SOURCE = ROOT / "notebooks"
EXECUTED = {"committed": SOURCE}  # what the book renders (dbc_book.notebook_outputs)
DRAWS = re.compile(r"plt\.show\(|\bplotting\.\w+\(")
LAST_LINE_IS_FIGURE = re.compile(r"^(fig|ax|axes|figure)(\.figure)?\s*$")
FIGURE_REPR = re.compile(r"<Figure size [\d.x]+ with \d+ Axes>")
CHAPTERS = sorted(p.name for p in SOURCE.glob("*.ipynb"))


def declared_figures(name: str) -> int:
    return json.loads((SOURCE / name).read_text())["metadata"]["dbc_lite"]["figures"]


def _executed(path: Path) -> bool:
    nb = json.loads(path.read_text())
    return any(c.get("outputs") for c in nb["cells"] if c["cell_type"] == "code")


def executed_notebooks() -> list[tuple[str, Path]]:
    found = [(label, path) for label, folder in EXECUTED.items()
             for path in sorted(folder.glob("*.ipynb")) if _executed(path)]
    return found


def draws(source: str) -> bool:
    lines = [ln for ln in source.strip().splitlines() if ln.strip() and not ln.startswith("#")]
    return bool(DRAWS.search(source)) or bool(lines and LAST_LINE_IS_FIGURE.match(lines[-1]))


def images(cell: dict) -> int:
    return sum("image/png" in out.get("data", {}) for out in cell.get("outputs", []))


def figure_reprs(cell: dict) -> list[str]:
    texts = []
    for out in cell.get("outputs", []):
        if "image/png" in out.get("data", {}):
            continue  # the text is only the image's fallback
        text = out.get("data", {}).get("text/plain", "") or out.get("text", "")
        texts += FIGURE_REPR.findall("".join(text))
    return texts


def test_every_chapter_declares_its_figures():
    for name in CHAPTERS:
        meta = json.loads((SOURCE / name).read_text())["metadata"]
        assert meta.get("dbc_lite", {}).get("figures", 0) >= 1, \
            f"{name}: metadata must declare 'dbc_lite': {{'figures': N}} with N >= 1"


def test_every_chapter_has_committed_outputs():
    """The checks below would pass on a chapter without outputs."""
    assert {p.name for _, p in executed_notebooks()} == set(CHAPTERS)


@pytest.mark.parametrize("label,path", executed_notebooks(),
                         ids=lambda v: v if isinstance(v, str) else v.name)
def test_drawing_cells_render_an_image(label, path):
    nb = json.loads(path.read_text())
    missing, reprs = [], []
    for i, cell in enumerate(nb["cells"]):
        if cell["cell_type"] != "code":
            continue
        source = "".join(cell["source"])
        if draws(source) and not images(cell):
            missing.append(f"cell {i}: {source.strip().splitlines()[0][:60]!r}")
        reprs += [f"cell {i}: {r}" for r in figure_reprs(cell)]
    assert not missing, f"{label} {path.name}: drawing cells without an image: {missing}"
    assert not reprs, f"{label} {path.name}: figures shown as text, not drawn: {reprs}"


@pytest.mark.parametrize("label,path", [(lbl, p) for lbl, p in executed_notebooks()
                                        if lbl != "staged student"],
                         ids=lambda v: v if isinstance(v, str) else v.name)
def test_chapter_renders_its_declared_figures(label, path):
    nb = json.loads(path.read_text())
    count = sum(images(c) for c in nb["cells"] if c["cell_type"] == "code")
    assert count >= declared_figures(path.name), \
        f"{label} {path.name}: {count} images, the chapter declares {declared_figures(path.name)}"
