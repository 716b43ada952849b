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
# # Which generative model?
#
# DBC {cite}`chen2024dbc` guides behavioral cloning with a diffusion model {cite}`ho2020ddpm`
# of the expert's state-action pairs. Would any generative model do? The paper's Table 2
# swaps the diffusion model for an energy-based model (trained with InfoNCE
# {cite}`oord2018cpc`, as in Implicit BC {cite}`florence2022ibc`), a variational autoencoder
# {cite}`kingma2014vae` and a GAN discriminator {cite}`goodfellow2014gan`. Each is used with and without the BC loss. This chapter rebuilds that table on MAZE with our scripted expert's
# demonstrations, then on the authors' own demonstrations under their MAZE protocol.
# Symbols follow the {ref}`notation` page. Terms such as *seed*, *protocol* and *the rule* are explained in the {ref}`glossary`.
#
# **What you will learn**
#
# - how each of the four models turns "how expert-like is $(s, \hat a)$?" into a loss that is
#   differentiable in the policy's action $\hat a$ only;
# - how to fit a guide yourself and train its two policies, with and without BC, in one
#   stacked training, and what its loss does during training;
# - why a GAN guide cannot be frozen, and how its discriminator is trained online;
# - what we measure on MAZE against the paper's Table 2, and which of its orderings we
#   reproduce;
# - how well each fitted model prefers the expert's action to a shuffled or perturbed one,
#   and how that relates to how much it helps;
# - which of the orderings survive on the authors' data and protocol.
#
# **Run time**: about 3 minutes on one core (2.7 minutes measured on one core of our 2-core machine, beside one other chapter). Nearly all of it is the live run: the VAE guide and its two policies, then the first exercise's three policies at a
# tenth of the steps. The 5-seed tables are read from `results/` in seconds. Running the whole grid live (`python -m dbc_book reproduce generative_models --budget book`) takes the time
# recorded in the stored provenance, about an hour on 2 cores.

# %% tags=["hide-input"]
# %matplotlib inline
import inspect

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import torch
from IPython.display import display

from dbc_book import chapters, plotting, stats
from dbc_lite import guides
from dbc_lite.core import policy
from dbc_lite.stacked_training import Member, train_policies_batched
from dbc_book.experiments import generative_models, maze
from dbc_book.budget import get_budget
from dbc_lite.evaluation import evaluate

budget = get_budget()  # the default settings: 10,000 steps (a quick check sets a few hundred)

# %% [markdown]
# ## Four guides behind one interface
#
# Every guide is fit on normalized expert pairs $(s, a)$ and then gives a loss that compares
# the policy's pair $(s, \hat a)$ with the expert's, with gradients into $\hat a$ only.
# The policy is trained on $L_\text{BC} + \lambda\,L_\text{guide}$ ("with BC", Eq. 6 with
# another guide), or on $\lambda\,L_\text{guide}$ alone ("without BC").
#
# | guide | trained on expert pairs with | $L_\text{guide}$ |
# |---|---|---|
# | DM | $\lVert\hat\epsilon - \epsilon\rVert^2$ (Eq. 2) | $\max(L_\text{diff}(s,\hat a) - L_\text{diff}(s,a), 0)$ (Eq. 5) |
# | EBM | InfoNCE against uniform counter-example actions | $\text{mean}\,\lvert E(s,\hat a) - E(s,a)\rvert$ |
# | VAE | the ELBO on $[s, a]$ | $\max(\text{recon}(s,\hat a) - \text{recon}(s,a), 0)$ |
# | GAN | (online) BCE: expert pairs 1, the policy's pairs 0 | $\text{BCE}(D(s,\hat a), 1)$ |
#
# The EBM and VAE losses mirror DBC's: both compare the agent's score with the expert's in the same state. So a state that is hard to model costs nothing by itself. The VAE
# reconstructs through the posterior mean, so its score needs no noise. Here are the three
# new losses:

