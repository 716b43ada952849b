"""The authors' own trained MAZE diffusion model as DBC's guide (paper Eq. 2-5; book
chapter "DBC", section "With the authors' own settings").

The authors publish one trained DDPM for MAZE, ``data/dm/trained_models/maze_ddpm.pt`` of
NTURobotLearningLab/DBC (commit 72fd19c), and their DBC loads it for every seed. It is a
``state_dict`` of their ``MLPDiffusion`` (``dbc/ddpm.py``; width 128, ``depth=4``, 1,000
steps, their sigmoid β schedule, :func:`dbc_lite.core.diffusion.sigmoid_beta_schedule` with
``rescaled=False``), whose
forward pass uses three step-conditioned hidden layers (``linears.0/2/4`` with
``step_embeddings.0-2``) and the output layer ``linears.8`` (``linears.6`` is built but never
called): exactly our :class:`~dbc_lite.core.nets.StepConditionedMLP` of depth
``embedded_layers(4, "authors") = 3``, so :func:`load_authors_maze_ddpm` copies its weights
into our :class:`~dbc_lite.core.diffusion.DDPM` unchanged.

It was trained in another space than our policy's, so its guide maps each pair first
(:class:`AuthorsMazeGuide`):

1. **frame**: it saw ``maze.pt`` as published, in D4RL's maze2d frame, while the book reads
   ``maze.pt`` into PointMaze's (:func:`dbc_lite.envs.d4rl_to_pointmaze`, with the
   protocol's particle offset); :func:`pointmaze_to_d4rl` undoes that map;
2. **normalization**: it saw each of the 8 numbers standardized with ``maze.pt``'s own
   mean and unbiased standard deviation, ``clamp((x − mean) / (std + 1e-8), −10, 10)``
   (their ``norm_vec``), while the policy's pairs are standardized by the book's
   normalizers of the mapped data; the guide undoes ours and applies theirs.

Which actions it is fed is a choice, ``actions``: ``"standardized"`` (the default, and what
the book's experiments use) feeds it actions standardized as it was trained on them, which
is what the authors' DBC does: their ``DBC`` is a ``BaseILAlgo``
(``rl-toolkit/rlf/algos/il/base_il.py``), whose ``_adjust_action`` standardizes the expert
actions with ``maze.pt``'s mean and standard deviation (``--il-in-action-norm``, on by
default and in every MAZE config), so their policy predicts standardized actions and both
pairs reach the model standardized, as ``dbc/ddpm.py`` (``norm_vec``) trained it.
``"raw"`` feeds it the raw actions instead, which no one's code does: a check that the
model tells the two spaces apart (its loss on the expert pairs is then worse).
"""

from __future__ import annotations

import torch

from dbc_lite import device
from dbc_lite.data import DatasetError, official_path
from dbc_lite.core.demonstrations import Demonstrations, Normalizer, check_demonstrations
from dbc_lite.core.diffusion import (AUTHORS_ARCHITECTURE, DDPM, embedded_layers,
                                     register_schedule, sigmoid_beta_schedule)
from dbc_lite.core.guide import check_pairs, dm_loss
from dbc_lite.core.nets import freeze
from dbc_lite.task_settings import AUTHORS_TASKS, MAZE
from dbc_lite.validate import InputError

# Their ddpm.py's settings for maze.pt (their README's pretraining command): its hidden
# width, --depth 4 (its default), 1,000 diffusion steps; 6 state and 2 action numbers.
WIDTH, DEPTH, N_STEPS = AUTHORS_TASKS["maze"].dm_width, 4, MAZE.diffusion_steps
OBS_DIM, ACTION_DIM = 6, 2
ACTION_INPUTS = ("standardized", "raw")

# PointMaze -> D4RL for maze2d-medium's 8 x 8 map, one number at a time:
# d4rl[j] = sign[j] * pointmaze[perm[j]] + centre[j] - offset (positions and goals).
_OBS_PERM, _OBS_SIGN = [1, 0, 3, 2, 5, 4], [-1.0, 1.0, -1.0, 1.0, -1.0, 1.0]
_ACT_PERM, _ACT_SIGN = [1, 0], [-1.0, 1.0]
_POSITIONS = [0, 1, 4, 5]  # x, y of the ball and of the goal


