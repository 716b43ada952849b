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
# # Fewer demonstrations: no size where DBC is shown to beat BC
#
# The paper compares BC and DBC with all of each task's demonstrations {cite}`chen2024dbc`.
# It motivates DBC by BC's trouble with states the demonstrations did not visit
# (Sections 1 and 3.2). The fewer the demonstrations, the more such states there are. This
# chapter goes beyond the paper and asks the question a reader of Table 1 cares most about:
# *when* does the diffusion loss help over plain BC? It trains the pair on fewer
# demonstrations and decides, at each size, whether DBC beats BC by the book's one rule.
#
# **What you will learn**
#
# - how to build smaller data sets that nest (the first $N$ whole episodes of one
#   collection), and why the diffusion model must be fit on the same reduced data as the
#   policy;
# - DBC − BC against the number of demonstrations on MAZE (the authors' `maze.pt`) and on
#   FETCHPICK, paired by seed, with 95% intervals;
# - how many seeds a question like this needs, and how to run a long study one point at a
#   time.
#
# **Run time**: under a minute on one core (0.4 minutes measured on one core of our 2-core machine, beside one other chapter). The notebook reads the study from `results/` and never trains it. The study took 141 core-minutes, one point at a time on one core each, two points side by side (the commands are below). Symbols: {ref}`notation`. Terms such as *seed*, *protocol* and *the rule* are explained in the {ref}`glossary`.

# %% tags=["hide-input"]
# %matplotlib inline
import matplotlib.pyplot as plt
import pandas as pd
from IPython.display import display

from dbc_book import chapters, plotting
from dbc_lite import envs
from dbc_book.budget import get_budget
from dbc_book.experiments import differences, paired_studies

budget = get_budget()

# %% [markdown]
# ## Smaller data sets that nest
#
# On MAZE the study keeps the first 10, 25, 50 and all 100 episodes of `maze.pt`, mapped into
# our MAZE under the authors' protocol (chapter {doc}`08_benchmark`). Each smaller set is a
# prefix of the larger ones, so going from 10 to 25 episodes only adds demonstrations. Differences between sizes are not differences between draws of data. On FETCHPICK, whose
# demonstrations come from our version of the authors' scripted controller, it keeps the whole episodes that fit in a quarter, a half and all of the benchmark's transitions. That is 10,000 transitions at the full budget; a whole episode is never cut.
#
# `paired_studies.point_demonstrations` builds each point's data with `Demonstrations.first`:

# %% tags=["hide-input"]
config = paired_studies.DataSizeConfig.from_budget(budget)
points = paired_studies.data_size_study_points(config)
sizes = {p.name: paired_studies.point_demonstrations(p) for p in points}
chapters.table(pd.DataFrame({
    "point (--point)": list(sizes),
    "task": [p.task.id for p in points],
    "episodes": [d.n_episodes for d in sizes.values()],
    "state-action pairs": [len(d) for d in sizes.values()],
    "seeds": [len(p.seeds) for p in points]}))

# %% mystnb={"figure": {"caption": "The nested MAZE data sets: the first 10 episodes of maze.pt (left) and all 100 (right).", "name": "fig-nested-data"}}
fig, axes = plt.subplots(1, 2, figsize=(10, 5))
for ax, name in zip(axes, ("maze:10", "maze:100")):
    demos = sizes[name]
    plotting.plot_trajectories(envs.MEDIUM_MAZE, [o for o, _ in demos.episodes()], ax=ax,
                               alpha=0.3, color="C1", goals=False)
    ax.set_title(f"the first {demos.n_episodes} episodes of maze.pt ({len(demos)} pairs)")
plt.show()

# %% [markdown]
# With ten episodes, parts of the maze (its lower-left corner, for one) carry no demonstration at all. A policy must act there from what it learned elsewhere: this is where a model of the joint
# $p(s, a)$ might help BC.
#
# ## The experiment
#
# At every point and seed, BC and DBC are trained and evaluated exactly as Table 1 trains them (chapter {doc}`08_benchmark`: the same functions, sizes, λ and evaluation). Both use the same reduced demonstrations, start from the same initialization and minibatches, and are evaluated on the same episodes. DBC's diffusion model is fit on the reduced data too: a model fit on
# all 100 episodes would bring demonstrations into DBC that BC never sees. MAZE gets 10
# seeds per size, because a gain of a few points needs many seeds to stand out from the spread from seed to seed (exercise 2). FETCHPICK, where a seed costs about three times as
# much, gets 5.
#
# The study took 141 core-minutes at the full budget: 17 to 18 per MAZE size and 23 to 25 per FETCHPICK size, each beside another run. The number of gradient steps, not the size of the data, sets the cost. So it is run one point at a time, each point's rows merged into one stored result:
#
# ```bash
# python -m dbc_book reproduce data_size --budget book --point maze:10
# python -m dbc_book reproduce data_size --budget book --point maze:25
# python -m dbc_book reproduce data_size --budget book --point maze:50
# python -m dbc_book reproduce data_size --budget book --point maze:100
# python -m dbc_book reproduce data_size --budget book --point fetch_pick:25%
# python -m dbc_book reproduce data_size --budget book --point fetch_pick:50%
# python -m dbc_book reproduce data_size --budget book --point fetch_pick:100%
# ```
#
# The stored study, decided by the rule at each point:

