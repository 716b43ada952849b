"""The error of bad input (book chapter "Introduction"), in a module of its own that
imports nothing, so that every module can raise it: :mod:`dbc_lite.validate`, which checks
the arguments of the public entry points (and re-exports it), and the modules below it
(``data``, ``device``, ``files``).
"""


class InputError(ValueError):
    """A bad argument of a public entry point, or a training that diverged; the message
    names the parameter (or the step), the value and what is allowed."""
