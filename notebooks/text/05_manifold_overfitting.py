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
# # Manifold overfitting
#
# A generative model of the joint $p(s, a)$ is not free of trouble either. When the expert's
# actions lie on a low-dimensional set, say a handful of points, a model of the joint tends to smear its density around that set rather than onto it. This failure is known as manifold overfitting {cite}`loaiza2022manifold`. Section 5.4 of the paper {cite}`chen2024dbc`
# builds a case where this matters: a scripted expert that only ever uses four actions. The
# paper reports that $\pi_\text{BC}$ follows the expert's trajectories closely, while $\pi_\text{DM}$, trained on the diffusion-model loss alone, deviates. The reason it gives: the diffusion model's action samples do not concentrate on the four points (Fig. 4b-c). This
# chapter rebuilds the experiment and measures it.
#
# **What you will learn**
#
# - how the spiral script works and what its demonstrations look like;
# - how to read a diffusion model's joint samples in action space, and how to measure
#   how far they spread off the expert's action points;
# - how $\pi_\text{BC}$, $\pi_\text{DM}$ and DBC track the expert's trajectories, and which
#   of the paper's claims we reproduce at the full budget.
#
# **Run time**: about 3 minutes on one core (2.6 minutes measured on one core of our 2-core machine, beside one other chapter). Nearly all of it is training: one diffusion model and three policies in the visible cells, a second diffusion model and a fourth policy in the exercises' solutions. The 5-seed results tables are read from `results/`.
# Symbols are listed on the {ref}`notation` page. Terms such as *seed*, *protocol* and *the rule* are explained in the {ref}`glossary`.

# %% tags=["hide-input"]
# %matplotlib inline
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from IPython.display import Markdown, display

from dbc_book import chapters, plotting
from dbc_lite import envs, experts
from dbc_lite.core import policy
from dbc_lite.core.guide import fit_guide
from dbc_lite.task_settings import MAZE
from dbc_book.experiments import maze, spiral
from dbc_book.budget import STORED_BUDGET, get_budget

budget = get_budget()  # the default settings: 10,000 steps (a quick check sets a few hundred)

# %% [markdown]
# ## The spiral script
#
# The script pushes the point mass of PointMaze with four forces in turn, each held for 40
# consecutive steps, and repeats the cycle:
#
# | steps | action $a = (a_x, a_y)$ |
# |---|---|
# | 0-39 | (0.5, 0) |
# | 40-79 | (0, 0.5) |
# | 80-119 | (−0.7, 0) |
# | 120-159 | (0, −0.7) |
#
# Because the actions are forces, the velocity turns around a drifting square and the ball
# curls into overlapping loops. The mean force over a cycle, (−0.05, −0.05), makes the loops
# drift, so the script runs in a 9 × 9 free area (`envs.SPIRAL_MAZE`) where it never touches
# a wall. Each demonstration starts at rest at one of 16 positions drawn uniformly from a
# 1.5 × 1.5 box and lasts two cycles (320 steps). The policy sees the state $s = [x, y, v_x, v_y]$. There is no goal, and the script's step counter is not part of the state. So a policy must tell the phase of the cycle from the position and the velocity.

# %% mystnb={"figure": {"caption": "The spiral script's 16 demonstrations in the 9 \u00d7 9 arena (dots: starts; positions in length units).", "name": "fig-spiral-demos"}}
demos = spiral.spiral_demonstrations()
print(f"{demos.n_episodes} demonstrations of {spiral.SPIRAL_STEPS} steps, "
      f"{len(demos)} state-action pairs")
print("distinct expert actions:", np.unique(demos.actions, axis=0).tolist())
ax = plotting.plot_trajectories(envs.SPIRAL_MAZE, [o for o, _ in demos.episodes()],
                                goals=False, alpha=0.5)
ax.set_title("the spiral script from 16 start states")
plt.show()

