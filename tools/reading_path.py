"""The files a reader opens to follow some of the library's modules: the modules given and
every ``dbc_lite`` module they import at module level, transitively (imports inside
functions are left out: a reader meets them only on that path). Prints each file with its
lines, then the totals.

Usage::

    python tools/reading_path.py dbc_lite.core.policy dbc_lite.core.guide dbc_lite.evaluation
"""

from __future__ import annotations

import argparse
import ast
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def module_file(name: str) -> Path | None:
    base = ROOT.joinpath(*name.split("."))
    for path in (base.with_suffix(".py"), base / "__init__.py"):
        if path.is_file():
            return path
    return None


def top_level_imports(path: Path) -> set[str]:
    """The ``dbc_lite`` modules a file imports outside functions and classes."""
    found = set()
    for node in ast.parse(path.read_text()).body:  # the module's own statements only
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names if a.name.startswith(("dbc_lite", "dbc_book"))}
        elif isinstance(node, ast.ImportFrom) and (node.module or "").startswith(("dbc_lite", "dbc_book")):
            found.add(node.module)
            # `from dbc_lite import data` names a module, `from dbc_lite.x import f` does not
            found |= {f"{node.module}.{a.name}" for a in node.names
                      if module_file(f"{node.module}.{a.name}") is not None}
    parents = {".".join(m.split(".")[:i]) for m in found for i in range(1, m.count(".") + 1)}
    return {m for m in found | parents if module_file(m) is not None}


def reading_path(start: list[str]) -> dict[Path, int]:
    seen: dict[str, Path] = {}
    todo = list(start)
    while todo:
        name = todo.pop()
        if name in seen or (path := module_file(name)) is None:
            continue
        seen[name] = path
        todo += sorted(top_level_imports(path))
    return {p: len(p.read_text().splitlines()) for p in sorted(set(seen.values()))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("modules", nargs="+", help="dotted module names, e.g. dbc_lite.core.policy")
    args = parser.parse_args()
    for name in args.modules:
        if module_file(name) is None:
            parser.error(f"no module {name!r} under {ROOT}")
    files = reading_path(args.modules)
    for path, lines in files.items():
        print(f"{lines:6d}  {path.relative_to(ROOT)}")
    print(f"{sum(files.values()):6d}  lines in {len(files)} files")


if __name__ == "__main__":
    main()
