"""A cell's figure caption goes to its image only.

MyST-NB wraps *every* display output of a cell that has figure metadata
(``mystnb.figure``: caption and name) in a figure of that name. A chapter's figure cell
also shows a line under its image (which stored model it drew, a verdict table), so the
name was declared twice and the build, with warnings as errors, stopped ("Duplicate
explicit target name"). This extension makes the figure wrap the outputs that hold an
image; the cell's other outputs render as they would without figure metadata.
"""

import contextlib
import sys

import myst_nb.sphinx_ as nb_sphinx

_wrap = nb_sphinx.create_figure_context


def _figure_for_images_only(renderer, figure_options, line):
    output = sys._getframe(1).f_locals.get("output", {})  # the output being rendered
    data = output.get("data", {}) if hasattr(output, "get") else {}
    if figure_options and not any(m.startswith("image/") for m in data):
        return contextlib.nullcontext()
    return _wrap(renderer, figure_options, line)


def setup(app):
    nb_sphinx.create_figure_context = _figure_for_images_only
    return {"parallel_read_safe": True, "parallel_write_safe": True}
