"""dbc_book: the machinery that reproduces and publishes the dbc-lite book with the method
library :mod:`dbc_lite`: the experiments and their settings, the store of results with
their provenance and smoke references, resume and fan-out, the statistics and the verdict
rule, the claims and the pages, the notebook helpers and the command line
(``python -m dbc_book``).

Imports go one way: this package imports :mod:`dbc_lite`, never the reverse (the contract
in ``pyproject.toml``, checked by ``lint-imports``).
"""
