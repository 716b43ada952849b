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
# # Generalization
#
# Behavioral cloning models the conditional $p(a \mid s)$; a diffusion model of the joint
# $p(s, a)$ also describes *which states* go with which actions. Section 5.4 of the paper
# {cite}`chen2024dbc` argues that the joint model helps a policy generalize. In an open maze from D4RL {cite}`fu2020d4rl`, an expert drives to goals in two regions. The policies are then asked to reach goals in three regions that no demonstration went to. The paper reports
# that $\pi_\text{BC}$ fails on those unseen goals while $\pi_\text{DM}$, trained with
# $L_\text{DM}$ alone, extrapolates to some extent (Fig. 4a). This chapter rebuilds that
# experiment and measures it.
#
# **What you will learn**
#
# - how the open-maze experiment is set up, and how the paper's D4RL coordinates map to
#   PointMaze's;
# - how to train a policy on the diffusion-model loss alone ($\pi_\text{DM}$, Eq. 5) and
#   compare it with $\pi_\text{BC}$ and DBC on goals outside the demonstrations, training
#   all three in one loop;
# - what we measured at the full budget, and which of the paper's claims it reproduces.
#
# **Run time**: about 2 minutes on one core (2.0 minutes measured on one core of our 2-core machine, beside one other chapter). Most of it trains the diffusion model and the three policies. The results tables are read
# from `results/`.
# Symbols are listed on the {ref}`notation` page. Terms such as *seed*, *protocol* and *the rule* are explained in the {ref}`glossary`.

# %% tags=["hide-input"]
# %matplotlib inline
import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from IPython.display import display

from dbc_book import chapters, plotting
from dbc_lite import envs, experts, stacked_training
from dbc_lite.core import policy
from dbc_lite.core.guide import fit_guide
from dbc_lite.task_settings import MAZE
from dbc_book.experiments import generalization, maze
from dbc_book.budget import get_budget

budget = get_budget()  # the default settings (a quick check, DBC_LITE_BUDGET=smoke, sets fewer)

# %% [markdown]
# ## The open maze and its goal regions
#
# The paper names cells in D4RL's frame, where the centre of cell $(i, j)$ sits at
# $(x, y) = (i, j)$: $x$ is the **row** and $y$ the **column**. Our map `envs.OPEN_MAZE`
# (7 × 7: walls around a 5 × 5 free area) is indexed the same way, so the paper's cell
# $(i, j)$ is `OPEN_MAZE[i][j]`. PointMaze puts the origin at the centre of the map, with $x$ along the columns and $y$ pointing up. So the centre of cell $(i, j)$ is at
# $(x, y) = (j - 3,\; 3 - i)$ (`envs.maze_cell_to_xy`). The start is around cell (5, 3), the
# bottom middle; all goal regions are in row 1, the top row.

# %%
roles = ([("start", envs.OPEN_MAZE_START_CELL)]
         + [("training goal", c) for c in envs.OPEN_MAZE_TRAIN_GOAL_CELLS]
         + [("unseen goal", c) for c in envs.OPEN_MAZE_UNSEEN_GOAL_CELLS])
for role, cell in roles:
    x, y = envs.maze_cell_to_xy(envs.OPEN_MAZE, *cell)
    print(f"{role:<14} paper (row, column) = {cell}  ->  PointMaze (x, y) = ({x:+.0f}, {y:+.0f})")

# %% [markdown]
# ## The expert
#
# The paper's expert was a PPO policy {cite}`schulman2017ppo`. Ours is the MAZE expert's PD
# law, aimed straight at the goal (`experts.OpenMazeExpert`):
#
# $$a = \operatorname{clip}\big(10\,(g - p) - 1 \cdot v,\; -1,\; 1\big).$$
#
# Nothing stands in the way in an open maze, so no planner is needed. The MAZE grid planner would in fact send every demonstration up the middle column through cell (1, 3), one of the
# *unseen* regions. Each episode starts at rest within ±0.25 of the centre of cell (5, 3). Its goal is drawn uniformly within ±0.4 of the centre of cell (1, 2) or (1, 4). Evaluation
# uses the same start distribution and the same ±0.4 squares around each goal cell. The
# expert itself reaches every region, seen or not:

