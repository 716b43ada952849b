"""What the chapters call to show results: stored tables, notices on live runs, clean
tables, source excerpts and verdicts of claims (the landing page's results at a glance:
:mod:`dbc_book.landing_page`).

Every chapter shows two kinds of numbers. The **stored** ones come from a full run at the
``book`` budget (three seeds), read from ``results/`` with :func:`stored`; they are the
results, whatever budget executes the notebook. The **live** ones are computed while the
notebook runs; at the ``smoke`` budget (what ``make book`` and the tests use) they only
show that the code runs, and :func:`live_notice` says so above them. At that budget
:func:`live` also checks that the live run still makes the numbers of the experiment's
stored smoke reference (:func:`dbc_book.smoke_references.check_reference`): the notebooks' runs
in CI are also the test that the code still makes the stored numbers.
"""

from __future__ import annotations

import html
import inspect
import textwrap
from typing import Callable, NamedTuple, Sequence

import pandas as pd

from dbc_book import paper_numbers, smoke_references, stats, results
from dbc_book.budget import STORED_BUDGET, Budget, get_budget, reader_name
from dbc_book.experiments import get_experiment
from dbc_book.stats import MISSING, format_mean_std, summarize
from dbc_book.results import load_stored
from dbc_lite.protocols import reader_name as protocol_name

# Cells padded apart and text left-aligned, in Jupyter and in the built book alike; the
# first column (a claim, a method) keeps a readable width beside wide number columns.
_TABLE_STYLE = ("<style>.dbc-table td, .dbc-table th {padding: 0.2em 0.8em; "
                "text-align: left;} .dbc-table td:first-child {min-width: 9em;}</style>")


class Table:
    """A DataFrame shown without its index, with empty cells as "—" and no truncated
    text; ``mean ± std`` never wraps across lines (its spaces are non-breaking)."""

    def __init__(self, df: pd.DataFrame, note: str | None = None):
        plain = isinstance(df.index, pd.RangeIndex) and df.index.name is None
        # Row labels become a column (headed by the index's name); a plain range is dropped.
        if not plain and df.index.nlevels == 1 and df.index.name is None:
            df = df.rename_axis("")
        self.df = df.reset_index(drop=plain)
        self.df.columns.name = None
        self.note = note

    def _repr_html_(self) -> str:
        with pd.option_context("display.max_colwidth", None):
            body = self.df.to_html(index=False, na_rep=MISSING, border=0, justify="left",
                                   classes="dataframe dbc-table", escape=True)
        for joined in (" ± ", " vs "):  # a number pair is read as one: never wrap it
            body = body.replace(joined, joined.replace(" ", "\u00a0"))
        body = stats.interval_on_one_line(body)  # nor an interval
        body = body.replace('<tr style="text-align: left;">', "<tr>")
        body = _TABLE_STYLE + body
        if self.note:
            body += f'<p class="dbc-table-note">{html.escape(self.note)}</p>'
        return body

    def __repr__(self) -> str:
        with pd.option_context("display.max_colwidth", None, "display.width", 200):
            text = self.df.to_string(index=False, na_rep=MISSING)
        return text + (f"\n{self.note}" if self.note else "")


def table(df: pd.DataFrame, note: str | None = None) -> Table:
    """``df`` as the book shows tables (chapter 3 onwards); ``note`` explains any "—"."""
    return Table(df, note)


class Notice:
    """An admonition box, rendered the same in Jupyter and in the built book."""

    def __init__(self, title: str, text: str, kind: str = "warning"):
        self.title, self.text, self.kind = title, text, kind

    def _repr_html_(self) -> str:
        return (f'<div class="admonition {self.kind}"><p class="admonition-title">'
                f'{html.escape(self.title)}</p><p>{html.escape(self.text)}</p></div>')

    def __repr__(self) -> str:
        return f"[{self.title}] {self.text}"


class Provenance(str):
    """A stored result's provenance line, as a paragraph that wraps in the book."""

    def _repr_html_(self) -> str:
        # Collapsed: commits, machines and budgets are for whoever checks the run, not prose.
        return (f'<details class="dbc-provenance"><summary>Provenance</summary>'
                f'<p><em>{html.escape(self)}</em></p></details>')


def _show(obj) -> None:
    from IPython.display import display

    display(obj)


