"""dbc_lite: a small, readable implementation of Diffusion Model-Augmented Behavioral
Cloning (DBC; Chen et al., ICML 2024): the method a student's cells call.

Data flows one way: environment and expert -> demonstrations -> generative model and
policy -> evaluation. The core (:mod:`dbc_lite.core`) holds DBC itself; the other guides,
the baselines, the tasks, experts and protocols, the authors' data and checkpoints sit
beside it. The book's experiments, stored results and pages are :mod:`dbc_book`'s.
"""

__version__ = "0.1.0"
