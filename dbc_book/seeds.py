"""The seeds of every study of the book, by what they serve and by budget, in one table.

A budget without an entry runs its own seeds (``Budget.seeds``; the smoke budget always
does, so that its stored references stay what they are).
"""

_TEN = tuple(range(1, 11))
SEEDS: dict[str, dict[str, tuple[int, ...]]] = {
    # a budget's own seeds: the smoke references and the chapters' quick comparisons
    "budget": {"smoke": (1,), "book": (1, 2, 3), "paper": (1, 2, 3)},
    # a study that decides one of the paper's claims (the ablations, Section 5.4's
    # studies, FETCHPICK's data sizes, the λ study under the authors' protocol): 3 seeds
    # cannot tell a gain of a few points from zero
    "study": {"book": (1, 2, 3, 4, 5), "paper": (1, 2, 3, 4, 5)},
    # Table 1 under the authors' protocols
    "table1": {"book": (1, 2, 3, 4, 5), "paper": (1, 2, 3, 4, 5)},
    # DBC against BC on MAZE where the question is decided (maze_power, the budget study's
    # 2x and 4x, MAZE's data sizes)
    "paired": {"book": _TEN, "paper": _TEN},
    # the authors' settings: 10 where the book decides (a, b), and at the paper budget (c,
    # c2), whose 5 seeds could not tell DBC from BC; about 72 core-minutes a seed on a CPU
    "authors_settings": {"book": _TEN, "paper": _TEN},
    # the authors' exact pipeline at the paper budget (part d): 10, since its first 5 could
    # not tell DBC from BC
    "authors_pipeline": {"paper": _TEN},
}


# The seed of each collected set of demonstrations (the experts' episodes): MAZE's
# (chapters 1-7), the open maze's (chapter "Generalization"), the Fetch tasks' (Table 1).
DATA_SEEDS: dict[str, int] = {"maze": 0, "open_maze": 0, "fetch": 0}
