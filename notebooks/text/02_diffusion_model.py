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
# # A diffusion model of expert state-action pairs
#
# DBC needs a model of the *joint* distribution of expert states and actions, $p(s, a)$,
# that can tell how expert-like any pair is. It uses a denoising diffusion probabilistic
# model (DDPM) {cite}`ho2020ddpm` of $x = [s, a]$, trained once on the demonstrations and
# then frozen. This chapter trains that model on the MAZE demonstrations and looks at what
# it has learned.
#
# **What you will learn**
#
# - the DDPM's forward noising, its noise schedule and its training loss
#   $L_\text{diff}$ (Eq. 2 of {cite}`chen2024dbc`);
# - why $L_\text{diff}(s, a)$ measures how expert-like a pair is: it is low near the
#   expert's action and high away from it;
# - how samples of the model compare with the data.
#
# **Run time**: about a minute on one core (1.0 minutes measured on one core of our 2-core machine, beside one other chapter), most of
# it fitting the DDPM.
# Symbols: {ref}`notation`. Terms such as *seed*, *protocol* and *the rule* are explained in the {ref}`glossary`.

# %% tags=["hide-input"]
# %matplotlib inline
import matplotlib.pyplot as plt
import numpy as np
import torch

from dbc_book import plotting
from dbc_lite import envs, experts
from dbc_lite.core import demonstrations, diffusion
from dbc_lite.core.guide import DiffusionGuide
from dbc_lite.guides.landscape import score_action_grid
from dbc_lite.task_settings import MAZE
from dbc_book.budget import get_budget

budget = get_budget()  # the default settings: 10,000 steps (a quick check sets a few hundred)

# %% [markdown]
# ## The model
#
# A DDPM destroys a data point $x_0$ by adding Gaussian noise in $T = 1000$ small steps,
# with variances $\beta_1, \dots, \beta_T$. Any step can be reached in one go:
#
# $$x_n = \sqrt{\bar\alpha_n}\, x_0 + \sqrt{1 - \bar\alpha_n}\, \epsilon, \qquad
# \epsilon \sim \mathcal N(0, I), \quad \bar\alpha_n = \textstyle\prod_{i \le n} (1 - \beta_i).$$
#
# A network $\hat\epsilon_\phi(x_n, n)$ learns to recover the noise, with the loss
#
# $$L_\text{diff}(s, a, \phi) = \big\lVert \hat\epsilon_\phi(x_n, n) - \epsilon \big\rVert^2,
# \qquad x_0 = [s, a]. \qquad \text{(Eq. 2)}$$
#
# Following the authors, the $\beta_n$ follow a sigmoid between $10^{-4}$ and $0.02$, and
# each batch draws half of its steps $n$ at random and uses $T - 1 - n$ for the other half
# (antithetic sampling, which lowers the variance of the batch loss). The network is an MLP
# of 4 hidden layers of 128 ReLU units with a learned embedding of $n$ added at every hidden
# layer; the authors' `MLPDiffusion(depth=4)` (`dbc/ddpm.py`) adds it after the first 3
# only. Chapter {doc}`08_benchmark` trains DBC with both (`dm_depth`).

# %% mystnb={"figure": {"caption": "The sigmoid noise schedule: $\\beta_n$ (left) and the signal and noise scales (right) over the 1000 steps.", "name": "fig-schedule"}}
betas = diffusion.sigmoid_beta_schedule(1000)
alpha_bars = torch.cumprod(1 - betas, 0)
fig, axes = plt.subplots(1, 2, figsize=(9, 3))
axes[0].plot(betas)
axes[0].set_xlabel("step $n$")
axes[0].set_ylabel(r"$\beta_n$")
axes[1].plot(alpha_bars.sqrt(), label=r"$\sqrt{\bar\alpha_n}$ (signal)")
axes[1].plot((1 - alpha_bars).sqrt(), label=r"$\sqrt{1-\bar\alpha_n}$ (noise)")
axes[1].set_xlabel("step $n$")
axes[1].legend()
plt.tight_layout()
plt.show()

# %% [markdown]
# The sigmoid schedule keeps $\beta_n$ small for the first few hundred steps, so the signal
# fades slowly at first; by $n = T$ almost nothing of $x_0$ is left.
#
# ## Training on the MAZE demonstrations
#
# States and actions are normalized with the expert data's statistics; the DDPM models the
# 8-dimensional vector $[x, y, v_x, v_y, g_x, g_y, a_x, a_y]$. The
# cell below fits it for 10,000 steps (about a minute on one core); its progress bar shows
# the loss as it falls.

# %%
demos = experts.collect("maze", 100, seed=0)  # chapter 1's 100 demonstrations
states, actions, obs_norm, act_norm = demonstrations.normalized_pairs(demos)
guide = DiffusionGuide(obs_dim=6, action_dim=2, width=MAZE.dm.width, depth=MAZE.dm.depth)
losses = guide.fit(states, actions, steps=budget.dm_steps, lr=budget.dm_lr,
                   batch_size=budget.batch_size, seed=1, progress=True)  # 10,000 steps at lr 1e-3