# %% tags=["hide-input"]
sizes_stored = chapters.stored("data_size")
if sizes_stored is not None:
    chapters.show_verdict(paired_studies.data_size_claims(sizes_stored[0]), prefix="task")

# %% tags=["hide-cell", "code-runs"]
sizes_live = chapters.smoke_or_stored("data_size", budget)
if sizes_live is not None:
    print(f"{budget.reader_name}: {sizes_live[2]}")
    display(chapters.table(chapters.verdict_view(paired_studies.data_size_claims(sizes_live[0]),
                                                 prefix="task")))

# %% mystnb={"figure": {"caption": "DBC \u2212 BC (percentage points) against the number of demonstrations, with the rule's 95% intervals; stored runs (10,000 steps each), 10 seeds per MAZE point and 5 per FETCHPICK point.", "name": "fig-data-size"}} tags=["hide-input"]
shown = sizes_stored or sizes_live
if shown is not None:
    label = ("stored runs" if sizes_stored is not None
             else f"{budget.reader_name}, run now")
    fig, axes = plt.subplots(1, 2, figsize=(11, 4))
    for ax, (task, x, xlabel) in zip(axes, [
            ("maze", "demo_episodes", "MAZE: episodes of maze.pt"),
            ("fetch_pick", "demo_pairs", "FETCHPICK: state-action pairs")]):
        rows = shown[0][shown[0].task == task]
        plotting.plot_paired_differences(differences.difference_curve(rows, x), ax=ax,
                                         xlabel=xlabel,
                                         title=f"{paired_studies.TASK_NAMES[task]} ({label})")
    fig.tight_layout()
    plt.show()

