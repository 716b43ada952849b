"""The errors of bad input (book chapter "Introduction"), in a module of its own that
imports nothing, so that every module can raise them: :mod:`dbc_lite.validate`, which
checks the arguments of the public entry points (and re-exports ``InputError``), and the
modules below it (the core's demonstrations, ``data``, ``device``, ``files``).
"""


class InputError(ValueError):
    """A bad argument of a public entry point, or a training that diverged; the message
    names the parameter (or the step), the value and what is allowed."""


class DatasetError(ValueError):
    """A dataset file is missing, corrupt, or not what it claims to be."""


class PieceFailed(OSError):
    """A piece of a run fanned out over Ray whose worker died (killed, out of memory, a lost
    node), not one whose code raised: the pieces finished before it are kept, and the same
    command resumes from them (:mod:`dbc_book.resume`)."""
