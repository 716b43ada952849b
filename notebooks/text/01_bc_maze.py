# ---
# jupyter:
#   jupytext:
#     formats: ipynb,text//py:percent
#     text_representation:
#       extension: .py
#       format_name: percent
#       format_version: '1.3'
#       jupytext_version: 1.19.8
#   kernelspec:
#     display_name: Python 3
#     language: python
#     name: python3
# ---

# %% [markdown]
# # Behavioral cloning on MAZE
#
# Behavioral cloning (BC) {cite}`pomerleau1989alvinn` learns a policy from expert
# demonstrations by plain supervised learning: given a state $s$, predict the expert's
# action $a$. This chapter builds the MAZE task of the paper {cite}`chen2024dbc`, a
# scripted expert that solves it, and the BC baseline that DBC improves on.
#
# **What you will learn**
#
# - the MAZE task: a point mass in gymnasium-robotics' `PointMaze_Medium-v3`
#   {cite}`gymnasium_robotics2023`, with the goal in the observation;
# - how the expert demonstrations are made (a grid planner plus a PD controller);
# - how BC is trained ($L_\text{BC}$, Eq. 1 of the paper) and evaluated (success rate over
#   100 episodes), and where it fails.
#
# **Run time**: about 2 minutes on one core (1.5 minutes measured on one core of our 2-core machine, beside one other chapter), most
# of it training BC (twice, with the exercise's solution).
# Symbols are listed on the {ref}`notation` page. Terms such as *seed*, *protocol* and *the rule* are explained in the {ref}`glossary`.

# %% tags=["hide-input"]
# %matplotlib inline
import tempfile

import matplotlib.pyplot as plt
import numpy as np
from IPython.display import display

from dbc_book import chapters, minari_io, plotting
from dbc_lite import envs, evaluation, experts
from dbc_lite.core import policy
from dbc_book.budget import get_budget

budget = get_budget()  # the default settings: 10,000 steps (a quick check sets a few hundred)

# %% [markdown]
# ## The task
#
# The agent is a ball pushed by a 2-D force $a \in [-1, 1]^2$ through the medium maze. Its
# observation is $s = [x, y, v_x, v_y, g_x, g_y]$: position, velocity, and the goal. Each
# episode draws a random start cell and goal cell (plus up to ±0.25 of noise on both); it
# ends with success when the ball is within 0.45 of the goal, or after 600 steps.

# %%
task = envs.get_task("maze")
env = envs.make_env("maze")
print(task)
print("action space:", env.action_space)
obs, _ = env.reset(seed=0)
print("flattened observation [x, y, vx, vy, gx, gy]:", envs.flatten_obs(obs).round(2))
env.close()

# %% [markdown]
# ## The expert
#
# The expert plans the shortest path over the maze's grid with breadth-first search and
# follows the centres of the cells on it with a PD controller,
#
# $$a = \operatorname{clip}\big(10\,(w - p) - 1 \cdot v,\; -1,\; 1\big),$$
#
# where $p$ and $v$ are the position and velocity and $w$ is the current waypoint (the goal
# itself for the last leg). Each intermediate waypoint is moved by up to 0.2 at random, so
# the demonstrations are not all on one line. This is the recipe the authors describe for
# their MAZE data (the D4RL `maze2d-medium` waypoint controller {cite}`fu2020d4rl`).

# %%
expert_rate = experts.expert_success_rate("maze", 50, seed=0)
demos = experts.collect("maze", 100, seed=0)  # the 100 that BC learns from below
lengths = np.diff(demos.episode_ends, prepend=0)
print(f"expert success over 50 episodes: {expert_rate:.0f}%")
print(f"{demos.n_episodes} demonstrations, {len(demos)} state-action pairs, "
      f"mean episode length {lengths.mean():.0f} steps")

# %% mystnb={"figure": {"caption": "The expert's 100 demonstrations in the MAZE (positions in metres; circles: starts, stars: goals).", "name": "fig-maze-demos"}}
fig, ax = plt.subplots(figsize=(5, 5))
plotting.plot_trajectories(task.maze_map, [o for o, _ in demos.episodes()], ax=ax,
                           alpha=0.4, max_count=100)
ax.set_title(f"{demos.n_episodes} expert demonstrations (stars: goals)")
plt.show()