# %% [markdown]
# ## What the stored runs say
#
# The table and the figure above give the stored study at the full budget. (As a quick check, the live table is a one-seed run of a few hundred gradient steps, which only shows that the code runs end to end.) What the rule says:
#
# - **Fewer demonstrations do take BC off the ceiling.** On MAZE, BC's success falls from
#   89.1 ± 2.2% with all 100 episodes to 78.6 ± 5.3% with 50, 64.4 ± 5.0% with 25 and 53.9 ± 5.0% with 10. DBC follows it closely (87.2, 79.4, 67.2, 51.3%).
# - **No size shows a gain of DBC on MAZE.** DBC − BC is −2.6 points [−6.5, +1.3] with 10
#   episodes, +2.8 [−0.8, +6.4] with 25, +0.8 [−4.6, +6.2] with 50 and −1.9 [−4.4, +0.6] with 100. It is inconclusive at every size, with 10 seeds each. The largest estimate, at 25
#   episodes, has an interval that reaches below 0 (DBC ahead on 6 seeds, behind on 3, level on 1), so it is no decided gain. And it is followed by a smaller one at 50. The
#   100-episode point is Table 1's MAZE cell: its rows equal those of the 10-seed comparison
#   of chapter {doc}`03_dbc`, seed by seed.
# - **On FETCHPICK DBC is behind BC at every size, and not decidedly.** DBC − BC is −6.0
#   [−18.1, +6.1] with a quarter of the transitions (74 episodes), −5.4 [−16.0, +5.2] with
#   half (148) and −2.6 [−14.3, +9.1] with all of them (297 episodes, Table 1's cell). All are inconclusive with 5 seeds. DBC varies far more from seed to seed than BC (a standard deviation of 10 to 12 points against BC's 1.5 to 9). That spread, not a steady
#   shift, makes the intervals wide. BC itself is not monotone in the data here
#   (67.6% with a quarter, 61.2% with half, 73.8% with all). 5 seeds and 100 evaluation
#   episodes per seed leave a few points of noise at each size.
# - **What this says about the paper.** The paper's DBC − BC on MAZE is +7.6 points with
#   all of the demonstrations. Ours is about zero there, and the ceiling is not the reason. With 10 to 50 episodes BC has 21 to 46 points of room, and the per-seed
#   differences still centre on zero. Within the full budget's training and these data
#   sizes, the diffusion loss neither helps nor hurts MAZE by more than a few points.
#   The seed-to-seed spread of the differences is 3.5 to 7.5 points on MAZE. So a true gain
#   of 2 to 3 points would need some 15 to 50 seeds to be decided, depending on the
#   spread (exercise 2).
#
# ## Summary
#
# - Smaller data sets are built as prefixes of one collection (the first $N$ whole
#   episodes), so that sizes differ only by the demonstrations they add. The diffusion model
#   of DBC is fit on the same reduced data as the policy.
# - DBC − BC at each size is decided by the book's one rule, on 10 paired seeds per MAZE
#   size and 5 per FETCHPICK size. Fewer demonstrations take BC well below the ceiling
#   (54% with 10 MAZE episodes), yet no size decides a gain of DBC. Every interval contains 0, on MAZE and on FETCHPICK.
# - A study too long for one sitting runs one point at a time (`--point`), each point's
#   rows replacing theirs in one stored result.
#
# ## Exercises
#
# 1. **Noisier experts.** The study varies one axis, the number of demonstrations. Add a
#    second: Gaussian noise on the expert's actions in the first 25 episodes of `maze.pt`.
#    Train BC and DBC on the noisy data with one seed at this notebook's budget and compare
#    them with the clean data.
# 2. **How many seeds?** Suppose the per-seed differences DBC − BC at one size have a
#    standard deviation of $s$ points. About how wide is the rule's 95% interval with 5 and
#    with 10 seeds, and how large must the mean difference be for the rule to call it
#    reproduced?
# 3. **The diffusion model on all of the data.** Fit DBC's diffusion model on all 100
#    episodes and its policy on the first 10 only. Why does the study not do this, and what
#    would a gain measured this way tell you?

# %% [markdown] tags=["solution"]
# :::{dropdown} Solution 1
# Build the noisy demonstrations and train the pair as the study does:
#
# ```python
# import numpy as np
# from dbc_book import registry
# from dbc_lite.core.demonstrations import Demonstrations
# task = config.maze
# clean = sizes["maze:25"]
# rng = np.random.default_rng(0)
# noisy = Demonstrations(clean.obs, clean.actions + rng.normal(0, 0.3, clean.actions.shape),
#                        clean.episode_ends)
# for name, demos in (("clean", clean), ("noisy", noisy)):
#     for method in ("BC", "DBC"):
#         _, m = registry.train_and_evaluate(method, task, demos, budget, seed=1)
#         print(name, method, m["success_rate"])
# ```
#
# BC regresses onto the noisy actions and averages the noise away only where many demonstrations overlap. The diffusion model learns the noisy joint distribution as well,
# so whether DBC gains here is an empirical question. One seed answers nothing: repeat with
# several seeds and decide with `dbc_book.stats.decide`.
# :::

# %% [markdown] tags=["solution"]
# :::{dropdown} Solution 2
# The rule's t interval of a mean is $\pm t(n-1)\, s / \sqrt{n}$ for $n$ seeds, with
# $t(0.975, 4) = 2.78$ at 5 seeds and $t(0.975, 9) = 2.26$ at 10. That is about $\pm 1.24\, s$
# with 5 seeds and $\pm 0.72\, s$ with 10. A mean difference must exceed that half-width
# for the interval to lie above zero. Halving the half-width takes up to four times the
# seeds (fewer at small $n$, where $t(n-1)$ shrinks too). This is why MAZE
# gets 10 seeds per size and why a gain smaller than the seed-to-seed spread needs more.
# :::

# %% [markdown] tags=["solution"]
# :::{dropdown} Solution 3
# A diffusion model fit on all 100 episodes knows states that the 10-episode policy's BC
# loss never sees. DBC would then learn from 90 episodes of demonstrations that BC is denied,
# and a gain would measure more data, not the diffusion loss. The study fits both on the
# same data, so that DBC − BC isolates what the diffusion loss adds. (With
# `guides.DiffusionGuide(...).fit(...)` on all pairs and `policy.train_policy(first_10,
# ..., guide=guide, lam=5)` the variant is two calls. Comparing it with the study's DBC
# shows how much the extra data is worth through the guide alone.)
# :::