# %% [markdown]
# The 16 demonstrations (each starts at a dot) inside the 9 × 9 arena: a straight push to
# the right, then loops that curl up and to the left.
#
# ## Three policies
#
# As in chapter {doc}`04_generalization`, one diffusion model of the joint $(s, a)$ is fit and frozen. Three policies are trained from the same seed: $\pi_\text{BC}$
# ($L_\text{BC}$ only), $\pi_\text{DM}$ ($L_\text{DM}$ only, Eq. 5; "DM only" in the tables)
# and DBC ($L_\text{BC} + 5\,L_\text{DM}$, Eq. 6). The networks are MAZE's: the DDPM's
# ε-network 128 × 4 and the policies 256 × 3 (`spiral.SpiralConfig`). The stored runs further down train each for 10,000 steps. So that this chapter runs in a few minutes on one core, the cells below train the DDPM for half of that (5,000 steps at lr 10⁻³). They train each policy for 5,000 steps at twice the rate (2·10⁻³, decaying to 0): at lr 10⁻³, 5,000 steps leave
# $\pi_\text{BC}$ far from the expert's trajectories. The page shows what this run draws. First the diffusion model (its progress bar shows its
# loss $L_\text{diff}$):

# %%
config = spiral.SpiralConfig.from_budget(budget)  # the networks: DDPM 128 × 4, policy 256 × 3
dm_steps = budget.dm_steps // 2  # 5,000 DDPM steps (the stored runs: 10,000)
steps, lr, seed = budget.policy_steps // 2, 2 * budget.policy_lr, 1  # 5,000 per policy, lr 2e-3

# the diffusion model of the expert's pairs (s, a): fit once, then frozen
guide = fit_guide(demos, dm_steps, budget.dm_lr, seed=seed, width=config.dm.width,
                  depth=config.dm.depth, progress=True)

# %% [markdown]
# Then the three policies, from the same seed, so that they start from the same weights and see the same minibatches. Each bar shows the losses its policy is trained on ($\pi_\text{DM}$'s
# $L_\text{DM}$ alone, `bc=False`):

# %%
nets = dict(width=config.policy.width, depth=config.policy.depth, seed=seed)
bc_policy, _ = policy.train_policy(demos, steps, lr, lam=0.0, **nets)  # π_BC: L_BC
dm_policy, _ = policy.train_policy(demos, steps, lr, guide=guide, lam=1.0, bc=False,
                                   **nets)  # π_DM: L_DM alone (Eq. 5)
dbc_policy, _ = policy.train_policy(demos, steps, lr, guide=guide, lam=MAZE.lam,
                                    **nets)  # DBC: L_BC + 5 L_DM (Eq. 6)
policies = {"BC": bc_policy, "DM only": dm_policy, "DBC": dbc_policy}

# %% [markdown]
# ## What the diffusion model knows about the actions (Fig. 4b)
#
# `DDPM.sample` draws joint samples $(s, a)$ in the normalized space; we keep the action
# part and undo its normalization. If the model had captured the expert's action
# distribution exactly, every sample would sit on one of the four points. We count the share
# of samples within 0.1 of a point and the mean distance to the nearest point, and do the
# same for each policy's actions in the expert's states.

# %% mystnb={"figure": {"caption": "Left: action samples of the diffusion model fit above against the expert's four actions (stars). Right: the actions of the policies trained above in the expert's states. All 5,000 steps, seed 1.", "name": "fig-spiral-actions"}}
samples = spiral.dm_action_samples(guide, demos, spiral.SPIRAL_DM_SAMPLES, seed)
rows = {"diffusion model samples": spiral.action_manifold_stats(samples)}
for name, p in policies.items():
    rows[f"{name}: actions on expert states"] = spiral.action_manifold_stats(p.act(demos.obs))
display(chapters.table(pd.DataFrame(rows).T.round(3).rename(columns=maze.METRIC_NAMES)))

fig, axes = plt.subplots(1, 2, figsize=(10, 4.8))
plotting.plot_action_samples(samples, experts.SPIRAL_ACTIONS, ax=axes[0],
                             title="actions sampled from the diffusion model of (s, a)")
plotting.plot_action_samples(policies["DM only"].act(demos.obs), experts.SPIRAL_ACTIONS,
                             label="π_DM", others={"π_BC": policies["BC"].act(demos.obs)},
                             ax=axes[1], title="policies' actions in the expert's states")
plt.show()

# %% [markdown]
# Left: the action part of the diffusion model's joint samples (blue) against the expert's
# four actions (stars; circles of radius 0.1). Right: the actions of $\pi_\text{DM}$ and
# $\pi_\text{BC}$ in the demonstrations' states. Where a policy's actions leave the points,
# they mostly run along the straight lines between consecutive points: the states in which
# the expert switches from one phase of the script to the next. This DDPM, fit for half the
# steps of the stored runs, blurs the four points much more than theirs. 42% of its samples lie within 0.1 of a point and most of the rest in a wide halo around them. The stored 10,000-step models reach 87% (the table below the trajectories).
#
# ## Following the expert's trajectories (Fig. 4c)
#
# Each policy is now rolled out from the 16 training start states for the same 320 steps as
# the script.