# %% [markdown]
# The expert's trajectories cover the corridors of the maze; each one starts at a circle and
# ends at its goal (a star).
#
# The demonstrations can also leave the book as a [Minari](https://minari.farama.org)
# dataset, the Farama Foundation's format for offline data that gymnasium-robotics users
# reach for first, and come back unchanged: `minari_io` writes them into a folder and reads
# them back for the `maze` task. (`minari_io.load_minari` also reads the D4RL PointMaze
# datasets, such as `D4RL/pointmaze/medium-v2`, once a user with network access has
# downloaded them with Minari.)
#

# %% tags=["hide-input"]
with tempfile.TemporaryDirectory() as folder:
    path = minari_io.export_minari(demos, "dbc-lite/maze-expert-v0", task="maze", root=folder)
    back = minari_io.load_minari(path, task="maze")
same = all(np.array_equal(getattr(back, k), getattr(demos, k))
           for k in ("obs", "actions", "episode_ends"))
print(f"{back.n_episodes} episodes, {len(back)} steps back from Minari; identical: {same}")

# %% [markdown]
# ## Behavioral cloning
#
# BC fits a deterministic policy $\pi(s)$ to the expert pairs by minimizing
#
# $$L_\text{BC} = \mathbb{E}_{(s, a)}\, \lVert \pi(s) - a \rVert^2 \qquad \text{(Eq. 1)}$$
#
# in the normalized space of states and actions. The policy is the authors' MLP (3 hidden
# layers of 256 Tanh units, orthogonal initialization, linear output), trained with Adam and
# a learning rate decayed linearly to 0. `train_policy` with `lam=0` is exactly BC. The
# cell below trains it on the 100 demonstrations, for 10,000 steps; its progress bar shows
# $L_\text{BC}$ as it falls (about 40 s on one core).

# %%
steps, lr, seed = budget.policy_steps, budget.policy_lr, 1  # 10,000 steps at lr 1e-3
bc_policy, history = policy.train_policy(demos, steps, lr, lam=0.0,
                                         batch_size=budget.batch_size, seed=seed)

# %% mystnb={"figure": {"caption": "BC's training loss $L_\\text{BC}$ per gradient step, in the run above (10,000 steps, seed 1).", "name": "fig-bc-loss"}}
bc_loss = history["bc_loss"]  # L_BC at each step of the run above

