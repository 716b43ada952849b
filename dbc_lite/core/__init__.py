"""The teaching core: what a student reads to understand DBC, in reading order.

1. :mod:`dbc_lite.core.demonstrations`: expert state-action pairs and their normalizer.
2. :mod:`dbc_lite.core.nets`: the MLPs and the loop that fits them.
3. :mod:`dbc_lite.core.diffusion`: the DDPM of the joint ``p(s, a)``, with its schedule,
   loss, sampler and fit (Eq. 2).
4. :mod:`dbc_lite.core.guide`: Eq. 5's ``dm_loss`` and the frozen diffusion guide.
5. :mod:`dbc_lite.core.policy`: the policy and the BC/DBC training loop (Eq. 1 and 6).

The core reads alone: at module level it imports only the argument checks and their errors
(:mod:`dbc_lite.validate`) and where the networks train (:mod:`dbc_lite.device`); saving a
model reaches :mod:`dbc_lite.checkpoint`. Beside it sit the evaluation of a policy on its
task (:mod:`dbc_lite.evaluation`), the downloads of the authors' data
(:mod:`dbc_lite.data`) and the trainer of many stacked policies
(:mod:`dbc_lite.stacked_training`). The same method on one page of plain PyTorch:
:mod:`dbc_lite.from_scratch`.
"""