# %%
demos = generalization.generalization_demonstrations(budget)  # the expert's 100 episodes
expert = experts.OpenMazeExpert(envs.OPEN_MAZE)
episodes, seed = budget.eval_episodes, 1  # 100 evaluation episodes per goal region
print(f"{demos.n_episodes} demonstrations, {len(demos)} state-action pairs")
for label, cell in generalization.generalization_regions():
    result = generalization.evaluate_goal_region(expert.act, cell, episodes, seed)
    print(f"expert, goals {label:<14}: success {result.success_rate:5.1f}% "
          f"over {episodes} episodes")

# %% mystnb={"figure": {"caption": "The open maze: the expert's demonstrations (blue), the training goal regions (green) and the unseen ones (orange).", "name": "fig-open-maze"}}
fig = plotting.plot_generalization(
    envs.OPEN_MAZE, envs.OPEN_MAZE_START_CELL, envs.OPEN_MAZE_TRAIN_GOAL_CELLS,
    envs.OPEN_MAZE_UNSEEN_GOAL_CELLS, generalization.GENERALIZATION_GOAL_SPREAD,
    [o for o, _ in demos.episodes()], {})
plt.show()

# %% [markdown]
# The expert's demonstrations (blue) run from the start region (bottom) to the two training
# goal regions (green squares, labelled with their cells). No demonstration goes to the unseen
# regions (orange, hatched). The PD law pushes at full force on both axes, so each path runs
# diagonally until it is level with the goal and then straight up.
#
# ## Three policies
#
# All three share one diffusion model of the joint $(s, a)$, fit on the demonstrations and
# frozen (chapter {doc}`02_diffusion_model`), and start from the same seed:
#
# | policy | loss | call |
# |---|---|---|
# | $\pi_\text{BC}$ | $L_\text{BC}$ (Eq. 1) | `train_policy(lam=0)` |
# | $\pi_\text{DM}$ | $L_\text{DM}$ alone (Eq. 5) | `train_policy(bc=False, guide=..., lam=1)` |
# | DBC | $L_\text{BC} + \lambda L_\text{DM}$ (Eq. 6), λ = 5 | `train_policy(guide=..., lam=5)` |
#
# $\pi_\text{DM}$ never sees the expert's action as a regression target. It only learns to
# produce actions that make $(s, \hat a)$ as likely under the diffusion model as the expert's
# pair.
#
# The next cells train them, and you can run them: fit the diffusion model on the
# demonstrations and freeze it, then train the three policies. They are one network with
# three losses, so `stacked_training.train_policies_batched` trains them side by side in one loop. Each is trained as `train_policy` would train it alone: the same initialization from the seed, the same minibatches and the same diffusion noise. The results are equal up to floating-point rounding. In our measurements on one core it took 13 to 24% less time than three calls in
# a row. Each network gets 3,000 gradient steps at lr 10⁻³, decayed to 0 (the
# diffusion model as many), where the stored runs further down took 10,000. As the results below show, that is enough for this easy task, and it keeps the chapter to a few minutes. The
# progress bars show the DDPM's loss and the steps of the joint training.

# %%
steps, lr = min(budget.policy_steps, 3_000), budget.policy_lr  # 3,000 steps at lr 1e-3

# the diffusion model of the pairs (s, a): fit once, then frozen (chapter 2)
guide = fit_guide(demos, steps=steps, lr=lr, seed=seed, progress=True)

# %%
# π_BC, π_DM and DBC from the same seed, on the same frozen guide
members = [stacked_training.Member(seed, lam=0.0),            # π_BC: L_BC (Eq. 1)
           stacked_training.Member(seed, lam=1.0, bc=False),  # π_DM: L_DM alone (Eq. 5)
           stacked_training.Member(seed, lam=MAZE.lam)]       # DBC: L_BC + 5 L_DM (Eq. 6)
trained, history = stacked_training.train_policies_batched(demos, steps, lr, members,
                                                           guide=guide)
policies = dict(zip(["BC", "DM only", "DBC"], trained))
# one at a time, the same up to rounding: for π_DM, policy.train_policy(demos, steps, lr,
# guide=guide, lam=1.0, bc=False, seed=seed), which shows L_BC and L_DM in its bar

