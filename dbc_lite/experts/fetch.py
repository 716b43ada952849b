"""Scripted Fetch experts and their demonstrations (paper Table 1; book chapter "The
benchmark").

FETCHPUSH and FETCHPICK demonstrations come from scripted P-controllers, as the authors'
do. The observation is ``[observation (25), desired_goal (3)]``
(:func:`dbc_lite.envs.flatten_obs`); in it, ``[0:3]`` is the gripper position, ``[3:6]``
the object position and ``[25:28]`` the goal. An action is a displacement of the gripper
in units of 5 cm per step, and a finger command (+1 opens, −1 closes).
"""

from __future__ import annotations

import numpy as np
from tqdm.auto import tqdm

from dbc_lite.core.demonstrations import Demonstrations
from dbc_lite.experts.episodes import demo_seed, expert_episode
from dbc_lite.envs import flatten_obs, get_task, make_env

FETCH_GRIP, FETCH_OBJECT, FETCH_GOAL = slice(0, 3), slice(3, 6), slice(25, 28)
FETCH_STEP = 0.05  # metres of gripper motion per unit of action


def _move_toward(grip: np.ndarray, target: np.ndarray, gain: float, limit: float = 1.0
                 ) -> np.ndarray:
    """The P-controller ``gain · (target − grip) / 5 cm``, scaled down to length ``limit``
    when longer (scaling, unlike clipping each axis, keeps the direction)."""
    move = gain * (target - grip) / FETCH_STEP
    length = np.linalg.norm(move)
    return move * (limit / length) if length > limit else move


class FetchPushExpert:
    """Scripted FETCHPUSH controller: approach behind the object, lower, push to the goal.

    "Behind" is on the far side of the object from the goal, so that pushing moves the
    object along the line to the goal. The controller picks its phase from the geometry
    at every step, so it goes back to the approach whenever the object slides off line:

    1. *approach*: rise in place, then travel above the point ``behind`` the object;
    2. *lower*: down to the object's height behind it;
    3. *push*: toward the point ``contact`` short of the goal, fingers closed;
    4. *hold*: once the object is within ``done`` of the goal, keep still.

    ``behind``, ``contact``, ``hover`` and ``done`` are distances (m): behind the object
    to approach, from gripper to object while pushing, above the object to travel at, and
    to the goal at which the object is left alone; ``gain`` is the P-gain.
    """

    def __init__(self, behind: float = 0.06, contact: float = 0.035, gain: float = 1.0,
                 hover: float = 0.08, done: float = 0.02):
        self.behind, self.contact, self.gain = behind, contact, gain
        self.hover, self.done = hover, done

    def reset(self, obs: np.ndarray, rng: np.random.Generator | None = None) -> None:
        """Nothing to plan: the phase is read from each observation."""

    def act(self, obs: np.ndarray) -> np.ndarray:
        grip, obj, goal = obs[FETCH_GRIP], obs[FETCH_OBJECT], obs[FETCH_GOAL]
        to_goal = goal[:2] - obj[:2]
        d = to_goal / max(np.linalg.norm(to_goal), 1e-6)
        rel = grip[:2] - obj[:2]
        along = rel @ d  # negative when the gripper is behind the object
        lateral = np.linalg.norm(rel - along * d)
        behind_xy = obj[:2] - self.behind * d
        low = grip[2] < obj[2] + 0.02
        if np.linalg.norm(to_goal) < self.done:
            move = np.zeros(3)  # at the goal: hold still, do not knock it off again
        elif low and lateral < 0.02 and -self.behind - 0.015 < along < -0.02:
            # Push: aim at the point behind the goal, at the object's height.
            target = np.r_[goal[:2] - self.contact * d, obj[2]]
            move = _move_toward(grip, target, self.gain, limit=0.5)
        elif np.linalg.norm(grip[:2] - behind_xy) < 0.015:
            move = _move_toward(grip, np.r_[behind_xy, obj[2]], self.gain)  # lower
        elif grip[2] < obj[2] + self.hover - 0.01:
            # Rise in place first: travelling low would sweep the object off the table.
            move = _move_toward(grip, np.r_[grip[:2], obj[2] + self.hover], self.gain)
        else:
            move = _move_toward(grip, np.r_[behind_xy, obj[2] + self.hover], self.gain)
        return np.r_[move, -1.0].astype(np.float32)