def budget_banner(budget: Budget) -> None:
    """Print the budget in a reader's words; at the quick check also say what that means
    for the whole page."""
    print(f"{reader_name(budget.name)}: {budget.policy_steps:,} policy steps, "
          f"{len(budget.seeds)} seed(s), {budget.eval_episodes} evaluation episodes")
    if budget.name == "smoke":
        _show(Notice(
            "This page was executed as a quick check",
            f"Every number and figure computed live on this page comes from a run of "
            f"{budget.policy_steps} policy steps, {len(budget.seeds)} seed(s) and "
            f"{budget.eval_episodes} evaluation episodes: it only shows that the code runs. "
            f"The results are the stored tables of {reader_name(STORED_BUDGET)}, read from "
            f"results/ and labelled as such. Run the chapter with the default settings to "
            f"train at {reader_name(STORED_BUDGET)}."))


def live_notice(budget: Budget, what: str = "The numbers below") -> None:
    """Above a cell's live numbers: at ``smoke`` they are not results, say so."""
    if budget.name == "smoke":
        _show(Notice("A quick check: not a result",
                     f"{what}: computed now as a quick check, which trains for seconds "
                     f"and evaluates on a handful of episodes. This only shows that the code "
                     f"runs end to end; the results are the stored tables."))
    elif budget.name == "book":
        _show(Notice("Live run",
                     f"{what}: computed now at {reader_name('book')}, on the seeds this cell "
                     f"runs; the chapter's stored tables give the experiment over all its "
                     f"seeds.", kind="note"))


def provenance(meta: dict, protocols: list[str] | None = None,
               settings: list[str] | None = None) -> str:
    """One line in a reader's words: the budget, seeds, episodes, wall time and date of a
    run, the protocols (:mod:`dbc_lite.protocols`) its episodes ran under and what its DBC
    trained with (``settings``: :meth:`dbc_book.experiments.Experiment.dbc_settings`),
    when given. Its commit and configuration hash are on the appendix page "Where the
    numbers come from" (:mod:`dbc_book.provenance_page`)."""
    episodes = meta.get("config", {}).get("budget", {}).get("eval_episodes")
    cores = meta.get("machine", {}).get("cpu_count")
    parts = [reader_name(meta["budget"]), f"seeds {meta['seeds']}"]
    if protocols:  # a study of several tasks ran under each task's own protocol
        across = len(meta.get("config", {}).get("tasks") or []) > 1
        parts.append(" and ".join(protocol_name(p, across) for p in protocols))
    if episodes:
        parts.append(f"{episodes} episodes per seed")
    if meta.get("wall_seconds") is not None:
        parts.append(f"{meta['wall_seconds'] / 60:.0f} min"
                     + (f" on {cores} CPU cores" if cores else ""))
    parts.extend(settings or [])
    parts.append(str(meta.get("date", ""))[:10])
    return ("Stored results: " + ", ".join(parts) + ". Its commit and configuration: the "
            "appendix \"Where the numbers come from\".")


def stored(name: str, budget: str = STORED_BUDGET, quiet: bool = False
           ) -> tuple[pd.DataFrame, dict] | None:
    """The stored results of experiment ``name`` (chapter 3 onwards), with a line saying
    where they come from; ``None``, with a notice naming the command, when they are absent
    or were made by another configuration than the current code's."""
    found = load_stored(name, budget)
    if found is None:
        _show(Notice(f"No stored results of {reader_name(budget)} for '{name}'",
                     f"Run `python -m dbc_book reproduce {name} --budget {budget}` to make "
                     f"them; until then this section has no results to show."))
        return None
    if not quiet:
        experiment = get_experiment(name)
        config = experiment.config.from_budget(get_budget(budget))
        _show(Provenance(provenance(found[1], experiment.protocol_names(config),
                                    experiment.dbc_settings(config))))
    return found


class Shown(NamedTuple):
    """What :func:`show_stored` displayed: the stored rows, their provenance and the
    table made of them (for a figure drawn from it below)."""

    df: pd.DataFrame
    meta: dict
    table: pd.DataFrame