# %%
for method in (guides.EBMGuide.loss, guides.VAEGuide.loss, guides.GANGuide.loss,
               guides.GANGuide.observe):
    chapters.show_source(method)
    print()

# %% [markdown]
# The GAN is the odd one out. A discriminator frozen after training on expert pairs alone
# has never seen a non-expert pair, so it says nothing useful. It must be trained against
# the policy it guides. `GANGuide.loss` evaluates $D$ with its parameters detached (the
# policy's step cannot change $D$), and `GANGuide.observe` makes the discriminator's own
# step on the detached pairs. `policy.train_policy` calls `observe` after each policy step
# when a guide has it; the other guides do not, and stay frozen.
#
# ## The choice of λ
#
# DBC uses $\lambda = 5$, the paper's best value (Table 3). The other guides' losses live on
# other scales, an energy difference, a reconstruction error, a cross-entropy, so the same
# $\lambda$ would mean very different pulls. We set each guide's $\lambda$ once, before any success rate was measured. We chose it so that its gradient on near-expert actions is about as large
# as DM's at $\lambda = 5$ (the pilot is described in `dbc_book/experiments/generative_models.py`). Without BC,
# Adam makes the scale of the only loss nearly irrelevant, so the same $\lambda$ is kept.

# %% tags=["hide-input"]
chapters.table(pd.DataFrame({"guide": list(generative_models.GUIDE_LAMBDA),
                             "λ": list(generative_models.GUIDE_LAMBDA.values())}))

# %% [markdown]
# ## Train a guide and its two policies
#
# The next cells train one guide's two rows of Table 2 here, calling the library directly. They collect our expert's demonstrations and fit one guide on them and freeze it. Then they train the two policies that use it from the same seed, with BC ($L_\text{BC} + \lambda\,L_\text{guide}$)
# and without ($\lambda\,L_\text{guide}$ alone), and evaluate both on the same 100 episodes.
# This page trains the VAE, with and without BC. On an idle laptop core, as the stored runs
# measured, the VAE fits fastest of the four guides: about 20 seconds, against about 30 for the diffusion model and over 5 minutes for the EBM. The EBM is slow because each of its training steps scores 65 candidate actions per pair. The VAE's two policies take about a minute and a half together, twice that
# on a busy core. That is what fits in a few minutes. All four guides with and without BC take
# about 12 minutes a seed, and the stored runs below have them at five seeds. The diffusion
# model, the book's guide, is trained live in chapter {doc}`03_dbc`.
#
# Set `name` to `"DM"`, `"GAN"` or `"EBM"` and run the cells again to train another guide.
# The frozen guides' two policies train together by `train_policies_batched`, which stacks
# their parameters and draws the same minibatches and the same noise for both. The GAN cannot
# be stacked: each of its policies needs a discriminator of its own, trained online, so
# `train_policy` trains them one after the other.

# %%
demos = maze.maze_demonstrations(budget, "ours")  # our expert's 100 MAZE demonstrations
name = "VAE"  # or "DM", "GAN", "EBM" (the EBM's fit takes about 5 minutes)
lam, seed = generative_models.GUIDE_LAMBDA[name], 1

# fit on the expert's normalized pairs for budget.dm_steps (10,000) steps, then frozen;
# the GAN's discriminator is only initialized here: it trains with its policy
guide = generative_models.fit_maze_guide(name, demos, budget, seed=seed, progress=True)

# %%
steps, lr = budget.policy_steps, budget.policy_lr  # 10,000 steps at lr 1e-3
if hasattr(guide, "observe"):  # the GAN: one discriminator per policy, each a fresh one
    runs = [policy.train_policy(demos, steps, lr, guide=generative_models.fit_maze_guide(
                name, demos, budget, seed=seed), lam=lam, bc=bc, seed=seed)
            for bc in (True, False)]
    (with_bc, _), (without_bc, _) = runs
    history = {k: np.stack([h[k] for _, h in runs], 1) for k in runs[0][1]}
