"""Copy the book's sources into a build folder, with notebook execution turned off.

``make test`` executes the staged notebooks once with nbmake (``--overwrite`` keeps their
outputs in the copy, never in notebooks/), then ``test_book.py`` builds the staged book
from those outputs (:func:`build_once`, which ``test_browser.py`` shares: whichever of the
two runs first in their worker builds, and neither restages a stage that nbmake executed).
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
    config = dest / "_config.yml"
    text = config.read_text()
    if "execute_notebooks: force" not in text:
        raise RuntimeError("_config.yml no longer says 'execute_notebooks: force'")
    config.write_text(text.replace("execute_notebooks: force", "execute_notebooks: \"off\""))
    return dest


_BUILDS: dict[Path, subprocess.CompletedProcess] = {}


def build_once(dest: Path) -> subprocess.CompletedProcess:
    """The staged book built with warnings as errors, once per process: staged first only
    where nothing is staged (a fresh checkout; under ``make test`` the stage holds the
    notebooks nbmake executed, which restaging would wipe)."""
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