# %% mystnb={"figure": {"caption": "Training losses of \u03c0_BC, \u03c0_DM and DBC in the stacked run above (3,000 steps, seed 1): $L_\\text{BC}$ of each (left) and $L_\\text{DM}$ of the two that use the diffusion model (right).", "name": "fig-generalization-losses"}}
def smooth(x):
    w = max(1, len(x) // 50)
    return np.convolve(x, np.ones(w) / w, mode="valid")

fig, axes = plt.subplots(1, 2, figsize=(10, 3.2))
for k, name in enumerate(policies):
    axes[0].plot(smooth(history["bc_loss"][:, k]), label=name, color=f"C{k}")
    if members[k].lam > 0:
        axes[1].plot(smooth(history["dm_loss"][:, k]), label=name, color=f"C{k}")
axes[0].set_ylabel("$L_{BC}$")
axes[1].set_ylabel("$L_{DM}$")
for ax in axes:
    ax.set_xlabel("gradient step")
    ax.set_yscale("log")
    ax.legend()
plt.tight_layout()
plt.show()

# %% [markdown]
# Left: $L_\text{BC}$ of each policy on its minibatches (for $\pi_\text{DM}$ it is only recorded: its loss does not contain it). Right: $L_\text{DM}$ of the two policies trained
# with it. $\pi_\text{BC}$ and DBC drive $L_\text{BC}$ from about 0.6 to below 0.01, DBC a
# little more slowly, since its $L_\text{DM}$ term pulls too. $\pi_\text{DM}$'s
# $L_\text{BC}$ stays near 0.6 (on normalized actions) through the whole run, while its $L_\text{DM}$ falls by about two orders of magnitude. It learns actions whose pairs the
# diffusion model finds as likely as the expert's, without coming close to the expert's
# actions. Whether such a policy still reaches its goals is what the next sections measure.

# %% [markdown]
# ## Reaching the unseen goals (Fig. 4a)
#
# Each policy now drives from the same start states to goals around (1, 1), (1, 3) and
# (1, 5).

# %% mystnb={"figure": {"caption": "\u03c0_BC, \u03c0_DM and DBC trained above (3,000 steps, seed 1), driving to the unseen goal regions (green: reached within 0.45 m; red: missed).", "name": "fig-unseen-goals"}}
runs = {name: generalization.generalization_trajectories(
            p.act, envs.OPEN_MAZE_UNSEEN_GOAL_CELLS, 6, seed)
        for name, p in policies.items()}
fig = plotting.plot_generalization(
    envs.OPEN_MAZE, envs.OPEN_MAZE_START_CELL, envs.OPEN_MAZE_TRAIN_GOAL_CELLS,
    envs.OPEN_MAZE_UNSEEN_GOAL_CELLS, generalization.GENERALIZATION_GOAL_SPREAD,
    [o for o, _ in demos.episodes()], runs)
plt.show()

# %% [markdown]
# Top left: the demonstrations and the regions. Then, for each policy trained above, its
# episodes toward goals in the three unseen regions, green when the ball came within 0.45 of its goal and red otherwise. There are 6 episodes per region; the title gives the share of them that reached the goal.
#
# ## Every goal region, measured
#
# The cell below evaluates the three policies on every goal region, seen and unseen, on the same `episodes` episodes per region (100). Every policy gets the same start states and goals. Besides the success rate and the final distance to the goal it records the **action error**. That is the mean distance between the policy's action and the expert's action
# in the states the policy visits. It shows how well a policy imitates the expert away from
# the demonstrations even when the lenient success test (passing within 0.45 of the goal)
# is met.

# %%
regions = [label for label, _ in generalization.generalization_regions()]
rows = []
for name, p in policies.items():
    for label, cell in generalization.generalization_regions():
        result = generalization.evaluate_goal_region(p.act, cell, episodes, seed, record=True)
        rows.append((name, label, result.success_rate, result.final_distance.mean(),
                     generalization.expert_action_error(result, expert)))
yours = pd.DataFrame(rows, columns=["policy", "region", "success rate (%)",
                                    "final distance", "action error"])
for metric, digits in (("success rate (%)", 1), ("final distance", 2), ("action error", 3)):
    shown = yours.pivot(index="policy", columns="region", values=metric)
    shown = shown.loc[list(policies), regions].round(digits)
    shown.columns.name = f"{metric}, seed {seed}, {episodes} episodes per region"
    display(chapters.table(shown))

# %% tags=["hide-input"]
stored = chapters.stored("generalization", quiet=True)
if stored is not None:
    book_df, book_provenance = stored
    success = yours.set_index(["policy", "region"])["success rate (%)"]
    unseen = [label for label in regions if label.startswith("unseen")]
    keys = {f"{name} {label}": (name, label) for name in policies for label in unseen}
    chapters.your_run_and_stored(
        {k: success[key] for k, key in keys.items()}, book_df, keys,
        f"seed {seed}, {steps:,} steps, {episodes} episodes per region; the stored runs "
        f"trained {book_provenance['config']['budget']['policy_steps']:,} steps")

# %% [markdown]
# Your run is one seed, trained for 3,000 steps where the stored runs took 10,000. The line above sets its success on the unseen goals beside the stored runs' 5 seeds, and the stored
# tables below give every region. In the run shown here all three policies reach every goal
# region, seen and unseen, in all 100 episodes, as in every stored seed. They end about 0.43 from the goal, since an episode ends once the ball is within 0.45. The action error tells them apart. $\pi_\text{BC}$'s is 0.02 on the seen goals and 0.05 to 0.07 on the unseen ones, and DBC's a little larger (0.04; 0.07 to 0.10). $\pi_\text{DM}$'s is over ten times larger,
# 0.33 to 0.37 on the seen goals and 0.42 to 0.97 on the unseen ones. The ordering is the stored runs' (the bar chart below). With a third of their training, $\pi_\text{DM}$'s error
# on the outer regions (1, 1) and (1, 5) is about three times theirs (0.29 and 0.30).

# %% [markdown]
# ## The full-budget results beside the paper
#
# The paper shows Fig. 4a without numbers; its claims are qualitative. Below they stand next
# to what we measured at the full budget (5 seeds, 100 episodes per goal region and seed),
# read from `results/generalization-book.csv`.

# %% tags=["hide-input"]
stored = chapters.stored("generalization")
if stored is not None:
    book_df, book_provenance = stored
    display(chapters.table(generalization.generalization_claims(book_df)))
    chapters.show_verdict(generalization.generalization_verdicts(book_df))
    display(chapters.table(maze.seed_mean_table(book_df, "success_rate")))
    display(chapters.table(maze.seed_mean_table(book_df, "final_distance", digits=2)))
    display(chapters.table(maze.seed_mean_table(book_df, "action_error", digits=3)))

# %% mystnb={"figure": {"caption": "Action error per goal region (mean distance to the expert's action, in force units), stored runs (10,000 steps each), 5 seeds.", "name": "fig-action-error"}} tags=["hide-input"]
if stored is not None:
    regions = [label for label, _ in generalization.generalization_regions()]
    ax = plotting.plot_grouped_bars(book_df, "action_error", regions,
                                    ["BC", "DM only", "DBC"],
                                    ylabel="action error (distance to the\nexpert's action, force units)")
    ax.set_title(f"stored runs, {book_df.seed.nunique()} seeds: action error per goal region")
    plt.show()

# %% [markdown]
# The first table sets each of the paper's claims beside the measured success rate on the unseen goals, with the seen goals in brackets. Each seed's rate is averaged over the three regions, then we give the mean ± std over the 5 seeds. The others give every region: success rate (%),
# final distance to the goal, and action error against the expert. The claims table decides the paper's two claims as orderings by the book's one rule (the page {doc}`../book/claims`). The rule puts a 95% paired t interval on the paired difference over seeds: *reproduced* above 0, *contradicted* below 0, *inconclusive* otherwise.
#
# **What the rule says, and what we measure.**
#
# - *$\pi_\text{BC}$ fails to reach the unseen goals* (its success on the seen goals above its success on the unseen ones): **inconclusive with 5 seeds**. This is not for lack of seeds: $\pi_\text{BC}$ reaches every goal region, seen or unseen, in every episode of
#   every seed, so the paired difference is exactly 0. In our open maze it shows none of
#   the failure the paper's figure shows; its final distances are those of successful
#   episodes. Its action error is larger on the unseen goals than on the seen ones, but not
#   large enough to make it miss.
# - *$\pi_\text{DM}$ extrapolates where $\pi_\text{BC}$ fails* ($\pi_\text{DM}$ above
#   $\pi_\text{BC}$ on the unseen goals): **inconclusive with 5 seeds**, for the same reason. Both reach 100% of the unseen goals, so there is no contrast to explain.
#   $\pi_\text{DM}$ does reach the unseen goals, but its action error is larger than $\pi_\text{BC}$'s on every region, seen or unseen. That is because it never regresses onto the
#   expert's actions.
# - DBC (not in the paper's figure) reaches the unseen goals too; its action error lies
#   between $\pi_\text{BC}$'s and $\pi_\text{DM}$'s.
#
# A tie at the ceiling neither reproduces nor contradicts an ordering: this test is too easy
# for the claim, whatever the number of seeds.
#
# Why the difference? Our expert's action is a saturated function of the goal minus the
# position: full force toward the goal on each axis until it is nearly level with it. An MLP
# that has learned to compare $g_x$ with $x$ on the training goals keeps doing so for other $g_x$. So the unseen goals in the same row are an easy extrapolation. The paper's PPO
# expert is a learned policy whose actions depend on the goal in a less regular way, which
# BC extrapolates worse. Exercise 2 moves the goals to other rows, where $\pi_\text{BC}$
# does start to fail, and shows whether $\pi_\text{DM}$ does better there.

# %% [markdown]
# ## A stricter test (our addition)
#
# Two things make the paper's test easy for a policy that has not learned to generalize.
# The unseen regions sit one cell from the seen ones, so their ±0.4 squares touch. A policy
# that ignored an unseen goal and stopped at the edge of the nearest seen region would still
# pass within 0.45 of many unseen goals. And the straight-line expert's action is a linear
# function of $g - p$ until it saturates, which an MLP extends to new goals almost for free.
# The cell below measures the first point with a reference policy that cannot generalize by construction. It is the expert aimed at the point of the seen regions nearest to the goal
# (`generalization.nearest_seen_goal_act`).

# %%
strict = generalization.StrictGeneralizationConfig.from_budget(budget)
paper_test = generalization.GeneralizationConfig.from_budget(budget)
for name, config in (("the paper's regions", paper_test), ("the stricter test", strict)):
    nearest = generalization.nearest_seen_goal_act(config.expert(), config.train_goal_cells,
                                              config.goal_spread)
    for label, cell in config.regions():
        result = generalization.evaluate_goal_region(nearest, cell, episodes, seed)
        print(f"{name:<20} stopping at the nearest seen goal, goals {label:<14}: "
              f"success {result.success_rate:5.1f}%, final distance "
              f"{result.final_distance.mean():.2f}")

# %% [markdown]
# On the paper's regions the reference reaches part of the goals around (1, 1), (1, 3) and
# (1, 5) without ever aiming at them. A success rate on those regions does not show
# generalization. The stricter test, the experiment `generalization_strict`, changes both
# things:
#
# - the seen goals are around the top corners, (1, 1) and (1, 5); the unseen goals are two
#   rows below them, around (3, 1) and (3, 5). They are more than 0.45 from every seen goal, so the reference scores 0 there;
# - the expert, `experts.RowFirstExpert`, first climbs straight up to the goal's row and then
#   moves along it. The turn happens at the goal's row, so reaching row 3 means turning two rows earlier than any demonstration did. The action has to change with $g_y$, which the
#   demonstrations hardly vary.
#
# Everything else is as above (the same start region, ±0.4 goal squares, the three policies
# on one diffusion model), and the run has 5 seeds at the full budget. The reference is evaluated beside the expert. The final distance to the goal is reported beside the success rate, so a policy that heads the right way but stops short is told apart from one
# that goes to a seen goal.

# %% mystnb={"figure": {"caption": "The stricter test: the row-first expert's demonstrations, its seen goals (top corners) and unseen goals (two rows below).", "name": "fig-strict-test"}}
strict_demos = generalization.generalization_demonstrations(
    budget, expert=strict.expert(), train_cells=strict.train_goal_cells)
fig = plotting.plot_generalization(
    envs.OPEN_MAZE, envs.OPEN_MAZE_START_CELL, strict.train_goal_cells,
    strict.unseen_goal_cells, strict.goal_spread, [o for o, _ in strict_demos.episodes()], {})
plt.show()

# %% [markdown]
# The row-first expert's demonstrations: straight up the middle column to the top row, then
# left or right along it to the goal. No demonstration turns below the top row.

# %% [markdown]
# The stored run at the full budget (5 seeds, 100 episodes per region and seed), with the
# claims decided by the rule:

# %% tags=["hide-input"]
stored_strict = chapters.stored("generalization_strict")
if stored_strict is not None:
    strict_book = stored_strict[0]
    display(chapters.table(generalization.generalization_claims(strict_book)))
    chapters.show_verdict(generalization.generalization_verdicts(strict_book))

# %% [markdown]
# What the rule says on the stored run (5 seeds, 100 episodes per region, the success rate
# averaged per seed over the two regions of a kind):
#
# - **π_BC fails on the unseen goals: reproduced.** π_BC reaches every seen goal and
#   60.4 ± 18.1% of the unseen ones (46% around (3, 1), 74% around (3, 5)), a paired difference of +39.6 points [+17.1, +62.1] (a 95% interval). It fails in part, not wholly. It is far above the reference that stops at the nearest seen goal (0%), so on many episodes it does turn
#   before the top row, which no demonstration did.
# - **π_DM extrapolates better than π_BC: inconclusive.** π_DM reaches 56.7 ± 19.7% of the
#   unseen goals, a difference of −3.7 points [−46.5, +39.1]. It is ahead of π_BC on two
#   seeds (by 44 and 22 points) and behind on three. It also misses a third of the *seen*
#   goals (68.5 ± 17.0%), and its final distance to the unseen goals, 1.28 ± 0.50, is no
#   shorter than π_BC's 1.08 ± 0.34.
# - DBC, which Fig. 4a does not show, reaches every seen goal and 44.2 ± 20.7% of the unseen
#   ones.
#
# The stricter test removes the ceiling of the paper's regions and reproduces the first half of Fig. 4a's story, BC failing away from its demonstrations. It does not reproduce the second half: with 5 seeds, π_DM is not shown to reach more unseen goals than π_BC.
# The page {doc}`../book/claims` lists both parts under C9.
#
# ## Summary
#
# - The experiment: demonstrations from cell (5, 3) to goals around (1, 2) and (1, 4) of a 5 × 5 open maze. The policies are evaluated on goals around (1, 1), (1, 3), (1, 5) (unseen) and the
#   training regions. The paper's D4RL cell (row $i$, column $j$) is at
#   $(x, y) = (j - 3, 3 - i)$ in PointMaze.
# - $\pi_\text{DM}$ is trained with $L_\text{DM}$ (Eq. 5) alone; it imitates the expert's
#   pairs through the diffusion model, never through the expert's actions directly.
# - With a PD-controller expert, all three policies reach the unseen goals. The paper's claims that $\pi_\text{BC}$ fails there and that $\pi_\text{DM}$ does better are inconclusive by the book's rule (every policy at 100%, a difference of exactly 0). And $\pi_\text{DM}$ imitates the expert less accurately than $\pi_\text{BC}$ everywhere.
# - The paper's regions are too close for the test to tell: stopping at the nearest seen
#   goal reaches part of the unseen goals. The stricter test (`generalization_strict`) puts
#   the unseen goals two rows from the seen ones, where that reference scores 0, and has the
#   expert turn at the goal's row. There π_BC fails on part of the unseen goals (reproduced: 60% against 100% on the seen ones). But π_DM does no better than π_BC
#   (inconclusive, −3.7 points [−46.5, +39.1] over 5 seeds).
#
# ## Exercises
#
# 1. **Narrower training goals.** Collect the demonstrations with goals within ±0.1 of the
#    training cells instead of ±0.4 (`generalization.generalization_demonstrations(budget,
#    goal_spread=0.1)`), train $\pi_\text{BC}$ on them and evaluate it on all five regions.
#    Does it still reach the unseen goals?
# 2. **Goals off the training row.** All training goals are in row 1. Evaluate the three
#    policies on goals around cells (2, 1), (3, 1) and (4, 1), in the same column as the
#    unseen region (1, 1) but closer to the start. Which policy copes best?
# 3. **Why not the grid planner?** The MAZE expert plans over the grid with breadth-first
#    search. Which cells does its path from (5, 3) to (1, 2) visit, and what would that do to
#    the experiment?
# 4. **How far is far enough?** The stricter test puts its unseen regions two rows below the
#    seen ones. Evaluate the nearest-seen-goal reference (`generalization.nearest_seen_goal_act`
#    with the stricter test's expert and seen cells) on goals around (2, 1) and (2, 5), one
#    row below. Does it still score 0? From the ±0.4 spread and the success distance of
#    0.45, work out how far apart two regions' centres must be for it to score 0.
#

# %% [markdown] tags=["solution"]
# :::{dropdown} Solution 1
# A narrower spread shows the policy fewer distinct goal positions, so it has less evidence
# about how the action should change with $g_x$. With our saturated expert, though, the action depends on the goal mostly through the sign of $g_x - x$. The cell below
# trains π_BC on the narrow goals (the same steps and seed as above) and measures whether
# that is still learned from ±0.1. In the run shown it is: π_BC reaches every region, seen
# and unseen, in every episode.
# :::

# %% tags=["solution", "hide-cell"]
narrow = generalization.generalization_demonstrations(budget, goal_spread=0.1)  # ±0.1
bc_narrow, _ = policy.train_policy(narrow, steps, lr, lam=0.0, seed=seed, progress=False)
for label, cell in generalization.generalization_regions():
    result = generalization.evaluate_goal_region(bc_narrow.act, cell, episodes, seed,
                                            goal_spread=0.1)
    print(f"π_BC trained on ±0.1 goals, goals {label:<14}: success {result.success_rate:5.1f}%")

# %% [markdown] tags=["solution"]
# :::{dropdown} Solution 2
# The goals of rows 2 to 4 change $g_y$, which the training data never varied (it stays
# within 2 ± 0.4). They also ask the policy to stop going up early. The further the goal from row 1, the larger the action error and the more episodes are lost. The cell below
# measures it for the three policies trained above. In the run shown, π_BC and DBC cope
# equally well (92% of the goals around (3, 1), 13% of those around (4, 1)) and π_DM worst
# (80% and 2%).
# :::

# %% tags=["solution", "hide-cell"]
for name, p in policies.items():
    for cell in [(2, 1), (3, 1), (4, 1)]:
        result = generalization.evaluate_goal_region(p.act, cell, episodes, seed,
                                                  record=True)
        error = generalization.expert_action_error(result, expert)
        print(f"{name:<8} goals around {cell}: success {result.success_rate:5.1f}%, "
              f"action error {error:.3f}")

# %% [markdown] tags=["solution"]
# :::{dropdown} Solution 3
# The shortest 4-connected path goes up the middle column and turns at the top, so every demonstration would pass through cell (1, 3). States in the "unseen" region (1, 3) would then be in the data (with another goal in the observation), and that region would no longer test
# generalization. Aiming straight at the goal avoids it.
# :::

# %% tags=["solution", "hide-cell"]
print(experts.bfs_path(envs.OPEN_MAZE, envs.OPEN_MAZE_START_CELL, (1, 2)))

# %% [markdown] tags=["solution"]
# :::{dropdown} Solution 4
# One row below, the reference scores again. The goal square around (2, 1) and the seen square around (1, 1) are 1 − 2 × 0.4 = 0.2 apart, less than the success distance. So the goals near their shared edge are reached by stopping in the seen square. The reference scores 0 only when the squares are more than 0.45 apart. That is when the centres are more
# than 0.8 + 0.45 = 1.25 apart along one axis: two cells, as in the stricter test. The cell
# below measures it.
# :::

# %% tags=["solution", "hide-cell"]
nearest = generalization.nearest_seen_goal_act(strict.expert(), strict.train_goal_cells,
                                          strict.goal_spread)
for cell in [(2, 1), (2, 5), (3, 1), (3, 5)]:
    result = generalization.evaluate_goal_region(nearest, cell, episodes, seed)
    print(f"stopping at the nearest seen goal, goals around {cell}: "
          f"success {result.success_rate:5.1f}%")

# %% [markdown]
# :::{admonition} The code runs
# :class: dropdown
# The hidden cell below is a test. At the default settings it reads this chapter's two stored experiments. The quick check, which the tests run, reruns both at a few hundred steps. It checks that they still make the numbers stored for that budget: it proves that the code runs, and its numbers are not results.
# :::

# %% tags=["hide-cell", "code-runs"]
df, provenance, source = chapters.live("generalization", budget)
print(f"generalization, {budget.reader_name}, {source}: {len(df)} rows, "
      f"{provenance['wall_seconds']:.0f} s")
found = chapters.smoke_or_stored("generalization_strict", budget)
if found is not None:
    print(f"generalization_strict, {budget.reader_name}: {found[2]}, {len(found[0])} rows")