class FetchPickExpert:
    """Scripted FETCHPICK controller: approach above, descend, grasp, lift, carry.

    A small state machine (its phase persists between steps, because grasping takes a
    few steps with no visible progress):

    0. *approach*: above the object, fingers open;
    1. *descend*: to the object's centre;
    2. *grasp*: close the fingers for ``grasp_steps`` steps;
    3. *carry*: lift and move to the goal; back to 0 if the object slips out.
    ``hover``: height to approach at (m); ``gain``: P-gain; ``grasp_steps``: steps of
    closing the fingers.
    """

    def __init__(self, hover: float = 0.05, gain: float = 1.0, grasp_steps: int = 3):
        self.hover, self.gain, self.grasp_steps = hover, gain, grasp_steps
        self.phase, self.timer = 0, 0

    def reset(self, obs: np.ndarray, rng: np.random.Generator | None = None) -> None:
        self.phase, self.timer = 0, 0

    def act(self, obs: np.ndarray) -> np.ndarray:
        grip, obj, goal = obs[FETCH_GRIP], obs[FETCH_OBJECT], obs[FETCH_GOAL]
        if self.phase == 3 and np.linalg.norm(obj - grip) > 0.03:
            self.phase = 0  # dropped it
        if self.phase == 0:
            target, fingers = obj + [0.0, 0.0, self.hover], 1.0
            if np.linalg.norm(grip[:2] - obj[:2]) < 0.01:
                self.phase = 1
        if self.phase == 1:
            target, fingers = obj, 1.0
            if np.linalg.norm(grip - obj) < 0.01:
                self.phase, self.timer = 2, 0
        if self.phase == 2:
            target, fingers = grip, -1.0
            self.timer += 1
            if self.timer >= self.grasp_steps:
                self.phase = 3
        if self.phase == 3:
            target, fingers = goal, -1.0
        move = _move_toward(grip, target, self.gain)
        return np.r_[move, fingers].astype(np.float32)


class AuthorsPickController:
    """FETCHPICK's scripted controller with the phases, gains, gripper commands and episode
    ends of the authors' demonstration script (``dbc/envs/fetch/fetch_pickplace_dems.py``
    in NTURobotLearningLab/DBC, itself after OpenAI baselines' Fetch data generation);
    written here, not copied. With ``rel = object − grip`` (``obs[6:9]``):

    0. *approach above*: ``6 (rel + (0, 0, 0.03))``, fingers ``+0.05`` (open), until that
       vector is shorter than 5 mm;
    1. *descend*: ``6 rel``, fingers ``−0.005`` (closing), until ``|rel| < 5 mm``;
    2. *carry*: ``6 (goal − object)``, fingers ``−0.005``, until ``|goal − object| < 1 cm``;
    3. *hold*: no motion, fingers ``−0.005``.

    Actions are not clipped (the environment clips them to ±1, as theirs did); a phase
    whose condition already holds passes to the next in the same step, as their
    successive loops do. Episodes end at the first success (:func:`collect_fetch`).
    """

    GAIN, ABOVE, OPEN, CLOSE = 6.0, 0.03, 0.05, -0.005
    NEAR, AT_GOAL = 0.005, 0.01

    def __init__(self):
        self.phase = 0

    def reset(self, obs: np.ndarray, rng: np.random.Generator | None = None) -> None:
        self.phase = 0

    def act(self, obs: np.ndarray) -> np.ndarray:
        rel, obj, goal = obs[6:9], obs[FETCH_OBJECT], obs[FETCH_GOAL]
        above = rel + [0.0, 0.0, self.ABOVE]
        if self.phase == 0 and np.linalg.norm(above) < self.NEAR:
            self.phase = 1
        if self.phase == 1 and np.linalg.norm(rel) < self.NEAR:
            self.phase = 2
        if self.phase == 2 and np.linalg.norm(goal - obj) < self.AT_GOAL:
            self.phase = 3
        move = {0: above, 1: rel, 2: goal - obj, 3: np.zeros(3)}[self.phase]
        fingers = self.OPEN if self.phase == 0 else self.CLOSE
        return np.r_[self.GAIN * move, fingers].astype(np.float32)