def pointmaze_to_d4rl(obs: torch.Tensor, actions: torch.Tensor, offset: float = 0.0,
                      n_rows: int = 8, n_cols: int = 8) -> tuple[torch.Tensor, torch.Tensor]:
    """The inverse of :func:`dbc_lite.envs.d4rl_to_pointmaze`: PointMaze observations
    ``[x, y, vx, vy, gx, gy]`` and actions (``(..., 6)`` and ``(..., 2)``) back to D4RL's
    maze2d frame, ``x_d4rl = (n_rows − 1)/2 − y_gym − offset``, ``y_d4rl = x_gym +
    (n_cols − 1)/2 − offset``, ``vx_d4rl = −vy_gym``, ``vy_d4rl = vx_gym`` (goals as
    positions, actions as velocities).

    Raises:
        InputError: observations or actions without 6 or 2 numbers in their last axis.
    """
    if obs.shape[-1] != OBS_DIM or actions.shape[-1] != ACTION_DIM:
        raise InputError(f"MAZE pairs have {OBS_DIM} observation and {ACTION_DIM} action "
                         f"numbers, got {tuple(obs.shape)} and {tuple(actions.shape)}")
    centre = torch.zeros(OBS_DIM, dtype=obs.dtype, device=obs.device)
    centre[[0, 4]] = (n_rows - 1) / 2 - offset
    centre[[1, 5]] = (n_cols - 1) / 2 - offset
    sign = torch.tensor(_OBS_SIGN, dtype=obs.dtype, device=obs.device)
    act_sign = torch.tensor(_ACT_SIGN, dtype=actions.dtype, device=actions.device)
    return obs[..., _OBS_PERM] * sign + centre, actions[..., _ACT_PERM] * act_sign


def _their_state_dict(raw: dict) -> dict[str, torch.Tensor]:
    """Their ``MLPDiffusion`` state_dict renamed into our ε-network's
    (``linears.2i`` -> ``inputs.i``, ``linears.8`` -> ``output``; the unused ``linears.6``
    is dropped), shapes checked."""
    layers = embedded_layers(DEPTH, AUTHORS_ARCHITECTURE)
    names = {f"linears.{2 * i}": f"inputs.{i}" for i in range(layers)}
    names[f"linears.{2 * DEPTH}"] = "output"
    names.update({f"step_embeddings.{i}": f"step_embeddings.{i}" for i in range(layers)})
    out = {}
    for theirs, ours in names.items():
        for part in ("weight", "bias") if theirs.startswith("linears") else ("weight",):
            key = f"{theirs}.{part}"
            if key not in raw:
                raise DatasetError(f"maze_ddpm.pt lacks {key}: it is not the authors' "
                                   f"MLPDiffusion (depth {DEPTH}) state_dict")
            out[f"eps_net.{ours}.{part}"] = raw[key]
    return out


def load_authors_maze_ddpm(data_dir=None) -> DDPM:
    """The authors' trained MAZE DDPM (``maze_ddpm.pt``, sha256 checked, downloaded on a
    user's machine by :func:`dbc_lite.data.official_path`) as our frozen
    :class:`~dbc_lite.core.diffusion.DDPM`, on the current device. Its inputs are D4RL-frame
    pairs standardized with ``maze.pt``'s statistics (:class:`AuthorsMazeGuide` maps ours).

    Raises:
        DatasetError: the file is missing, corrupt or not their MLPDiffusion.
    """
    # Saved from a GPU (cuda:0 storages): read onto the CPU, then placed where we train.
    raw = torch.load(official_path("maze_ddpm", data_dir), map_location="cpu",
                     weights_only=True)
    ddpm = DDPM(OBS_DIM + ACTION_DIM, N_STEPS, WIDTH,
                embedded_layers(DEPTH, AUTHORS_ARCHITECTURE))
    # The noise schedule it was trained with (theirs, not the book's rescaled one).
    register_schedule(ddpm, sigmoid_beta_schedule(N_STEPS, rescaled=False))
    state = ddpm.state_dict()
    state.update(_their_state_dict(raw))
    try:
        ddpm.load_state_dict(state)
    except RuntimeError as e:  # a shape that differs: another model
        raise DatasetError(f"maze_ddpm.pt does not fit the authors' MLPDiffusion of width "
                           f"{WIDTH}, depth {DEPTH}: {str(e).splitlines()[-1]}") from None
    return freeze(ddpm.to(device.current()))


def maze_pt_normalizers(data_dir=None) -> tuple[Normalizer, Normalizer]:
    """The normalizers the authors' DDPM was trained with: ``maze.pt``'s own mean and
    unbiased standard deviation of its states and actions, in D4RL's frame, clamped to
    ±10 (their ``norm_vec``; :class:`dbc_lite.core.demonstrations.Normalizer` is the same formula)."""
    raw = torch.load(official_path("maze", data_dir), weights_only=True)
    return Normalizer(raw["obs"]), Normalizer(raw["actions"])


