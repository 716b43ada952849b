"""dbc_lite: a small, readable implementation of Diffusion Model-Augmented Behavioral
Cloning (DBC; Chen et al., ICML 2024) and the experiments of the dbc-lite book.

Data flows one way: environment and expert -> demonstrations -> generative model and
policy -> evaluation -> results table -> figure. Each module owns one of these steps.
"""

__version__ = "0.1.0"
