"""Copy the book's sources into a build folder, as `make book` builds them: the notebooks
with their committed outputs, execution off.

``make test`` executes the staged notebooks once with nbmake at the quick check (their
outputs are not kept: the reader never sees them), then ``test_book.py`` builds the staged
book from the committed outputs (:func:`build_once`, which ``test_browser.py`` shares:
whichever of the two runs first in their worker builds).
Usage: ``python tests/stage_book.py _stage/book``.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SOURCES = ["_config.yml", "_toc.yml", "book", "notebooks"]


def stage(dest: Path) -> Path:
    dest = Path(dest)
    if dest.exists():
        shutil.rmtree(dest)
    dest.mkdir(parents=True)
    for name in SOURCES:
        src = ROOT / name
        if src.is_dir():
            shutil.copytree(src, dest / name, ignore=shutil.ignore_patterns(".ipynb_checkpoints"))
        else:
            shutil.copy2(src, dest / name)
    if 'execute_notebooks: "off"' not in (dest / "_config.yml").read_text():
        raise RuntimeError("_config.yml no longer says 'execute_notebooks: \"off\"': the "
                           "staged book must render the committed outputs, as `make book` does")
    return dest


_BUILDS: dict[Path, subprocess.CompletedProcess] = {}


def build_once(dest: Path) -> subprocess.CompletedProcess:
    """The staged book built with warnings as errors, once per process: staged first only
    where nothing is staged (a fresh checkout)."""
    dest = Path(dest)
    if dest not in _BUILDS:
        if not (dest / "_toc.yml").exists():
            stage(dest)
        jb = Path(sys.executable).parent / "jupyter-book"
        _BUILDS[dest] = subprocess.run(
            [str(jb), "build", str(dest), "--warningiserror", "--keep-going"],
            capture_output=True, text=True, timeout=900)
    return _BUILDS[dest]


if __name__ == "__main__":
    print(f"staged the book in {stage(Path(sys.argv[1] if len(sys.argv) > 1 else '_stage/book'))}")