def show_stored(name: str, make_table: Callable[[pd.DataFrame], pd.DataFrame],
                columns: Sequence[str] | None = None,
                claims: Callable[[pd.DataFrame], pd.DataFrame] | None = None,
                budget: str = STORED_BUDGET) -> Shown | None:
    """Show a stored result as chapters "Which generative model?" and "Ablations" do: the
    line saying which runs made it (:func:`dbc_book.stats.describe`), its table and, with
    ``claims``, the verdicts of its claims (:func:`show_verdict`).

    Args:
        name: the experiment (:func:`stored`).
        make_table: the experiment's table of its stored rows, such as
            :func:`dbc_book.experiments.ablations.lambda_table`.
        columns: the table's columns to show, in order; ``None``: all of them.
        claims: the experiment's claims table of its stored rows, such as
            :func:`dbc_book.experiments.ablations.lambda_claims`; ``None``: no verdicts
            here (a figure comes first, or the verdicts are in a cell of their own).
        budget: the budget whose stored results are shown.

    Returns:
        The stored rows, their provenance and the whole table (its numbers columns too,
        for a figure), or ``None`` with a notice naming the command (:func:`stored`).
    """
    from IPython.display import Markdown

    found = stored(name, budget, quiet=True)
    if found is None:
        return None
    df, meta = found
    made = make_table(df)
    missing = [c for c in (columns or []) if c not in made.columns]
    if missing:
        raise KeyError(f"{name}'s table has no columns {missing}: {list(made.columns)}")
    shown = made if columns is None else made[list(columns)]
    _show(Markdown("Stored results, " + stats.describe(meta) + "."))
    _show(table(shown))
    if claims is not None:
        show_verdict(claims(df))
    return Shown(df, meta, made)


def your_run_and_stored(yours: dict[str, float], stored_rows: pd.DataFrame,
                        rows: dict[str, tuple[str, str]], how: str) -> None:
    """Under a chapter's live run: its success rates set beside the stored runs of the
    same setting over their seeds, e.g. "Your run (seed 1, 100 episodes): BC 93.0%. Over
    the 3 stored seeds: BC 94.0 ± 1.0%."

    Args:
        yours: the live run's success rate (%) by label.
        stored_rows: a stored result's rows (:func:`stored`).
        rows: for each label, its stored (method, variant).
        how: what the live run was, e.g. "seed 1, 100 episodes".
    """
    from IPython.display import Markdown

    summary = summarize(stored_rows).set_index(["method", "variant"])
    missing = [label for label, key in rows.items() if key not in summary.index]
    if missing:
        raise KeyError(f"no stored rows for {missing}: {list(summary.index)}")
    seeds = sorted({int(summary.loc[key, "seeds"]) for key in rows.values()})
    theirs = ", ".join(
        f"{label} {format_mean_std(summary.loc[key, 'mean'], summary.loc[key, 'std'])}%"
        for label, key in rows.items())
    mine = ", ".join(f"{label} {yours[label]:.1f}%" for label in rows)
    _show(Markdown(f"**Your run** ({how}): {mine}. **Over the "
                   f"{' or '.join(map(str, seeds))} stored seeds** of the same setting: "
                   f"{theirs}."))


def live(name: str, budget: str | Budget | None = None, progress: bool = False
         ) -> tuple[pd.DataFrame, dict, str]:
    """The results of ``name`` at this notebook's budget and where they came from.

    At the reference budget (smoke) the experiment runs now and must reproduce the stored
    reference; at another budget valid stored results are read, else it runs now.
    """
    budget = get_budget(budget)
    if budget.name == results.REFERENCE_BUDGET:
        df, meta = results.run(name, budget, progress)
        return df, meta, _checked(name, df, meta, f"results/{name}-{budget.name}.csv")
    found = load_stored(name, budget)
    if found is not None:
        return (*found, "read from results/")
    return (*results.run(name, budget, progress), "run now")


def smoke_or_stored(name: str, budget: str | Budget | None = None, progress: bool = False
                    ) -> tuple[pd.DataFrame, dict, str] | None:
    """For an experiment too long to run from a notebook at the book budget (chapters
    "DBC" and "Where DBC helps"): at the smoke budget it runs now (:func:`live`, checked
    against its reference); at another budget its stored results are read, or ``None``
    with a notice naming the command (:func:`stored`): the notebook never starts an hour
    of training by itself."""
    budget = get_budget(budget)
    if budget.name == results.REFERENCE_BUDGET:
        return live(name, budget, progress)
    found = stored(name, budget.name, quiet=True)
    return None if found is None else (*found, "read from results/")


def _checked(name: str, df: pd.DataFrame, meta: dict, reference: str) -> str:
    """Check a smoke run against its reference (:func:`dbc_book.smoke_references.check_reference`:
    it raises where the code changed its numbers), show a one-line notice where this CPU
    rounds differently, and say where the numbers came from."""
    checked = smoke_references.check_reference(name, df, meta["loss_traces"])
    if checked.notice():
        _show(Notice("Checked within rounding", checked.notice(), kind="note"))
        return f"run now; it agrees with {reference} within rounding"
    return f"run now; it matches {reference}"


