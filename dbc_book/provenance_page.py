"""The appendix "Where the numbers come from": every stored result's provenance in one table.

The chapters and their captions say in a reader's words what trained a result ("5 seeds,
10,000 steps"); the configuration hash, commit, machine and wall time that let someone
check it live here, rendered from ``results/`` at every build (directive
``{stored-results}``, book/_ext/stored_tables.py).
"""

from __future__ import annotations

from pathlib import Path

from dbc_book.budget import reader_name
from dbc_book.provenance import machine_words
from dbc_book.results import read_json, regenerate_command, results_dir

# The budgets whose results a page shows (the quick check's are the tests' references).
SHOWN_BUDGETS = ("book", "paper")


def _hours(seconds: float | None) -> str:
    if seconds is None:
        return "—"
    return f"{seconds / 3600:.1f} h" if seconds >= 3600 else f"{seconds / 60:.0f} min"


def stored_results(directory: Path | None = None) -> list[dict]:
    """One row per stored result that a page shows (the full budget and the authors' settings;
    the quick check's references are the tests' business), in the order of their names."""
    rows = []
    for path in sorted(Path(directory or results_dir()).glob("*.json")):
        provenance = read_json(path)
        budget = provenance.get("budget")
        if budget not in SHOWN_BUDGETS:
            continue
        name = provenance.get("experiment", path.stem.rsplit("-", 1)[0])
        rows.append({
            "result": name,
            "settings": reader_name(budget),
            "seeds": len(provenance.get("seeds", [])),
            "rows": provenance.get("csv_rows", "—"),
            "date": provenance.get("date", "")[:10],
            "run time": _hours(provenance.get("wall_seconds")),
            "machine": machine_words(provenance.get("machine")),
            "commit": provenance.get("git_commit", "")[:12],
            "configuration": provenance.get("config_hash", ""),
            "regenerate": regenerate_command(name, budget),
        })
    return rows


def _table(rows: list[dict], columns: list[str], code: tuple[str, ...] = ()) -> str:
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for row in rows:
        lines.append("| " + " | ".join(f"`{row[c]}`" if c in code else str(row[c])
                                       for c in columns) + " |")
    return "\n".join(lines)


def appendix_markdown(directory: Path | None = None) -> str:
    """The appendix's two tables as Markdown (two, so that each fits the page): what ran,
    how many seeds, when, how long and where; then from which commit and configuration,
    and the command that makes it again."""
    rows = stored_results(directory)
    if not rows:
        return "No stored results are in `results/` yet."
    return "\n\n".join([
        "**What ran, and where**", _table(rows, ["result", "settings", "seeds", "rows", "date",
                                                "run time", "machine"]),
        "**How to check it**: the commit that ran it, the hash of its configuration (the "
        "result's settings, as `check-results` recomputes them) and the command that makes "
        "it again",
        _table(rows, ["result", "commit", "configuration", "regenerate"],
               code=("commit", "configuration", "regenerate")),
    ])
