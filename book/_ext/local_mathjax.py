"""Serve MathJax from the built book instead of a CDN, when a local copy is available.

Jupyter Book loads MathJax 3 from a CDN by default; a machine without internet (CI, a
train, a classroom) then shows raw LaTeX. When ``$DBC_LITE_MATHJAX`` names the ``es5``
folder of the ``mathjax`` npm package (``make browser-deps`` installs it), this
extension copies it into ``_static/mathjax`` and points ``mathjax_path`` at it.
"""

import os
import shutil
from pathlib import Path

ENV_VAR = "DBC_LITE_MATHJAX"


def _source() -> Path | None:
    path = os.environ.get(ENV_VAR)
    if path and (Path(path) / "tex-mml-chtml.js").exists():
        return Path(path)
    return None


def _configure(app, config):
    if _source() is not None:
        config.mathjax_path = "mathjax/tex-mml-chtml.js"


def _copy(app, exception):
    source = _source()
    if exception is None and source is not None and app.builder.format == "html":
        shutil.copytree(source, Path(app.outdir) / "_static" / "mathjax", dirs_exist_ok=True)


def setup(app):
    app.connect("config-inited", _configure)
    app.connect("build-finished", _copy)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
