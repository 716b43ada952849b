"""Pages whose tables are built from the stored results at every build.

Two directives, each replaced by Markdown that a library function renders from
``results/``, so the tables need no notebook execution and are the same whatever budget
executes the chapters; more seeds in ``results/`` change them with no change to a page:

- ``{results-at-a-glance}`` (the landing page): ``dbc_book.landing_page.glance_markdown``,
  each experiment's headline numbers beside the paper's, with links to the chapters;
- ``{what-we-found}`` (the landing page): ``dbc_book.landing_page.what_we_found``, the headline,
  with its figure drawn beside the page (``_generated/``) by
  ``dbc_book.landing_page.draw_maze_settings``;
- ``{findings-in-detail}`` (the page "Claims"): ``dbc_book.claims_markdown.findings_in_detail``,
  the detail behind the headline;
- ``{claims-table}`` (the page "Claims"): ``dbc_book.claims_markdown.claims_markdown``, every part
  of the paper's claims C1-C11 decided by the book's one verdict rule;
- ``{chapter-times}`` (the instructors' page): ``dbc_book.notebook_outputs.chapter_times_markdown``,
  what each chapter trains and how long its committed run took;
- ``{stored-results}`` (the appendix "Where the numbers come from"):
  ``dbc_book.provenance_page.appendix_markdown``, every stored result's provenance.
"""

from pathlib import Path

from docutils import nodes
from docutils.parsers.rst import Directive
from docutils.statemachine import StringList


def _glance() -> str:
    from dbc_book.landing_page import glance_markdown

    return glance_markdown()


# The headline's figure, drawn at every build next to the landing page (git ignores it)
FIGURE = "_generated/maze_settings.png"


def _found(page: Path) -> str:
    from dbc_book.landing_page import draw_maze_settings, what_we_found

    draw_maze_settings(page.parent / FIGURE)
    return what_we_found(figure=FIGURE)


def _detail() -> str:
    from dbc_book.claims_markdown import findings_in_detail

    return findings_in_detail()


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
    """A directive without content that parses ``render()``'s Markdown in its place
    (``render(page)``, the page's source path, where it takes an argument)."""
    import inspect

    class StoredTable(Directive):
        has_content = False

        def run(self):
            container = nodes.container(classes=[css_class])
            if inspect.signature(render).parameters:
                env = self.state.document.settings.env
                markdown = render(Path(env.doc2path(env.docname)))
            else:
                markdown = render()
            self.state.nested_parse(StringList(markdown.splitlines()),
                                    self.content_offset, container)
            return [container]

    return StoredTable


def _static(app):
    """This extension's CSS (book/_ext/static/dbc.css: tables and code fit the text
    column) joins the book's static files."""
    app.config.html_static_path.append(str(Path(__file__).parent / "static"))


def setup(app):
    app.connect("builder-inited", _static)
    app.add_css_file("dbc.css")
    app.add_directive("results-at-a-glance", _directive(_glance, "results-at-a-glance"))
    app.add_directive("what-we-found", _directive(_found, "what-we-found"))
    app.add_directive("findings-in-detail", _directive(_detail, "findings-in-detail"))
    app.add_directive("run-times", _directive(_run_times, "run-times"))
    app.add_directive("claims-table", _directive(_claims, "claims-table"))
    app.add_directive("chapter-times", _directive(_chapter_times, "chapter-times"))
    app.add_directive("stored-results", _directive(_stored_results, "stored-results"))
    return {"parallel_read_safe": True, "parallel_write_safe": True}