# %% mystnb={"figure": {"caption": "The DDPM's training loss $L_\\text{diff}$ in the run above (10,000 steps, seed 1; moving mean over 200 steps).", "name": "fig-ddpm-loss"}}
fig, ax = plt.subplots(figsize=(6, 3))
window = max(1, len(losses) // 50)
ax.plot(np.convolve(losses, np.ones(window) / window, mode="valid"))
ax.set_xlabel("gradient step")
ax.set_ylabel(r"$L_{diff}$ (moving mean)")
ax.set_title("the DDPM's training loss on the MAZE demonstrations")
plt.show()

# %% [markdown]
# ## $L_\text{diff}$ as a measure of expert-likeness
#
# A trained model predicts the noise well for pairs like the ones it was trained on and
# badly for others. So for a fixed state $s$, $L_\text{diff}(s, a)$ as a function of the
# action should be low near the expert's action and high elsewhere. Below, we average it
# over many draws of $(n, \epsilon)$, the same draws at every grid point, for a few states
# taken from the demonstrations; the red star is the expert's action in that state.

# %% mystnb={"figure": {"caption": "$L_\\text{diff}(s, a)$ over the action box for three expert states (red star: the expert's action); the DDPM fit above (10,000 steps, seed 1).", "name": "fig-landscape"}}
picks = np.linspace(5, len(demos) - 6, 3).astype(int)
# one panel a row: side by side they are too small to read
fig, axes = plt.subplots(3, 1, figsize=(5.5, 14))
for ax, i in zip(axes, picks):
    gx, gy, values = score_action_grid(guide, obs_norm, act_norm, demos.obs[i],
                                       resolution=31, n_draws=64)
    plotting.plot_loss_landscape(gx, gy, values, expert_action=demos.actions[i], ax=ax,
                                 title=f"state {i}: pos ({demos.obs[i, 0]:.1f}, "
                                       f"{demos.obs[i, 1]:.1f})")
    a = demos.actions[i]  # the grid point nearest the expert's action, against the box
    at_expert = values.flat[np.argmin(np.hypot(gx - a[0], gy - a[1]))]
    print(f"state {i}: L_diff from {values.min():.3f} to {values.max():.3f} over the box, "
          f"{at_expert:.3f} at the expert's action (below {np.mean(values > at_expert):.0%} "
          "of the box)")
plt.tight_layout()
plt.show()

# %% [markdown]
# The landscape is no deep bowl. Across the whole box $L_\text{diff}$ changes by a fifth to
# a third (the lines above give each state's range), and it slopes down toward the expert's
# action, which lies on the edge of the box, where the expert's controller saturates. A
# gentle slope is all DBC needs: moving the policy's action downhill on this landscape makes
# the pair more expert-like.
#
# A number instead of a picture: the mean $L_\text{diff}$ of expert pairs against the same
# states with actions shuffled between them (each pair scored with the same noise draws).

# %%
g = torch.Generator().manual_seed(0)
shuffled = actions[torch.randperm(len(actions), generator=g)]
expert_score = guide.score(states, actions, n_draws=8, generator=torch.Generator().manual_seed(1))
shuffled_score = guide.score(states, shuffled, n_draws=8, generator=torch.Generator().manual_seed(1))
print(f"mean L_diff, expert pairs:   {expert_score.mean():.4f}")
print(f"mean L_diff, shuffled pairs: {shuffled_score.mean():.4f}")
print(f"fraction of states where the expert pair scores lower: "
      f"{(expert_score < shuffled_score).float().mean():.1%}")
# one score averages 8 draws of (n, ε); with 64 draws it is less noisy
sharper = [guide.score(states, a, n_draws=64, generator=torch.Generator().manual_seed(1))
           for a in (actions, shuffled)]
print(f"the same with 64 draws per pair: {(sharper[0] < sharper[1]).float().mean():.1%}")

# %% [markdown]
# Expert pairs score lower on average, but a single pair's score is noisy: the expert's
# pair wins in about two states of three with 8 draws per score, and more often with 64.
# DBC's $L_\text{DM}$ is a mean over a minibatch of 128 pairs, which averages much of this
# noise away.
#
# ## Samples against data
#
# Ancestral sampling runs the chain backwards from pure noise,
# $x_{n-1} = \frac{1}{\sqrt{1-\beta_n}}\big(x_n - \frac{\beta_n}{\sqrt{1-\bar\alpha_n}}
# \hat\epsilon_\phi(x_n, n)\big) + \sqrt{\beta_n}\, z$. DBC never samples (it only evaluates
# $L_\text{diff}$), but samples show what the model believes expert data looks like.

# %% mystnb={"figure": {"caption": "Samples of the DDPM fit above (10,000 steps, seed 1) against the data: positions in the maze (left, metres) and actions in the $[-1, 1]^2$ box (right).", "name": "fig-ddpm-samples"}}
samples = guide.ddpm.sample(1000, generator=torch.Generator().manual_seed(0))
sample_obs = obs_norm.denormalize(samples[:, :6]).numpy()
sample_act = act_norm.denormalize(samples[:, 6:]).numpy()
idx = np.random.default_rng(0).choice(len(demos), 1000, replace=False)

fig, axes = plt.subplots(1, 2, figsize=(10, 4.5))
plotting.draw_maze(envs.get_task("maze").maze_map, ax=axes[0])
axes[0].scatter(*demos.obs[idx, :2].T, s=3, alpha=0.5, label="data")
axes[0].scatter(*sample_obs[:, :2].T, s=3, alpha=0.5, label="DDPM samples")
axes[0].set_title("positions")
axes[0].legend(loc="upper left", fontsize=8)
axes[1].scatter(*demos.actions[idx].T, s=3, alpha=0.5, label="data")
axes[1].scatter(*sample_act.T, s=3, alpha=0.5, label="DDPM samples")
axes[1].set_xlabel("action x")
axes[1].set_ylabel("action y")
axes[1].set_aspect("equal")
axes[1].set_title("actions")
axes[1].legend(fontsize=8)
plt.tight_layout()
plt.show()
inside = np.all(np.abs(sample_act) <= 1.0, axis=1).mean()
on_edge = lambda acts: np.mean(np.abs(acts).max(axis=1) > 0.95)  # within 0.05 of an edge
print(f"sampled actions inside the [-1, 1]^2 box: {inside:.0%}; within 0.05 of its edge: "
      f"{on_edge(sample_act):.0%} of the samples, {on_edge(demos.actions):.0%} of the "
      "expert's actions")

# %% [markdown]
# The samples have the data's rough shape, not its sharp edges. The sampled positions lie
# mostly in the corridors, some inside walls. The expert's actions lie mostly on the edges of
# the $[-1, 1]^2$ box, where its clipped controller saturates; the sampled actions fill the
# box and spill over its edges (the line under the figure counts both). Ten thousand steps
# teach the model roughly where expert pairs lie; the authors train theirs over a hundred
# times longer (chapter {doc}`03_dbc`). DBC never samples: it needs the loss landscape above,
# which already slopes toward the expert's actions.
#
# ## Summary
#
# - The DDPM models the joint $p(s, a)$ of normalized expert states and actions; training
#   minimizes the noise-prediction error $L_\text{diff}$ (Eq. 2).
# - For a trained and frozen model, $L_\text{diff}(s, a)$ is small for expert-like pairs and
#   large for others: a differentiable score of how expert-like an action is in a state.
# - After 10,000 steps the model's samples have the data's rough shape, not its sharp
#   edges; DBC only ever evaluates the loss.
#
# ## Exercises
#
# 1. **Which steps carry the signal?** Compute the mean $L_\text{diff}$ of expert and of
#    shuffled pairs at fixed steps $n \in \{10, 100, 500, 900\}$. At which steps does the
#    model tell them apart best?
# 2. **Schedule.** Replace the sigmoid schedule by a linear one from $10^{-4}$ to 0.02 and
#    compare $\bar\alpha_n$. Which one destroys the signal sooner?
# 3. **Model size.** Train a DDPM with width 32 instead of 128. Does it still separate
#    expert from shuffled pairs?

# %% [markdown] tags=["solution"]
# :::{dropdown} Solution 1
# Pass the steps explicitly to `diffusion_loss`. At small $n$ the input is almost clean and
# the network sees whether the action fits the state; at large $n$ the input is almost pure
# noise and both kinds of pairs give the same loss.
# :::

# %% tags=["solution", "hide-cell"]
x_expert = torch.cat([states, actions], 1)
x_shuffled = torch.cat([states, shuffled], 1)
g = torch.Generator().manual_seed(0)
eps = torch.randn(x_expert.shape, generator=g)
for n in (10, 100, 500, 900):
    steps = torch.full((len(x_expert),), n)
    with torch.no_grad():
        le = guide.ddpm.diffusion_loss(x_expert, steps, eps).item()
        ls = guide.ddpm.diffusion_loss(x_shuffled, steps, eps).item()
    print(f"n={n:4d}: expert {le:.4f}  shuffled {ls:.4f}  gap {ls - le:+.4f}")

# %% [markdown] tags=["solution"]
# :::{dropdown} Solution 2
# A linear schedule's $\bar\alpha_n$ falls faster in the first half, so the signal is
# destroyed sooner; the sigmoid schedule spends more steps at low noise.
# :::

# %% mystnb={"figure": {"caption": "Exercise 2: $\\bar\\alpha_n$ of the sigmoid and the linear schedule.", "name": "fig-schedules-compared"}} tags=["solution", "hide-cell"]
linear = torch.linspace(1e-4, 0.02, 1000)
plt.figure(figsize=(5, 3))
plt.plot(torch.cumprod(1 - betas, 0), label="sigmoid")
plt.plot(torch.cumprod(1 - linear, 0), label="linear")
plt.xlabel("step $n$")
plt.ylabel(r"$\bar\alpha_n$")
plt.legend()
plt.show()

# %% [markdown] tags=["solution"]
# :::{dropdown} Solution 3
# Use `DiffusionGuide(6, 2, width=32)` and repeat the expert-versus-shuffled
# comparison. A smaller network separates the pairs less sharply, but on this
# 8-dimensional problem it still learns much of the structure.
# :::
