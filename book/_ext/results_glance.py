"""The landing page's "results at a glance" table, built from the stored results.

The directive ``{results-at-a-glance}`` is replaced, at every build, by the table of
``dbc_lite.notebook.glance_markdown``: each experiment's headline numbers from
``results/`` beside the paper's, with links to the chapters. It needs no notebook
execution, so the table is the same whatever budget executes the chapters.
"""

from docutils import nodes
from docutils.parsers.rst import Directive
from docutils.statemachine import StringList


class ResultsAtAGlance(Directive):
    has_content = False

    def run(self):
        from dbc_lite.notebook import glance_markdown

        container = nodes.container(classes=["results-at-a-glance"])
        self.state.nested_parse(StringList(glance_markdown().splitlines()),
                                self.content_offset, container)
        return [container]


def setup(app):
    app.add_directive("results-at-a-glance", ResultsAtAGlance)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