# %% mystnb={"figure": {"caption": "The expert's trajectories (black) and those of the policies trained above (5,000 steps each, seed 1) from the same four starts (dashed).", "name": "fig-spiral-rollouts"}}
starts = spiral.spiral_starts("training")  # the 16 demonstrations' start states
expert_states = envs.rollout_from_starts(experts.spiral_expert_act, starts,
                                         spiral.SPIRAL_STEPS)[0]
policy_states = {name: spiral.spiral_rollouts(p, starts) for name, p in policies.items()}
fig = plotting.plot_spiral_trajectories(expert_states, policy_states)  # the first four starts
plt.show()
for name, states in policy_states.items():
    print(f"{name:<8} mean distance to the expert's trajectory (16 starts): "
          f"{spiral.trajectory_distance(states, expert_states):.3f}")

# %% [markdown]
# The expert's trajectories (black) and each policy's from the same start states (dashed,
# one colour per start; dots mark the starts; positions in the arena's units), for the first four of the 16 starts. The distances printed are over all 16. $\pi_\text{BC}$ follows the expert's loops
# closely (0.44), while $\pi_\text{DM}$'s trajectories swing out into wide loops of their own
# (2.14), as in the paper's Fig. 4c. DBC lies in between (0.95). The table below sets these
# numbers beside the stored runs.

# %% tags=["hide-input"]
stored = chapters.stored("spiral", quiet=True)
if stored is not None:  # this run beside the stored runs of the same cells, 10,000 steps
    book_df = stored[0]

    def over_seeds(method, variant, metric):
        v = book_df[(book_df.method == method) & (book_df.variant == variant)
                    & (book_df.metric == metric)].value
        return f"{v.mean():.3f} ± {v.std():.3f}", f"{v.min():.3f} to {v.max():.3f}"

    rows = {"diffusion model: share of samples within 0.1 of a point":
            (spiral.action_manifold_stats(samples)["fraction_near_points"],
             *over_seeds("diffusion model", "action samples", "fraction_near_points"))}
    for name, states in policy_states.items():
        rows[f"{name}: distance to the expert's trajectory (training starts)"] = (
            spiral.trajectory_distance(states, expert_states),
            *over_seeds(name, "training starts", "trajectory_distance"))
    n_seeds, stored_steps = book_df.seed.nunique(), get_budget(STORED_BUDGET).policy_steps
    display(chapters.table(pd.DataFrame.from_dict(rows, orient="index", columns=[
        f"your run (seed {seed}, {steps:,} steps)",
        f"stored: mean ± std ({n_seeds} seeds, {stored_steps:,} steps)",
        "stored: lowest to highest seed"]).round(3)))

# %% [markdown]
# This run is one seed, with half the steps of the stored runs (and the policies at twice
# their learning rate). $\pi_\text{BC}$'s distance is that of the stored seeds. $\pi_\text{DM}$ deviates further than on any stored seed, and DBC stays closer than on any stored seed. The diffusion model's samples are far less concentrated on the four points. The ordering
# the paper shows, $\pi_\text{BC}$ close and $\pi_\text{DM}$ far, is the same here and in the stored runs. Where DBC lands depends on the run.

# %% [markdown]
# ## The full-budget results beside the paper
#
# For each seed, the table gives three things. First, the share of 2000 diffusion-model samples near an action point. Second, each policy's actions in the expert's states: the share near a point, the mean distance to the nearest point, and the **action error**. The action error is the mean distance to the expert's action in that state, in the units of the force. Third, the mean distance between each policy's trajectory and the
# expert's at the same step (in the arena's length units), from the 16 training start
# states and from 16 new ones drawn from the same box.
#
# The paper shows Fig. 4b-c without numbers. Below, its claims stand next to what we
# measured at the full budget (5 seeds, 10,000 steps for the DDPM and for each policy), read from `results/spiral-book.csv`.