def show_verdict(claims: pd.DataFrame, label: str = "the paper's claim",
                 prefix: str | None = None, experiment: str | None = None) -> None:
    """Display a claims table (:func:`dbc_book.stats.claims_table`: every claim decided by
    the book's one verdict rule) and, under it, which claims were reproduced, contradicted
    and left inconclusive (:func:`dbc_book.stats.verdict_text`; ``prefix``: a column
    written before each claim there, such as ``task``). With ``experiment``, the rows the
    evidence rule supersedes say so, as the page "Claims" does
    (:func:`dbc_book.paper_claims.verdict_words`), and are not listed as decided."""
    from IPython.display import Markdown

    from dbc_book.paper_claims import SUPERSEDED_VERDICT, superseded_rows, verdict_words

    claims = claims.copy()
    superseded = superseded_rows(experiment) if experiment else {}
    for (task, row), by in superseded.items():
        rows = claims[label] == row
        if task is not None and prefix is not None:
            rows &= claims[prefix] == task
        claims.loc[rows, "verdict"] = [verdict_words(v, v, by) for v in claims.verdict[rows]]
    _show(table(verdict_view(claims, label, prefix)))
    text = stats.verdict_text(claims, label, prefix)
    if superseded:
        names = claims[claims.verdict.str.startswith(SUPERSEDED_VERDICT)]
        text += ("\n\n**Superseded** (the evidence rule: a larger run of the same seeds "
                 "decides): " + "; ".join(
                     (f"{r[prefix]}: " if prefix else "") + r[label]
                     for r in names.to_dict("records")) + ".")
    _show(Markdown(text))


def verdict_view(claims: pd.DataFrame, label: str = "the paper's claim",
                 prefix: str | None = None) -> pd.DataFrame:
    """A claims table as the chapters show it: the claim, then its verdict (and its
    family-wise verdict within the table) and the paired difference with its interval,
    then the numbers, so that the verdict is never in a column off the page."""
    shown = claims.copy()
    shown["difference [95% interval]"] = [
        interval if str(interval).startswith(MISSING) else f"{diff} {interval}"
        for diff, interval in zip(shown["mean difference"], shown["95% interval"])]
    first = [c for c in (prefix, label) if c is not None]
    middle = ["verdict", *(["family-wise"] if "family-wise" in shown else []),
              "difference [95% interval]", "ours", "paper", "seeds"]
    rest = [c for c in shown.columns
            if c not in first + middle + ["mean difference", "95% interval"]]
    return shown[first + middle + rest]


def maze_table(df: pd.DataFrame) -> pd.DataFrame:
    """The MAZE experiment's rows (chapters 1 and 3): method, data, success rate over
    seeds and the paper's Table 1 value."""
    s = summarize(df)
    return pd.DataFrame({
        "method": s["method"], "variant": s["variant"],
        "success rate (%)": [format_mean_std(m, sd) for m, sd in zip(s["mean"], s["std"])],
        "seeds": s["seeds"], "paper (Table 1)": s["method"].map(paper_numbers.maze_paper_value)})


def show_source(obj, start: str | None = None, stop: str | None = None) -> None:
    """Print ``obj``'s source from its ``def``/``class`` line; with ``start`` (and
    ``stop``), only its signature, then the lines from ``start`` up to ``stop``."""
    source = textwrap.dedent(inspect.getsource(obj))
    lines = source.splitlines()
    first = next(i for i, ln in enumerate(lines) if ln.lstrip().startswith(("def ", "class ")))
    lines = lines[first:]
    if start is None:
        print("\n".join(lines))
        return
    header_end = next(i for i, ln in enumerate(lines) if ln.rstrip().endswith(":"))
    body = "\n".join(lines[header_end + 1:])
    if start not in body:
        raise ValueError(f"{start!r} is not in the source of {obj.__qualname__}")
    excerpt = body[body.index(start):]
    if stop is not None:
        excerpt = excerpt[:excerpt.index(stop)]
    begin = body[:body.index(start)].rsplit("\n", 1)[-1]  # the excerpt's own indentation
    print("\n".join(lines[:header_end + 1]) + "\n    ...\n" + begin + excerpt.rstrip())


__all__ = ["table", "Table", "Notice", "budget_banner", "live_notice", "provenance", "stored",
           "Shown", "show_stored",
           "your_run_and_stored", "live", "smoke_or_stored",
           "show_verdict", "verdict_view", "maze_table", "show_source"]
