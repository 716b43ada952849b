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


# A caption says what trained its figure, in a reader's words: how long and which seeds
# ("10,000 steps, seed 1"; "stored runs (10,000 steps each), 5 seeds"). Figures of data
# alone (demonstrations, the noise schedule) name no training and need neither.
TRAINED = re.compile(r"trained|\bfit\b|\brun\b|runs\b|loss|samples|success|speed|error|DBC − BC",
                     re.IGNORECASE)
STEPS = re.compile(r"\b\d{1,3}(,\d{3})* (training )?steps\b")
SEEDS = re.compile(r"\bseeds?\b")


def captions(name: str) -> list[tuple[str, str]]:
    nb = json.loads((SOURCE / name).read_text())
    return [(c["id"], c["metadata"]["mystnb"]["figure"]["caption"]) for c in nb["cells"]
            if c.get("metadata", {}).get("mystnb", {}).get("figure", {}).get("caption")]


def untold_training(caption: str) -> bool:
    return bool(TRAINED.search(caption)) and not (STEPS.search(caption)
                                                  and SEEDS.search(caption))


@pytest.mark.parametrize("name", CHAPTERS)
def test_captions_say_what_trained_the_figure(name):
    untold = [f"{cid}: {cap[:70]!r}" for cid, cap in captions(name) if untold_training(cap)]
    assert not untold, f"{name}: captions without the training's steps and seeds: {untold}"


def test_untold_training_tells_data_from_trained_figures():
    assert untold_training("Samples of the DDPM fit above against the data.")
    assert untold_training("MAZE success rate of the stored runs, 3 seeds.")  # no length
    assert not untold_training("The DDPM fit above (10,000 steps, seed 1).")
    assert not untold_training("The expert's 100 demonstrations in the MAZE.")