else:  # a frozen guide: both policies in one stacked training
    (with_bc, without_bc), history = train_policies_batched(
        demos, steps, lr, [Member(seed, lam, bc=True), Member(seed, lam, bc=False)],
        guide=guide)


# %% mystnb={"figure": {"caption": "Training of the two policies that use the guide above (the VAE on this page; 10,000 steps each, seed 1), with BC and without BC: $L_\\text{BC}$ (left) and the share of steps on which $L_\\text{guide} > 0$, i.e. on which the guide pushes the policy at all (right); both averaged over windows of a fiftieth of the run.", "name": "fig-guide-losses"}}
def smooth(x):
    w = max(1, len(x) // 50)
    return np.convolve(x, np.ones(w) / w, mode="valid")

fig, axes = plt.subplots(1, 2, figsize=(10, 3.2))
for k, label in enumerate(["with BC", "without BC"]):
    axes[0].plot(smooth(history["bc_loss"][:, k]), label=f"{name} {label}")
    axes[1].plot(smooth(history["dm_loss"][:, k] > 0), label=f"{name} {label}")
axes[0].set_ylabel("$L_{BC}$")
axes[0].set_yscale("log")
axes[1].set_ylabel("share of steps with $L_{guide} > 0$")
axes[1].set_ylim(-0.03, 1.03)
for ax in axes:
    ax.set_xlabel("gradient step")
axes[0].legend()
plt.tight_layout()
plt.show()
late = slice(len(history["bc_loss"]) // 2, None)  # the second half of the training
for k, label in enumerate(["with BC", "without BC"]):
    print(f"{name} {label}, second half: L_guide > 0 on "
          f"{np.mean(history['dm_loss'][late, k] > 0):.0%} of the steps, mean λ·L_guide "
          f"{lam * history['dm_loss'][late, k].mean():.2g}, mean L_BC "
          f"{history['bc_loss'][late, k].mean():.3g}")

# %% [markdown]
# With BC, $L_\text{BC}$ falls over the whole run, as BC's does in chapter {doc}`03_dbc`. Without BC it stays near 1, what a policy that always took the expert's average action would
# pay (the actions are normalized). The right panel shows why. The VAE's loss is a hinge, as
# DBC's is: $\max(\text{recon}(s,\hat a) - \text{recon}(s,a), 0)$ on the minibatch's means.
# Trained on it alone, the policy soon finds actions that the VAE reconstructs as well as the expert's. From then on $L_\text{guide}$ is 0 on almost every step: the guide gives no gradient, and nothing pulls the policy towards the expert's actions. With BC the hinge is closed on almost every step too. The lines printed under the figure show it open on 1% of the second half's steps in the run this page shows. There $\lambda\,L_\text{guide}$ is about a two-thousandth
# of $L_\text{BC}$, so the policy trains almost as BC alone does. The EBM's and the GAN's
# losses have no hinge: set `name` to either and compare the right panel.

# %%
episodes = budget.eval_episodes  # 100 episodes, the same for both
policies = {f"{name} with BC": with_bc, f"{name} without BC": without_bc}
results = {k: evaluate(pol.act, "maze", episodes, seed=1) for k, pol in policies.items()}
display(chapters.table(pd.DataFrame({
    "λ": lam,
    "success rate (%)": {k: r.success_rate for k, r in results.items()},
    "mean episode length (steps)": {k: r.lengths.mean() for k, r in results.items()},
    "L_BC, last 200 steps": dict(zip(policies, history["bc_loss"][-200:].mean(0))),
}).round({"mean episode length (steps)": 1, "L_BC, last 200 steps": 4})
  .rename_axis("policy")))

# %% tags=["hide-input"]
stored = chapters.stored("generative_models", quiet=True)
if stored is not None:
    chapters.your_run_and_stored(
        {k: r.success_rate for k, r in results.items()}, stored[0],
        {f"{name} with BC": (name, f"with BC (λ={lam:g})"),
         f"{name} without BC": (name, f"without BC (λ={lam:g})")},
        f"seed {seed}, {episodes} episodes")

# %% [markdown]
# Your run is one seed evaluated on 100 episodes. On this page it makes exactly the stored
# seed 1's numbers, 90% with BC and 26% without. The cells above call what the stored run called, with the same seeds, minibatches, noise and two-member stacking, on the same kind of CPU. (Another machine may round differently over 10,000 steps and land a few points away).
# That one seed is below the stored five seeds' means, by 2.2 points with BC (92.2 ± 3.2%) and
# 1.6 points without (27.6 ± 7.8%), within the spread between seeds both times. One seed cannot tell the VAE with BC from BC alone (92.4 ± 2.7% over the stored seeds). The gap between with
# and without BC, 64 points here and 65 on average, is far larger than that spread, on every
# stored seed as on yours.

# %% [markdown]
# ## The grid, live at this notebook's budget
#
# For each seed, each model is fit once and frozen; the GAN's discriminator is the exception, initialized and trained with its policy, a fresh one for each GAN policy. Both policies that use a model are trained from the same seed, on the same minibatches, and evaluated on the same
# episodes. BC alone is trained from the same seeds. Policies that share a seed and a frozen
# guide are trained together by `stacked_training.train_policies_batched`. It stacks their parameters and gives the same result as training them one by one. The DM rows use the
# same frozen DDPM per seed as the chapter "Ablations" (within one process it is fit once).

# %% tags=["hide-cell", "code-runs"]
live_df, live_meta, source = chapters.live("generative_models", budget)
print(f"{source}: {stats.describe(live_meta)}")
chapters.table(generative_models.table2(live_df)[["guide", "L_BC", "λ", "ours (mean ± std)",
                                          "seeds", "paper (Table 2)"]])

# %% [markdown]
# The collapsed cell above gives the whole grid at the settings this page was executed with. At the default settings it reads the stored results; running them live takes about an hour on 2 cores. A quick check runs the grid at a few hundred steps, whose numbers are not results. It checks that the code still makes its stored reference numbers.
#
# ## Results: five seeds, next to the paper

# %% tags=["hide-input"]
t2_columns = ["guide", "L_BC", "λ", "ours (mean ± std)", "seeds", "paper (Table 2)"]
stored = chapters.show_stored("generative_models", generative_models.table2, t2_columns)
if stored is not None:
    book_df, book_meta, book_t2 = stored

# %% mystnb={"figure": {"caption": "MAZE success rate (%) with each guide, with and without BC, stored runs (10,000 steps each, 5 seeds); black diamonds: the paper's Table 2.", "name": "fig-guides"}} tags=["hide-input"]
if stored is not None:
    ax = plotting.plot_table2(book_t2)
    ax.set_title(f"MAZE, stored runs, {book_df.seed.nunique()} seeds × "
                 f"{book_meta['config']['budget']['eval_episodes']} episodes")
    plt.show()

# %% [markdown]
# Success rate of each guide with BC (blue) and without BC (orange): bars are our means over seeds with their standard deviations. Black diamonds mark the paper's Table 2 (BC alone
# is drawn as "with BC").
#
# ### Which of the paper's orderings we reproduce
#
# Each row is one ordering the paper's Table 2 shows, decided by the book's one rule (the page {doc}`../book/claims`). The runs of the two sides that share a seed (the same demonstrations, initialization and evaluation episodes) give one difference per seed. A paired t interval (SciPy's `ttest_1samp`) puts a 95% interval on their mean. The ordering is *reproduced* when the interval lies above 0, *contradicted* when it lies below
# 0, *inconclusive* otherwise. "DM is the best guide" is one ordering per other guide. The
# column *family-wise* keeps a verdict only where it survives Holm's correction over the
# table's 14 orderings.

# %% tags=["hide-input"]
if stored is not None:
    chapters.show_verdict(generative_models.table2_claims(book_df))

# %% [markdown]
# ### What the stored run shows
#
# Read from the stored run above (5 seeds × 100 episodes):
#
# - **Reproduced:** every guide does better with BC than without it (C6), on every seed, as
#   in the paper, and by more (28 to 91 points here, 21 to 34 in the paper).
# - **DM is the best guide with BC: inconclusive against all three** (C5). All four "with
#   BC" policies land between 92.2% and 93.8%, level with BC alone (92.4 ± 2.7). DM's mean is within one point of each other guide's, and every interval spans 0 (DM against
#   EBM −0.8 [−5.4, +3.8], against VAE +0.8 [−2.5, +4.1], against GAN +0.2 [−6.3, +6.7]). No
#   guide with BC is decidedly above or below BC alone either, so the paper's "BC alone >
#   GAN with BC" is inconclusive too. The paper's BC (79.35%) left room to improve; ours, as
#   in chapter {doc}`03_dbc`, leaves little.
# - **Without BC**, the paper has all four guides near 50% with DM slightly ahead. Ours
#   spread from 3% (EBM) to 65% (GAN), with DM (26%) level with the VAE (28%). DM > EBM is
#   reproduced, DM > VAE inconclusive, and DM > GAN contradicted (−38.4 [−48.4, −28.4]).
#   The next section's measurement matches the two ends: the EBM cannot tell the expert's
#   action from a near miss (a preference below 0.5), and the GAN's discriminator tells them apart best. VAE and DM are close on both counts.
# - **With 3 seeds** (the run this one replaces) two orderings were decided that 5 seeds do
#   not bear out: the EBM with BC was above DM with BC (a contradiction of C5) and above BC
#   alone on every seed. That run was on another CPU (an Intel Xeon, this one an AMD EPYC) and trained BC alone three at a time, not five. So even its seeds 1 to 3 have other numbers here. Its EBM gap of 3 to 7 points was within the spread between seeds.
# - The DM rows use the same frozen DDPMs as the λ = 5 row of chapter {doc}`07_ablations`,
#   but their policies were trained two at a time rather than five at a time. Stacked training drifts apart over 10,000 steps (chapter {doc}`07_ablations` measures it). The
#   few points between the two runs' DM-with-BC means are that kind of noise.

# %% [markdown]
# ## Why a guide helps or fails
#
# A guide can only help if its score ranks the expert's action above other actions *in the
# same state*: that is the signal its gradient follows. We measure that directly. For 2,000
# expert pairs, each model scores the expert's action and a corrupted one in the same state,
# with the same noise. One is a shuffled action: another state's expert action, far off on average. The other is a perturbed one: the expert's action plus Gaussian noise of 0.5 normalized units, a near miss. The number is the share of states where the model prefers the
# expert's action: 0.5 is chance. For the GAN it is the discriminator at the end of the
# "with BC" training.

# %% tags=["hide-input"]
if stored is not None:
    display(chapters.table(generative_models.preference_table(book_df)))

# %% [markdown]
# How to read the two tables together:
#
# - **Without BC**, the guide is the policy's only teacher. A policy is then only as good as the guide's preference among *nearby* actions. A model that tells the expert's action
#   from a shuffled one but not from a perturbed one gives no direction once the policy is
#   roughly right. This is why every guide alone falls far below BC in the paper, and it is
#   what the "perturbed" column measures.
# - **With BC**, $L_\text{BC}$ already pins the policy to the expert's actions on the data, and
#   the guide only adds a correction. A correction that is noisy (a weak preference) costs little. One that is biased (a model preferring the wrong actions) pulls the policy off
#   the expert's actions.
# - **The GAN** is the one guide that chases a moving target: as the policy improves, the
#   discriminator's job gets harder and its gradients change with it. Its preference
#   column, measured against a discriminator that has only ever seen this policy's pairs,
#   shows how much of the expert's structure it retains.
# - **The EBM** trained with InfoNCE against uniform counter-examples learns to reject actions far from the expert's. Its loss $\lvert E(s,\hat a) - E(s,a)\rvert$ then pulls the
#   agent towards *the same energy*, not the same action, which is a weaker constraint.
#
# Compare each guide's "perturbed" preference with its "without BC" success rate above to
# see how far this explanation carries on our data.

# %% [markdown]
# ## The same table under the authors' MAZE protocol
#
# Everything above is on our scripted expert's demonstrations under our MAZE protocol
# (gymnasium-robotics' PointMaze). The experiment `generative_models_authors_protocol` runs
# the same grid, with the same guides, λ, sizes and training, on the authors' `maze.pt` under the authors' MAZE protocol (the rules of D4RL's `maze2d-medium`, chapter {doc}`08_benchmark`). Only the demonstrations and the evaluation change, to those of
# Table 1's MAZE cell. 5 seeds:
#
# ```bash
# python -m dbc_book reproduce generative_models_authors_protocol --budget book --jobs 2   # about 44 minutes on 2 cores
# ```
#

# %% tags=["hide-input"]
stored_ap = chapters.show_stored("generative_models_authors_protocol",
                                 generative_models.table2, t2_columns,
                                 generative_models.table2_claims)
if stored_ap is not None:
    display(chapters.table(generative_models.preference_table(stored_ap.df)))

# %% [markdown]
# What the rule says on this run (5 seeds × 100 episodes, the authors' data and protocol),
# beside the run on our data above:
#
# - **Every guide does better with BC than without it (C6)**: reproduced for all four again,
#   by 21 to 65 points.
# - **With BC, DM is not shown to be the best guide (C5)**: DM with BC (88.2 ± 2.9%) is
#   level with BC alone (89.0 ± 2.8%), with the EBM (−0.8 [−7.2, +5.6]) and with the VAE (−2.6 [−5.7, +0.5]). All three are *inconclusive*. No guide with BC is decidedly above BC alone:
#   the VAE's +1.8 [−0.7, +4.3] is inconclusive too. DM beats the GAN with BC (+28.8 [+23.3, +34.3], *reproduced*). On these data the GAN with BC falls to 59.4 ± 4.3%, far below BC alone, just as the paper's GAN (71.6%) is the lowest of its guides with BC. On our
#   data all four guides with BC were level.
# - **Without BC, DM is not the best guide either**: the EBM (56.2 ± 11.6%) is above DM
#   (27.4 ± 8.6%), *contradicted* (−28.8 [−39.7, −17.9]). DM against the GAN (38.0 ± 6.6%),
#   −10.6 [−24.7, +3.5], is *inconclusive*, and so is DM against the VAE. On our data the EBM without BC reached only 2.8%. Which guide leads without BC changes with the data and
#   the protocol, while the paper's four lie within about 5 points of each other.
# - **The preference table** (the last one above) does not explain the ranking without BC as it did on our data. Here the EBM prefers the expert's action to a near miss in fewer than half of the states (0.44), and still guides best without BC. The GAN's discriminator prefers
#   a shuffled action to the expert's (0.395).
#
# So C6 holds on both data sets, and "DM is the best guide" holds on neither. With the authors' own data and protocol the rule contradicts it once out of six (against the EBM
# without BC) and reproduces it once (against the GAN with BC).
#
#

# %% [markdown]
# ## Summary
#
# - DM, EBM, VAE and GAN guides share one interface in `dbc_lite.guides`: fit on expert
#   pairs, then a loss differentiable in the policy's actions only. The GAN's discriminator
#   alone keeps learning, through the optional `observe` hook of `train_policy`.
# - The tables above put our 5-seed MAZE numbers next to the paper's Table 2 and decide each
#   of its orderings by the book's rule. Every guide improves with BC, as in the paper. With BC, all four guides are level with each other and with BC alone, so "DM is the best guide" is inconclusive there. Without BC, DM beats the EBM but not the GAN.
# - Trained live on this page, the VAE's hinge loss is 0 on almost every step. Without BC the policy gets almost no gradient and stays far from the expert's actions (26% on seed 1, 27.6 ± 7.8% over the stored seeds). With BC it trains almost as BC alone (90%; 92.2 ± 3.2%).
# - How well a model prefers the expert's action to a near miss in the same state is what its gradient can use. It is measured above for every guide.
# - On the authors' `maze.pt` under their MAZE protocol, every guide still improves with BC. But DM is not shown to be the best guide with BC (level with the VAE and the EBM, inconclusive), and without BC it is below the EBM (contradicted).
#
# ## Exercises
#
# 1. **λ for a guide.** Train the "with BC" policy of the guide you trained above with
#    $\lambda$ ten times larger and ten times smaller than `generative_models.GUIDE_LAMBDA[name]`.
#    Which way does the success rate move, and what happens to $L_\text{BC}$ at the end of
#    training?
# 2. **A frozen GAN.** What happens if the GAN's discriminator is *not* trained online, i.e.
#    `observe` is never called? Predict, then check with a guide whose `observe` is removed.
# 3. **Same noise.** `guides.expert_preference` scores the expert's and the corrupted
#    action with the same noise. Why does that matter for the DM's score and not for the
#    VAE's?

# %% [markdown] tags=["solution"]
# :::{dropdown} Solution 1
# For the VAE, hardly at all. The code cell below reuses the VAE fitted above and trains the
# three λ from the same seed in one stacked training, at a tenth of the steps to keep it short.
# In the run this page shows, the success rates are 87%, 85% and 87% for λ = 0.3, 3 and 30,
# within the noise of 100 episodes. The final $L_\text{BC}$ rises only slightly with λ
# (0.358, 0.360, 0.363). The figure of the live run says why. The VAE's hinge is closed on almost every step, so λ multiplies a loss that is 0 most of the time, and even λ = 30 is a
# small pull next to $L_\text{BC}$. Expect a guide whose loss has no hinge to respond more. With the EBM (`name = "EBM"`, a fit of several minutes), a larger λ makes the energy term dominate. It pulls the policy towards actions with the expert's *energy*, which need not be the expert's action, so $L_\text{BC}$ ends higher. A smaller λ leaves BC with a negligible
# correction.
# :::

# %% tags=["solution", "hide-cell"]
# the guide fitted above (the VAE on this page; a frozen one, not the GAN), reused: the
# three λ in one stacked training, at a tenth of the steps to keep this short
short, scales = budget.policy_steps // 10, (0.1, 1.0, 10.0)
pols, hist = train_policies_batched(demos, short, budget.policy_lr,
                                    [Member(seed, s * lam) for s in scales], guide=guide,
                                    progress=False)
final_bc = hist["bc_loss"][-max(1, short // 10):].mean(0)  # the last tenth of the steps
for s, pol, l_bc in zip(scales, pols, final_bc):
    rate = evaluate(pol.act, "maze", budget.eval_episodes, seed=1).success_rate
    print(f"λ={s * lam:g} ({short} steps): success {rate:.1f}%, final L_BC {l_bc:.4f}")

# %% [markdown] tags=["solution"]
# :::{dropdown} Solution 2
# A freshly initialized discriminator that never trains is a random function of $(s, a)$:
# $\text{BCE}(D(s,\hat a), 1)$ then pushes the policy towards whatever actions that random
# function happens to like. With BC, this is a random perturbation of the BC solution;
# without BC, the policy has no information about the expert at all. To check, subclass
# `guides.GANGuide` with an `observe` that does nothing (`train_policy` only tests that the
# method exists), and train both policies with it as in this chapter.
# :::

# %% [markdown] tags=["solution"]
# :::{dropdown} Solution 3
# $L_\text{diff}$ of one pair is a random variable: it depends on the noise ε and the step
# n drawn. Its variance across draws is much larger than the difference between a good and
# a bad action, so comparing two pairs with independent noise would be mostly comparing
# noise. DBC itself uses the same ε and n for $L^\text{agent}$ and $L^\text{expert}$ (Eq. 3-4)
# for the same reason. The VAE's score decodes the posterior mean, which is deterministic,
# so there is no noise to share.
# :::
