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
from typing import Callable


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
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = staged(path, data if callable(data) else (lambda f: f.write(data)))
    try:
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path