# %% tags=["hide-input"]
stored = chapters.stored("spiral")
if stored is not None:
    book_df, book_provenance = stored
    display(Markdown("**The paper's Fig. 4 claims**, our stored runs beside them:"))
    display(chapters.table(spiral.spiral_claims(book_df)))
    display(Markdown("**What the rule decides**, from the paired differences over seeds:"))
    chapters.show_verdict(spiral.spiral_verdicts(book_df))
    display(Markdown("**The three measures**, per policy (rows) and set of starts (columns):"))
    for metric in ("trajectory_distance", "mean_nearest_point_distance", "action_error"):
        display(chapters.table(maze.seed_mean_table(book_df, metric, digits=3)))

# %% mystnb={"figure": {"caption": "Distance to the expert's trajectory (length units) per policy, stored runs (10,000 steps each), 5 seeds.", "name": "fig-spiral-distance"}} tags=["hide-input"]
if stored is not None:
    ax = plotting.plot_grouped_bars(book_df, "trajectory_distance",
                                    ["training starts", "new starts"],
                                    ["BC", "DM only", "DBC"],
                                    ylabel="distance to the expert's\ntrajectory (length units)")
    ax.set_title(f"stored runs, {book_df.seed.nunique()} seeds")
    plt.show()

# %% [markdown]
# The first table sets each claim beside our measurement (mean ± std over the 5 seeds). The second decides the one claim that is an ordering, $\pi_\text{DM}$ further from the
# expert's trajectories than $\pi_\text{BC}$, by the book's one rule (the page
# {doc}`../book/claims`: the paired difference over seeds, its 95% paired t interval,
# *reproduced* above 0, *contradicted* below 0, *inconclusive* otherwise). The others give the trajectory distance from training and new starts, the mean distance of
# actions to the nearest expert action point, and the action error in the expert's states.
#
# **What we reproduce and what we do not.**
#
# - *$\pi_\text{BC}$ follows the expert's trajectories closely, while $\pi_\text{DM}$
#   deviates from them*: **reproduced** by the rule from the training start states. On every seed $\pi_\text{DM}$'s trajectories are further from the expert's than $\pi_\text{BC}$'s. They are about three times further on average (1.46 against 0.45, +1.01
#   [+0.53, +1.49]), with a large spread over seeds. From new start states in the same box,
#   where $\pi_\text{BC}$ drifts further from the expert too (0.96), the gap is half as large and also **reproduced** (+0.48 [+0.05, +0.91]). Still, on one of the 5 seeds
#   $\pi_\text{DM}$ is the closer of the two.
# - *The diffusion model's action samples do not concentrate on the four points*: not an
#   ordering, so the rule does not decide it (the page {doc}`../book/claims` lists it as not testable here). What we measure does not bear it out in that strong form. At the full budget most samples land within 0.1 of one of the four points, and nearly all of the rest form a halo close around them. The tables above give the fraction near the points and the mean nearest-point distance; Exercise 2 measures the halo. The model does blur the
#   four-point set, the manifold overfitting the paper describes, but only a little.
# - *Why $\pi_\text{DM}$ deviates* comes out differently from the paper's explanation. $\pi_\text{DM}$'s own actions in the expert's states are almost all near one of the
#   four points, yet its action error is many times $\pi_\text{BC}$'s. It picks an action
#   point, but in some states not the one the expert uses there. The joint model is blurry
#   about *which* action goes with *which* state rather than about the set of actions.
# - DBC with λ = 5 (not in the paper's figure) deviates about as much as $\pi_\text{DM}$ on
#   this task, although its actions stay closer to the expert's than $\pi_\text{DM}$'s. At λ = 5 the pull of $L_\text{DM}$ is enough to spoil the tracking (Exercise 3 tries a
#   smaller λ).
#
# ## Summary
#
# - The spiral script uses four actions, each for 40 steps; its demonstrations put all
#   expert actions on four points of the action plane.
# - A diffusion model of the joint $(s, a)$ puts most of its action samples near those
#   points and blurs the rest around them. $\pi_\text{DM}$, trained only through that model, deviates from the expert's trajectories, while $\pi_\text{BC}$ follows them
#   from the training starts.
# - In this task the weakness of the joint model is which action goes with which state. Adding $L_\text{DM}$ to $L_\text{BC}$ with λ = 5 hurts rather than helps.
#
# ## Exercises
#
# 1. **A smoother script.** Replace the spiral's piecewise-constant actions by a script that
#    moves linearly from each action point to the next over each 40-step phase. The expert's
#    actions then lie on the closed polygon through the four points, a one-dimensional set
#    instead of four points. Does the diffusion model's sample cloud stay closer to it?
# 2. **How near is near?** The 0.1 radius is a choice. Recompute the share of
#    diffusion-model samples near an action point for radii 0.05, 0.2 and 0.3.
# 3. **A smaller λ.** Train DBC with λ = 0.5 instead of 5 and compare its mean distance to
#    the expert's trajectories with $\pi_\text{BC}$'s and with DBC's at λ = 5.

