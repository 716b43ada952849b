"""Sentence lengths of the book's prose, per chapter: each notebook's Markdown cells and each
``book/*.md`` page. Prints, per chapter, the number of sentences, the median words a sentence
and how many run over the limit, then every sentence over the limit with its word count.

What counts as prose: code blocks, display math, tables, headings, target labels, HTML
comments and a directive's option lines are skipped; inline math, code spans and roles count
as one word each; list markers are dropped, and a new list item or paragraph ends a sentence.
A sentence ends at ``.``, ``!`` or ``?`` followed by white space and an uppercase letter, or
by the end of the paragraph; a sentence may start with math or a code span (not after abbreviations such as "e.g." or "Fig.").

Usage::

    python tools/sentence_stats.py                  # the whole book
    python tools/sentence_stats.py --long 45 notebooks/03_dbc.ipynb book/claims.md
"""

from __future__ import annotations

import argparse
import json
import re
import statistics
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

# Directives whose body is not prose (code, math, raw output, includes).
NON_PROSE = {"code", "code-block", "code-cell", "math", "raw", "include", "literalinclude",
             "glue:figure", "bibliography", "tableofcontents", "list-table", "csv-table"}
FENCE = re.compile(r"^\s*(`{3,}|~{3,}|:{3,})\s*(\{([^}]*)\})?\s*(\S*)")
ABBREVIATIONS = ("e.g.", "i.e.", "al.", "Fig.", "Figs.", "Eq.", "Eqs.", "vs.", "cf.", "Sec.",
                 "No.", "approx.", "etc.")
# A sentence may also start with inline math or a code span ("$L$ falls ...", "`evaluate` steps ...").
SENTENCE_END = re.compile(r"(?<=[.!?])[\"'”’)\]*_]*\s+(?=[\"“(\[*_]*[A-Z$`])")


def notebook_prose(path: Path) -> str:
    """The Markdown cells of a notebook, one paragraph break between cells."""
    try:
        nb = json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise SystemExit(f"{path}: not a valid notebook ({err})") from err
    cells = [c for c in nb.get("cells", []) if c.get("cell_type") == "markdown"]
    return "\n\n".join("".join(c["source"]) if isinstance(c["source"], list) else c["source"]
                       for c in cells)


def paragraphs(text: str) -> list[str]:
    """The prose paragraphs of a MyST text, with everything that is not prose removed."""
    text = re.sub(r"<!--.*?-->", " ", text, flags=re.S)
    text = re.sub(r"\$\$.*?\$\$", "\n\n", text, flags=re.S)  # display math: its own block
    out, current = [], []
    fences: list[tuple[str, bool]] = []  # (fence marker, is its body prose?)
    in_options = False

    def flush() -> None:
        if current:
            out.append(" ".join(current))
            current.clear()

    for line in text.splitlines():
        match = FENCE.match(line)
        if match:
            marker = match.group(1)
            if fences and line.strip() == fences[-1][0][0] * len(fences[-1][0]) \
                    and len(line.strip()) >= len(fences[-1][0]):
                flush()
                fences.pop()
                continue
            if not fences or fences[-1][1]:
                directive = (match.group(3) or "").strip()
                lang = match.group(4)
                prose = bool(directive) and directive not in NON_PROSE or (
                    marker.startswith(":") and not directive and not lang)
                flush()
                fences.append((marker, prose))
                in_options = prose
                continue
        if fences and not fences[-1][1]:
            continue
        stripped = line.strip()
        if in_options and re.match(r"^:[\w-]+:", stripped):
            continue
        in_options = False
        if not stripped or stripped.startswith(("#", "|")) or re.match(r"^\(.*\)=$", stripped):
            flush()
            continue
        item = re.match(r"^(\s*)([-*+]|\d+[.)])\s+", line)
        if item:
            flush()
            line = line[item.end():]
        current.append(line.strip())
    flush()
    return out


def words(sentence: str) -> list[str]:
    """The words of a sentence: math, code spans and roles count as one word each."""
    s = re.sub(r"\{[\w:-]+\}`[^`]*`", " ROLE ", sentence)
    s = re.sub(r"``?[^`]+``?", " CODE ", s)
    s = re.sub(r"\$[^$]+\$", " MATH ", s)
    s = re.sub(r"\[([^\]]*)\]\([^)]*\)", r"\1", s)  # a link counts as its text
    return [w for w in s.split() if re.search(r"\w", w)]


def sentences(paragraph: str) -> list[str]:
    """Split one paragraph into sentences, keeping abbreviations whole."""
    protected = paragraph
    for i, abbr in enumerate(ABBREVIATIONS):
        protected = re.sub(rf"(?<![\w.]){re.escape(abbr)}(?=\s)", f"\x00{i}\x00", protected)
    protected = re.sub(r"\$[^$]+\$", lambda m: m.group(0).replace(".", "\x01"), protected)
    protected = re.sub(r"`[^`]+`", lambda m: m.group(0).replace(".", "\x01"), protected)
    parts = SENTENCE_END.split(protected)

    def restore(part: str) -> str:
        part = part.replace("\x01", ".")
        return re.sub(r"\x00(\d+)\x00", lambda m: ABBREVIATIONS[int(m.group(1))], part)

    return [restore(p).strip() for p in parts if words(restore(p))]


def chapter_sentences(path: Path) -> list[str]:
    text = notebook_prose(path) if path.suffix == ".ipynb" else path.read_text()
    return [s for para in paragraphs(text) for s in sentences(para)]


def default_chapters() -> list[Path]:
    return sorted(ROOT.glob("notebooks/0*.ipynb")) + sorted(
        p for p in (ROOT / "book").glob("*.md") if p.name != "references.md")


def main_with(argv: list[str] | None = None) -> None:
    """Print the table (and the long sentences) for the paths in ``argv``."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("paths", nargs="*", type=Path, help="notebooks or .md pages (default: the book)")
    parser.add_argument("--long", type=int, default=45, help="words above which a sentence is long")
    parser.add_argument("--quiet", action="store_true", help="the table only, not the long sentences")
    args = parser.parse_args(argv)
    paths = args.paths or default_chapters()
    for path in paths:
        if not path.is_file() or path.suffix not in (".ipynb", ".md"):
            raise SystemExit(f"{path}: not a notebook (.ipynb) or a Markdown page (.md)")
    rows, long_ones, all_counts = [], [], []
    for path in paths:
        counts = [(len(words(s)), s) for s in chapter_sentences(path)]
        all_counts += [n for n, _ in counts]
        over = [(n, s) for n, s in counts if n > args.long]
        long_ones += [(path, n, s) for n, s in over]
        median = statistics.median(n for n, _ in counts) if counts else 0
        rows.append((path.name, len(counts), median, len(over)))
    width = max(len(r[0]) for r in rows)
    print(f"{'chapter':<{width}}  sentences  median  over {args.long}")
    for name, n, median, over in rows:
        print(f"{name:<{width}}  {n:>9}  {median:>6g}  {over:>7}")
    total_median = statistics.median(all_counts) if all_counts else 0
    print(f"{'all':<{width}}  {len(all_counts):>9}  {total_median:>6g}  {len(long_ones):>7}")
    if not args.quiet:
        for path, n, s in long_ones:
            print(f"\n[{path.name}, {n} words] {s}")


if __name__ == "__main__":
    main_with()
