"""Files written so that a failure leaves nothing half written (book chapter
"Introduction", section on stored results): each file is written in full to a temporary
file beside it, then renamed over its destination; on any failure (a full disk, an
interrupt) the temporary file is removed and the destination is untouched.

The temporary files are named ``.<name>.<random>.tmp``, hidden and ignored by git.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Callable, Iterable

from dbc_lite.validate import InputError


def staged(path: str | Path, write: Callable) -> Path:
    """Write a temporary file beside ``path`` with ``write(binary file)`` and return its
    path; on any failure it is removed and the error propagates (an ``OSError``, a full
    disk, naming ``path``)."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            write(f)
        os.chmod(tmp, 0o644)  # mkstemp creates 0600 files
    except BaseException as e:
        Path(tmp).unlink(missing_ok=True)
        if isinstance(e, OSError) and e.errno is not None:
            raise OSError(e.errno, f"could not write {path} ({e.strerror}); it is as it "
                                   "was before") from e
        raise
    return Path(tmp)


def atomic_write(path: str | Path, data: bytes | Callable) -> Path:
    """Write ``data`` (bytes, or ``write(binary file)``) to ``path`` atomically."""
    return atomic_write_many([(path, data)])[0]


def atomic_write_many(items: Iterable[tuple[str | Path, bytes | Callable]]) -> list[Path]:
    """Write several files, all of them staged before any is renamed into place: a
    failure while writing (a full disk) leaves every destination as it was."""
    items = [(Path(p), d) for p, d in items]
    tmps: list[Path] = []
    try:
        for path, data in items:
            path.parent.mkdir(parents=True, exist_ok=True)
            write = data if callable(data) else (lambda f, b=data: f.write(b))
            tmps.append(staged(path, write))
        for tmp, (path, _) in zip(tmps, items):
            os.replace(tmp, path)
    finally:
        for tmp in tmps:
            tmp.unlink(missing_ok=True)
    return [p for p, _ in items]


def writable_dir(path: str | Path, what: str) -> None:
    """``path`` is a folder that can be written, or can be made; checked before a long
    run, so that it does not fail at its end (nothing is created).

    Raises:
        InputError: ``path`` (or a folder above it) is a file, or it cannot be written.
    """
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise InputError(f"{what} {path} is a file, not a folder: give a folder")
    existing = next(p for p in (path, *path.parents) if p.exists())
    if not existing.is_dir():
        raise InputError(f"{what} {path} cannot be made: {existing} is a file")
    try:  # the one reliable test (permissions, read-only file systems): write a file
        tempfile.TemporaryFile(dir=existing).close()
    except OSError as e:
        raise InputError(f"{what} {path} cannot be written ({e.strerror or e})") from None
