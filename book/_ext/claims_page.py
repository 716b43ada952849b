"""The page "Claims": the paper's claims C1-C11 and the verdict of each part, built from
the stored results.

The directive ``{claims-table}`` is replaced, at every build, by the table of
``dbc_lite.claims.claims_markdown``: every part decided by the book's one verdict rule
from ``results/``, with links to the chapters. It needs no notebook execution, so the
page is the same whatever budget executes the chapters, and more seeds in ``results/``
change it with no change to the page.
"""

from docutils import nodes
from docutils.parsers.rst import Directive
from docutils.statemachine import StringList


class ClaimsTable(Directive):
    has_content = False

    def run(self):
        from dbc_lite.claims import claims_markdown

        container = nodes.container(classes=["claims-table"])
        self.state.nested_parse(StringList(claims_markdown().splitlines()),
                                self.content_offset, container)
        return [container]


def setup(app):
    app.add_directive("claims-table", ClaimsTable)
    return {"parallel_read_safe": True, "parallel_write_safe": True}