class AuthorsMazeGuide:
    """DBC's guide (Eq. 5) with the authors' trained ``maze_ddpm.pt``, for policies
    trained on ``maze.pt`` read into PointMaze (:func:`dbc_lite.data.load_official`).

    It takes pairs as :func:`dbc_lite.core.policy.train_policy` gives them, standardized by the
    book's normalizers of the demonstrations (``obs_normalizer``, ``action_normalizer``),
    and maps them into the model's space (:meth:`to_model`) before :func:`dm_loss`.

    Args:
        ddpm: the loaded model (:func:`load_authors_maze_ddpm`).
        obs_normalizer, action_normalizer: the book's normalizers of the demonstrations the
            policy trains on (PointMaze frame).
        model_obs, model_actions: the model's own (:func:`maze_pt_normalizers`).
        d4rl_offset: the particle offset the demonstrations were mapped with.
        actions: ``"standardized"`` or ``"raw"`` (see the module's docstring).
    """

    name = "DM (the authors' maze_ddpm.pt)"
    normalized = True

    def __init__(self, ddpm: DDPM, obs_normalizer: Normalizer, action_normalizer: Normalizer,
                 model_obs: Normalizer, model_actions: Normalizer, d4rl_offset: float,
                 actions: str = "standardized"):
        if actions not in ACTION_INPUTS:
            raise InputError(f"actions must be one of {ACTION_INPUTS}, got {actions!r}")
        self.ddpm, self.dim = ddpm, OBS_DIM + ACTION_DIM
        self.obs_dim, self.action_dim = OBS_DIM, ACTION_DIM
        self.obs_normalizer, self.action_normalizer = obs_normalizer, action_normalizer
        self.model_obs, self.model_actions = model_obs, model_actions
        self.d4rl_offset, self.actions = d4rl_offset, actions
        on = ddpm.betas.device
        # The four normalizers' statistics where the pairs are, once.
        self._stats = [t.to(on) for t in (obs_normalizer.mean, obs_normalizer.std,
                                          action_normalizer.mean, action_normalizer.std,
                                          model_obs.mean, model_obs.std,
                                          model_actions.mean, model_actions.std)]

    fitted = True

    def to_model(self, states: torch.Tensor, actions: torch.Tensor
                 ) -> tuple[torch.Tensor, torch.Tensor]:
        """Pairs standardized by the book's normalizers (PointMaze frame; ``actions`` may
        be ``(K, B, 2)``) as the model's inputs: raw PointMaze numbers, then D4RL's frame
        (:func:`pointmaze_to_d4rl`), then ``maze.pt``'s standardization (clamped to ±10;
        the actions left raw when ``actions="raw"``)."""
        om, os_, am, as_, mom, mos, mam, mas = self._stats
        eps, clamp = Normalizer.EPS, Normalizer.CLAMP
        obs, act = pointmaze_to_d4rl(states * (os_ + eps) + om, actions * (as_ + eps) + am,
                                     self.d4rl_offset)
        s = ((obs - mom) / (mos + eps)).clamp(-clamp, clamp)
        a = act if self.actions == "raw" else ((act - mam) / (mas + eps)).clamp(-clamp, clamp)
        return s, a

    def loss(self, states, agent_actions, expert_actions, generator=None):
        """:func:`dm_loss` (Eq. 5) of the mapped pairs: the same steps and noise for the
        agent's and the expert's actions; ``agent_actions`` ``(B, 2)`` or ``(K, B, 2)``."""
        check_pairs(states, agent_actions, expert_actions, self.dim)
        s, a_hat = self.to_model(states, agent_actions)
        _, a = self.to_model(states, expert_actions)
        return dm_loss(self.ddpm, s, a_hat, a, True, generator)

    def stacked_loss(self, states, agent_actions, expert_actions, generator=None):
        """:meth:`loss` for ``K`` stacked policies (``(K, B, 2)`` actions): ``(K,)``."""
        return self.loss(states, agent_actions, expert_actions, generator)

    def score(self, states, actions, n_draws: int = 8, generator=None) -> torch.Tensor:
        """Per-pair ``L_diff`` (Eq. 2) of the mapped pairs over ``n_draws`` noise draws."""
        check_pairs(states, actions, actions, self.dim)
        s, a = self.to_model(states, actions)
        x = torch.cat([s, a], -1)
        with torch.no_grad():
            return torch.stack([self.ddpm.diffusion_loss(x, reduction="none",
                                                         generator=generator)
                                for _ in range(n_draws)]).mean(0)


def authors_maze_guide(demos: Demonstrations, d4rl_offset: float,
                       actions: str = "standardized", data_dir=None) -> AuthorsMazeGuide:
    """The authors' ``maze_ddpm.pt`` as the guide of a policy trained on ``demos``
    (``maze.pt`` read with ``d4rl_offset``; chapter "DBC").

    Raises:
        InputError: demonstrations that are not MAZE's (6 + 2 numbers per pair), or an
            unknown ``actions``; DatasetError: a missing or corrupt file.
    """
    check_demonstrations(demos)
    if demos.obs.shape[1] != OBS_DIM or demos.actions.shape[1] != ACTION_DIM:
        raise InputError(f"the authors' maze_ddpm.pt models MAZE pairs of {OBS_DIM} + "
                         f"{ACTION_DIM} numbers; these demonstrations have "
                         f"{demos.obs.shape[1]} + {demos.actions.shape[1]}")
    if actions not in ACTION_INPUTS:
        raise InputError(f"actions must be one of {ACTION_INPUTS}, got {actions!r}")
    model_obs, model_actions = maze_pt_normalizers(data_dir)
    return AuthorsMazeGuide(load_authors_maze_ddpm(data_dir), Normalizer(demos.obs),
                            Normalizer(demos.actions), model_obs, model_actions,
                            d4rl_offset, actions)