fig, ax = plt.subplots(figsize=(6, 3))
ax.plot(bc_loss, lw=0.5, alpha=0.5, label="per step")
window = max(1, len(bc_loss) // 50)
ax.plot(np.convolve(bc_loss, np.ones(window) / window, mode="valid"),
        label=f"moving mean ({window} steps)")
ax.set_yscale("log")
ax.set_xlabel("gradient step")
ax.set_ylabel("$L_{BC}$ (normalized actions)")
ax.set_title("BC's training loss on 100 demonstrations")
ax.legend()
plt.show()

# %% [markdown]
# ## Evaluation
#
# We roll the policy out in fresh episodes. `evaluate` steps all episodes together and
# calls the policy once per step for the whole batch; episode $k$ of an evaluation seed
# always starts the same way, so two policies evaluated with the same seed face the same
# starts and goals. A random policy gives the floor.

# %%
episodes = budget.eval_episodes  # 100 fresh episodes
bc_eval = evaluation.evaluate(bc_policy.act, "maze", episodes, seed=1, record=True)
rng = np.random.default_rng(0)
random_eval = evaluation.evaluate(lambda o: rng.uniform(-1, 1, (len(o), 2)), "maze",
                                episodes, seed=1)
print(f"BC:     success {bc_eval.success_rate:5.1f}% over {episodes} episodes "
      f"({bc_eval.episodes_per_second:.0f} episodes/s)")
print(f"random: success {random_eval.success_rate:5.1f}%")

# %% [markdown]
# ## Where BC fails
#
# Below, failed episodes are red and successful ones green. BC's errors compound: a small
# mistake takes the ball to states the expert never visited, where the policy's actions are
# extrapolations, and the ball ends up stuck against a wall or circling near a corner
# {cite}`ross2011dagger`. This is the weakness DBC addresses: BC models only the conditional
# $p(a \mid s)$ and says nothing about which state-action pairs look like the expert's.

# %% mystnb={"figure": {"caption": "Where BC fails: the successful (green) and failed (red) episodes of the BC policy trained above (10,000 steps, seed 1), out of 100.", "name": "fig-bc-fails"}}
failed = [o for (o, _), ok in zip(bc_eval.trajectories, bc_eval.success) if not ok]
succeeded = [o for (o, _), ok in zip(bc_eval.trajectories, bc_eval.success) if ok]
fig, axes = plt.subplots(1, 2, figsize=(10, 5))
plotting.plot_trajectories(task.maze_map, succeeded, ax=axes[0], color="C2", max_count=30)
axes[0].set_title(f"BC: {len(succeeded)} of {episodes} episodes succeed (30 shown)")
plotting.plot_trajectories(task.maze_map, failed, ax=axes[1], color="C3", max_count=30)
axes[1].set_title(f"BC: {len(failed)} of {episodes} episodes fail")
plt.show()

# %% [markdown]
# The policy above is one seed. The stored run of chapter {doc}`03_dbc` trained BC the same
# way (10,000 steps on 100 demonstrations) with three seeds, 100 evaluation episodes each:

# %% tags=["hide-input"]
maze_stored = chapters.stored("maze")
if maze_stored is not None:
    bc_rows = chapters.maze_table(maze_stored[0]).query("method == 'BC'")
    display(chapters.table(bc_rows))
    chapters.your_run_and_stored({"BC": bc_eval.success_rate}, maze_stored[0],
                                 {"BC": ("BC", "ours data")}, f"seed {seed}, {episodes} episodes")

# %% [markdown]
# With our scripted expert the demonstrations are smooth and consistent, and BC trained
# at the full budget succeeds in about nine episodes out of ten, more than the paper's BC
# (79.35%); chapter {doc}`03_dbc` asks why. The authors' demonstrations are noisier, and BC
# does as well on them.
#
# ## Summary
#
# - MAZE is a goal-conditioned point-mass navigation task; the policy sees position,
#   velocity and goal.
# - A grid planner with a PD controller solves it every time and provides the
#   demonstrations.
# - BC is supervised regression of the expert's action, $L_\text{BC}$ (Eq. 1); it is cheap
#   and strong, but it fails where small errors compound.
#
# ## Exercises
#
# 1. **Fewer demonstrations.** Train BC on 20 demonstrations instead of 100. How does the
#    success rate change?
# 2. **Noisier expert.** Increase the expert's waypoint jitter from 0.2 to 0.4
#    (`experts.MazeExpert(task.maze_map, jitter=0.4)`). Does BC get better or worse, and why?
# 3. **Where does BC fail?** Plot the goal positions of the failed episodes. Are the failures
#    spread evenly over the maze?

# %% [markdown] tags=["solution"]
# :::{dropdown} Solution 1
# Fewer demonstrations cover fewer start-goal pairs and fewer states around each path, so
# the policy extrapolates more often and the success rate drops. The cell below trains BC
# exactly like the one above (10,000 steps, seed 1) on 20 demonstrations of the same expert
# and evaluates it on the same episodes.
# :::

# %% tags=["solution", "hide-cell"]
few_demos = experts.collect("maze", 20, seed=0, progress=False)
few_policy, _ = policy.train_policy(few_demos, steps, lr, lam=0.0, seed=seed, progress=False)
few_eval = evaluation.evaluate(few_policy.act, "maze", episodes, seed=1)
print(f"20 demonstrations: {few_eval.success_rate:.1f}%  "
      f"vs {demos.n_episodes}: {bc_eval.success_rate:.1f}% (the same {episodes} episodes)")

# %% [markdown] tags=["solution"]
# :::{dropdown} Solution 2
# More jitter spreads the demonstrations over more of each corridor, which helps BC recover
# from small errors, but it also makes the expert's action at a given state less
# consistent (the same state gets different actions), which blurs the regression target.
# Which effect wins depends on the amount of data; measure it with
# `experts.collect("maze", budget.demo_episodes, expert=experts.MazeExpert(task.maze_map, jitter=0.4))`.
# :::

# %% [markdown] tags=["solution"]
# :::{dropdown} Solution 3
# The goal of each episode is in columns 4-5 of its observations.
# :::

# %% mystnb={"figure": {"caption": "Goals of the failed episodes of the BC policy trained above (10,000 steps, seed 1; positions in metres).", "name": "fig-bc-fail-goals"}} tags=["solution", "hide-cell"]
fail_goals = np.array([o[0, 4:6] for (o, _), ok in zip(bc_eval.trajectories, bc_eval.success)
                       if not ok]).reshape(-1, 2)
ax = plotting.draw_maze(task.maze_map)
ax.plot(fail_goals[:, 0], fail_goals[:, 1], "rx", label="goal of a failed episode")
ax.legend(loc="upper left", fontsize=8)
plt.show()
