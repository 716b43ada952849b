"""BC and DBC trained the way the authors' code trains them (book chapter "DBC", section
"With the authors' own settings").

The book's loop, :func:`dbc_lite.core.policy.train_policy`, follows the authors' method
(Eq. 1, 5, 6, the gradient clip at 0.5, the learning rate decayed linearly to 0) but makes
three choices of its own. The authors' ``BehavioralCloning`` and ``DBC``
(``rl-toolkit/rlf/algos/il/bc.py`` and ``dbc.py`` of NTURobotLearningLab/DBC) differ in:

1. **the optimizer**: Adam with ``eps=1e-12`` (the ``--eps`` default and ``_create_opt``
   of ``rl-toolkit/rlf/algos/base_net_algo.py``), where PyTorch's default is 1e-8;
2. **the initialization**: their ``MLPBasic`` initializes its Tanh hidden layers
   orthogonally with gain √2 and zero biases (``def_mlp_weight_init`` of
   ``rl-toolkit/rlf/rl/model.py``), and the action head ``nn.Linear`` of ``BasicPolicy``
   keeps PyTorch's default initialization; the book's policy uses Tanh's gain, 5/3, on
   every layer, the output included, with zero biases;
3. **the minibatches**: a ``DataLoader`` with ``shuffle=True, drop_last=True``: each epoch
   is a new permutation of the pairs cut into ``N // batch_size`` minibatches (2,000
   epochs of 144 on ``maze.pt``), where the book draws every minibatch with replacement.

Everything else is the book's: the normalizers, ``L_BC``, ``dm_loss`` with its antithetic
steps and shared noise, the clip, the decay. :func:`train_policy_as_authors` is that loop
with these three choices in place of the book's.
"""

from __future__ import annotations

import math

import torch
from torch import nn
from tqdm.auto import tqdm

from dbc_lite import device, validate
from dbc_lite.core.demonstrations import Demonstrations, normalized_pairs
from dbc_lite.core.guide import Guide
from dbc_lite.core.nets import gradient_step, linear_decay
from dbc_lite.core.policy import Policy, bc_loss, check_inputs, check_training

ADAM_EPS = 1e-12  # rl-toolkit/rlf/algos/base_net_algo.py: --eps default, _create_opt
HIDDEN_GAIN = math.sqrt(2)  # rl-toolkit/rlf/rl/model.py: def_mlp_weight_init


def authors_init(policy: Policy) -> Policy:
    """Re-initialize ``policy``'s network as the authors' ``BasicPolicy(MLPBasic)`` is:
    hidden layers orthogonal with gain √2 and zero biases, the output layer PyTorch's
    default ``nn.Linear`` initialization. Draws from torch's global generator; returns
    the policy."""
    linears = [m for m in policy.net if isinstance(m, nn.Linear)]
    for layer in linears[:-1]:
        nn.init.orthogonal_(layer.weight, gain=HIDDEN_GAIN)
        nn.init.zeros_(layer.bias)
    linears[-1].reset_parameters()
    return policy


def epoch_batches(n: int, batch_size: int, steps: int, generator: torch.Generator):
    """The minibatch indices of ``steps`` steps as a shuffled ``DataLoader`` with
    ``drop_last=True`` gives them: per epoch a permutation of ``range(n)`` cut into
    ``n // batch_size`` full minibatches, the rest of the permutation dropped."""
    per_epoch = n // batch_size
    if per_epoch == 0:
        raise validate.InputError(f"batch_size {batch_size} exceeds the {n} pairs: a "
                                  "DataLoader with drop_last=True would give no minibatch")
    step = 0
    while step < steps:
        perm = torch.randperm(n, generator=generator, device=generator.device)
        for b in range(min(per_epoch, steps - step)):
            yield perm[b * batch_size:(b + 1) * batch_size]
        step += per_epoch


def train_policy_as_authors(
    demos: Demonstrations,
    steps: int,
    lr: float,
    guide: Guide | None = None,
    lam: float = 0.0,
    batch_size: int = 128,
    width: int = 256,
    depth: int = 3,
    seed: int = 0,
    progress: bool = True,
    min_std: float | None = None,
) -> tuple[Policy, dict[str, list[float]]]:
    """Train a policy with ``L_BC + λ · guide.loss`` (Eq. 6) as the authors' code does
    (the module's three differences from :func:`dbc_lite.core.policy.train_policy`).

    Args:
        demos: expert demonstrations.
        steps: gradient steps (the authors' epochs × ``len(demos) // batch_size``).
        lr: initial learning rate, decayed linearly to 0; gradients clipped at 0.5.
        guide: a fitted, frozen guide; required when ``lam > 0``.
        lam: λ (their ``coeff``); 0 is their BC.
        seed: seeds the initialization, the epochs' permutations and the diffusion noise.
        min_std: zero the states' dimensions of smaller spread.

    Returns:
        The trained policy and the per-step history of ``bc_loss``, ``dm_loss``, ``total``.

    Raises:
        InputError: a bad argument, or a loss that became NaN or infinite.
    """
    check_inputs(demos, steps, lr, batch_size, width, depth, guide)
    check_training(lam, True, guide is not None)
    validate.integer("seed", seed, None)
    states, actions, obs_norm, act_norm = normalized_pairs(demos, min_std)
    torch.manual_seed(seed)
    policy = authors_init(Policy(obs_norm, act_norm, width, depth))
    g = device.generator(seed, states.device)
    opt = torch.optim.Adam(policy.parameters(), lr=lr, eps=ADAM_EPS, fused=True)
    sched = linear_decay(opt, steps)
    history: dict[str, list[float]] = {"bc_loss": [], "dm_loss": [], "total": []}
    use_guide = guide is not None and lam > 0
    batches = epoch_batches(len(states), batch_size, steps, g)
    for idx in tqdm(batches, total=steps, desc="policy (the authors' loop)",
                    disable=not progress):
        s, a = states[idx], actions[idx]
        a_hat = policy(s)
        l_bc = bc_loss(a_hat, a)
        l_dm = (guide.loss(s, a_hat, a, generator=g) if use_guide
                else torch.zeros((), device=s.device))
        total = l_bc + lam * l_dm
        validate.finite_loss(len(history["total"]), total, bc_loss=l_bc, dm_loss=l_dm)
        gradient_step(total, opt, policy.parameters(), sched)
        history["bc_loss"].append(l_bc.item())
        history["dm_loss"].append(l_dm.item())
        history["total"].append(total.item())
    return policy.eval(), history