# %% [markdown] tags=["solution"]
# :::{dropdown} Solution 1
# `experts.collect_spiral` takes any script `(states, t) -> actions`. The cell below writes
# the interpolating script, fits a diffusion model on its demonstrations and measures the distance of the samples to the nearest expert action. Here that is any of the script's actions, which trace the polygon densely. A one-dimensional set is easier for the model to cover than
# four isolated points, so expect the samples to stay closer to it. Compare with the
# spiral's mean nearest-point distance above. (The smooth script's loops drift further and
# may graze the arena's wall; that changes the states, not the question.)
# :::

# %% mystnb={"figure": {"caption": "Exercise 1: samples of a diffusion model of the smooth script (5,000 steps, seed 1) against the four action points.", "name": "fig-smooth-samples"}} tags=["solution", "hide-cell"]
chapters.show_source(spiral.smooth_script)
smooth = experts.collect_spiral(spiral.spiral_starts("training"), spiral.SPIRAL_STEPS,
                                script=spiral.smooth_script)
# a diffusion model of the smooth script's pairs, fit as the spiral's was above
smooth_guide = fit_guide(smooth, dm_steps, budget.dm_lr, seed=seed, width=config.dm.width,
                         depth=config.dm.depth)
smooth_samples = spiral.dm_action_samples(smooth_guide, smooth, 1000, seed)
on_polygon = spiral.action_manifold_stats(smooth_samples, points=np.unique(smooth.actions, axis=0))
print("smooth script:", {k: round(v, 3) for k, v in on_polygon.items()})
print("spiral script:", {k: round(v, 3) for k, v in spiral.action_manifold_stats(samples).items()})
plotting.plot_action_samples(smooth_samples, experts.SPIRAL_ACTIONS,
                             title="diffusion-model samples, smooth script")
plt.show()

# %% [markdown] tags=["solution"]
# :::{dropdown} Solution 2
# The share grows with the radius. How fast it grows says how the samples that miss the 0.1 circles are spread. If nearly all of them are caught by 0.2 or 0.3, the model blurs the points into a halo. If many stay outside, it also puts mass far from every
# expert action.
# :::

# %% tags=["solution", "hide-cell"]
for near in (0.05, 0.1, 0.2, 0.3):
    stats = spiral.action_manifold_stats(samples, near=near)
    print(f"radius {near:4.2f}: {stats['fraction_near_points']:.3f} of the samples")

# %% [markdown] tags=["solution"]
# :::{dropdown} Solution 3
# With a smaller λ, $L_\text{BC}$ dominates and DBC's trajectories move toward
# $\pi_\text{BC}$'s; the cell below trains it on the same seed, guide and steps. In the run
# shown, λ = 0.5 ends at 0.40, as close as $\pi_\text{BC}$ (0.44), against 0.95 at λ = 5.
# :::

# %% tags=["solution", "hide-cell"]
# DBC with λ = 0.5: the same seed, guide and steps as the policies above
dbc_small, _ = policy.train_policy(demos, steps, lr, guide=guide, lam=0.5, progress=False,
                                   **nets)
small_states = spiral.spiral_rollouts(dbc_small, starts)
for name, states in {**policy_states, "DBC, λ = 0.5": small_states}.items():
    print(f"{name:<13} mean distance to the expert's trajectory: "
          f"{spiral.trajectory_distance(states, expert_states):.3f}")

# %% [markdown]
# :::{admonition} The code runs
# :class: dropdown
# The hidden cell below reruns this chapter's experiment at the budget this page was
# executed with and checks that it still makes the numbers stored for that budget. In the
# built book that is a quick check of a few hundred steps: it proves that the code runs, and
# its numbers are not results.
# :::

# %% tags=["hide-cell", "code-runs"]
df, provenance, source = chapters.live("spiral", budget)
print(f"spiral, {budget.reader_name}, {source}: {len(df)} rows, "
      f"{provenance['wall_seconds']:.0f} s")
