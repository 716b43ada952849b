"""Pages whose tables are built from the stored results at every build.

Two directives, each replaced by Markdown that a library function renders from
``results/``, so the tables need no notebook execution and are the same whatever budget
executes the chapters; more seeds in ``results/`` change them with no change to a page:

- ``{results-at-a-glance}`` (the landing page): ``dbc_book.landing_page.glance_markdown``,
  each experiment's headline numbers beside the paper's, with links to the chapters;
- ``{what-we-found}`` (the landing page): ``dbc_book.claims_markdown.what_we_found``, the headline;
- ``{claims-table}`` (the page "Claims"): ``dbc_book.claims_markdown.claims_markdown``, every part
  of the paper's claims C1-C11 decided by the book's one verdict rule;
- ``{chapter-times}`` (the instructors' page): ``dbc_book.notebook_outputs.chapter_times_markdown``,
  what each chapter trains and how long its committed run took;
- ``{stored-results}`` (the appendix "Where the numbers come from"):
  ``dbc_book.provenance_page.appendix_markdown``, every stored result's provenance.
"""

from docutils import nodes
from docutils.parsers.rst import Directive
from docutils.statemachine import StringList


def _glance() -> str:
    from dbc_book.landing_page import glance_markdown

    return glance_markdown()


def _found() -> str:
    from dbc_book.claims_markdown import what_we_found

    return what_we_found()


def _run_times() -> str:
    from dbc_book.landing_page import run_times_markdown

    return run_times_markdown()


def _chapter_times() -> str:
    from dbc_book.notebook_outputs import chapter_times_markdown

    return chapter_times_markdown()


def _claims() -> str:
    from dbc_book.claims_markdown import claims_markdown

    return claims_markdown()


def _stored_results() -> str:
    from dbc_book.provenance_page import appendix_markdown

    return appendix_markdown()


def _directive(render, css_class: str) -> type[Directive]:
    """A directive without content that parses ``render()``'s Markdown in its place."""

    class StoredTable(Directive):
        has_content = False

        def run(self):
            container = nodes.container(classes=[css_class])
            self.state.nested_parse(StringList(render().splitlines()),
                                    self.content_offset, container)
            return [container]

    return StoredTable


def _static(app):
    """This extension's CSS (book/_ext/static/dbc.css: wide tables scroll with their first
    column fixed) joins the book's static files."""
    from pathlib import Path

    app.config.html_static_path.append(str(Path(__file__).parent / "static"))


def setup(app):
    app.connect("builder-inited", _static)
    app.add_css_file("dbc.css")
    app.add_directive("results-at-a-glance", _directive(_glance, "results-at-a-glance"))
    app.add_directive("what-we-found", _directive(_found, "what-we-found"))
    app.add_directive("run-times", _directive(_run_times, "run-times"))
    app.add_directive("claims-table", _directive(_claims, "claims-table"))
    app.add_directive("chapter-times", _directive(_chapter_times, "chapter-times"))
    app.add_directive("stored-results", _directive(_stored_results, "stored-results"))
    return {"parallel_read_safe": True, "parallel_write_safe": True}