FETCH_EXPERTS = {"fetch_push": FetchPushExpert, "fetch_pick": FetchPickExpert}
# The experts of a protocol's data (:class:`dbc_lite.protocols.FetchData`): ours, and the
# authors'-style FETCHPICK controller.
PROTOCOL_EXPERTS = {("fetch_push", "dbc-lite-v1"): FetchPushExpert,
                    ("fetch_pick", "dbc-lite-v1"): FetchPickExpert,
                    ("fetch_pick", "authors"): AuthorsPickController}


def fetch_episode(env, expert, seed: int, max_steps: int
                  ) -> tuple[list[np.ndarray], list[np.ndarray], bool]:
    """One scripted Fetch episode: observations, actions, success at its last step (the
    episode ends early when the environment terminates it: at the first success under a
    :class:`dbc_lite.protocols.GoalCheck` that ends episodes)."""
    o, _ = env.reset(seed=seed)
    obs = flatten_obs(o)
    expert.reset(obs)
    return expert_episode(env, expert, obs, max_steps, flatten_obs,
                          lambda obs, info, terminated, truncated: (
                              bool(info["is_success"]), terminated or truncated))


def collect_fetch(task_id: str, n_transitions: int, seed: int = 0,
                  only_successes: bool = True, progress: bool = True,
                  data=None) -> Demonstrations:
    """Demonstrations of a scripted Fetch expert, whole episodes, until at least
    ``n_transitions`` pairs are kept (Table 1; chapter "The benchmark").

    Episode ``k`` is reset with :func:`~dbc_lite.experts.episodes.demo_seed`. With
    ``data=None`` (``"dbc-lite-v1"``): our P-controller's whole 50-step successful
    episodes, since that protocol scores success at the end (the policy must hold the
    object at the goal). With a :class:`dbc_lite.protocols.FetchData`: its expert and
    sampler; the ``"authors"`` expert's episodes end at their first success and all are
    kept, as the authors' trajectory saver keeps them.

    Raises:
        ValueError: an unknown Fetch task or expert, or ``n_transitions < 1``.
    """
    from dbc_lite.protocols import LEGACY, wrap_fetch

    expert_name = data.expert if data is not None else LEGACY
    if (task_id, expert_name) not in PROTOCOL_EXPERTS:
        raise ValueError(f"no scripted expert {expert_name!r} for {task_id!r}; known: "
                         f"{sorted(PROTOCOL_EXPERTS)}")
    if n_transitions < 1:
        raise ValueError(f"n_transitions must be >= 1, got {n_transitions}")
    task = get_task(task_id)
    expert = PROTOCOL_EXPERTS[(task_id, expert_name)]()
    env = make_env(task_id)
    authors = expert_name == "authors"
    if data is not None:
        env = wrap_fetch(env, data.reset, end_on_success=authors)
    keep_failures = authors or not only_successes
    obs_list, act_list, ends, k = [], [], [], 0
    with tqdm(total=n_transitions, desc=f"expert on {task_id}", disable=not progress) as bar:
        while len(obs_list) < n_transitions:
            if k > 10 + 2 * n_transitions // task.max_steps + (n_transitions if authors else 0):
                raise RuntimeError(f"the expert succeeded in only {len(ends)} of {k} episodes")
            ep_obs, ep_act, success = fetch_episode(env, expert, demo_seed(seed, k),
                                                    task.max_steps)
            k += 1
            if success or keep_failures:
                obs_list += ep_obs
                act_list += ep_act
                ends.append(len(obs_list))
                bar.update(len(ep_obs))
    env.close()
    return Demonstrations(np.array(obs_list), np.array(act_list), np.array(ends))


def fetch_expert_success_rate(task_id: str, n_episodes: int, seed: int = 0) -> float:
    """Percentage of ``n_episodes`` the scripted Fetch expert ends at the goal."""
    if task_id not in FETCH_EXPERTS:
        raise ValueError(f"no scripted expert for {task_id!r}; known: {sorted(FETCH_EXPERTS)}")
    task, expert, env = get_task(task_id), FETCH_EXPERTS[task_id](), make_env(task_id)
    wins = sum(fetch_episode(env, expert, demo_seed(seed, k), task.max_steps)[2]
               for k in range(n_episodes))
    env.close()
    return 100.0 * wins / n_episodes
