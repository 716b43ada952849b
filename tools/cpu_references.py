"""Smoke references for this machine's kind of CPU (``results/cpu/<kind>/``).

A smoke reference (``results/<experiment>-smoke.*``) is made on one kind of CPU; another
kind rounds floats differently, training amplifies the last digits, and the same code then
gives other smoke numbers. This runs each experiment's smoke run here and, where it differs
from the stored reference, stores it as this CPU kind's reference, which the reference
check (``dbc_lite.references.reference_differences``) accepts as well. Run it only on code
whose numbers have not changed (for example a fresh clone of a commit whose tests passed on
the reference's machine): it records what this code makes here, not what is right.

    python tools/cpu_references.py            # every experiment
    python tools/cpu_references.py maze lambda
"""

from __future__ import annotations

import sys

import torch

from dbc_lite.experiments import EXPERIMENTS
from dbc_lite.references import store_cpu_reference


def main(names: list[str]) -> None:
    torch.set_num_threads(1)  # as the tests and the notebooks run: threads change rounding
    for name in names or list(EXPERIMENTS):
        print(store_cpu_reference(name))


if __name__ == "__main__":
    main(sys.argv[1:])
