"""dbc_lite: a small, readable implementation of Diffusion Model-Augmented Behavioral
Cloning (DBC; Chen et al., ICML 2024): the method a student's cells call.

Data flows one way: environment and expert -> demonstrations -> generative model and
policy -> evaluation. The core (:mod:`dbc_lite.core`) holds DBC itself; the other guides,
the baselines, the tasks, experts and protocols, the authors' data and checkpoints sit
beside it. The book's experiments, stored results and pages are :mod:`dbc_book`'s.
"""

import warnings as _warnings

from tqdm import TqdmWarning as _TqdmWarning

__version__ = "0.1.0"

# In Jupyter without ipywidgets, tqdm.auto falls back to a text bar, which is all the
# chapters need; its warning about the missing widgets would top every chapter's output.
_warnings.filterwarnings("ignore", message="IProgress not found", category=_TqdmWarning)
