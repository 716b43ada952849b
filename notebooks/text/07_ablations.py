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
# # Ablations
#
# DBC {cite}`chen2024dbc` has two knobs of its own. One is the weight $\lambda$ of the diffusion loss in $L_\text{BC} + \lambda L_\text{DM}$ (Eq. 6, the paper's Table 3). The other is the normalization inside $L_\text{DM}$, which subtracts the expert's diffusion loss from the
# agent's (Eq. 5; Section 5.6.2 drops it). This chapter runs both ablations on MAZE with our
# scripted expert's demonstrations and one frozen DDPM {cite}`ho2020ddpm` per seed. Symbols
# follow the {ref}`notation` page. Terms such as *seed*, *protocol* and *the rule* are explained in the {ref}`glossary`.
#
# **What you will learn**
#
# - how to train DBC at several λ at once on one frozen diffusion model, and how its
#   success rate and the share of steps where $L_\text{DM}$ is switched off change with λ,
#   up to λ = 1000;
# - how the success rate of DBC changes with $\lambda \in \{0, 1, 2, 5, 10, 20\}$ over five
#   seeds, next to the paper's Table 3;
# - what the normalization by $L^\text{expert}_\text{diff}$ buys, next to the paper's
#   80.20% (unnormalized) against 86.99% (full DBC);
# - how many policies that share a frozen model are trained at once, and what that saves.
#
# **Run time**: about 3 minutes on one core (3.5 minutes measured on one core of our 2-core machine, beside one other chapter). The diffusion model trains for about a minute and the three policies of the λ grid, stacked in
# one loop, for about two. The 5-seed tables are read from `results/`; running those grids live takes the times recorded in the stored provenance,
# printed below (`python -m dbc_book reproduce lambda --budget book`, then `normalization`).

# %% tags=["hide-input"]
# %matplotlib inline
import inspect

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from IPython.display import Markdown, display

from dbc_book import chapters, plotting, stats
from dbc_lite import experts, guides, stacked_training
from dbc_lite.core.guide import fit_guide
from dbc_book.experiments import ablations, maze
from dbc_book.budget import get_budget
from dbc_lite.evaluation import evaluate

budget = get_budget()

# %% [markdown]
# ## One frozen model, many policies
#
# Both ablations change only the policy's loss, never the diffusion model. So for each seed one DDPM is fit on the demonstrations, frozen, and shared: by the five λ values, by both
# losses of the normalization study, and by the DM rows of the chapter "Which generative
# model?" (`maze.maze_ddpm` fits it from the seed, once per process).
#
# Policies that share a seed and the frozen model see the same initialization, minibatches and diffusion noise, so they can be trained in one loop. `stacked_training.train_policies_batched` stacks their parameters (`torch.func.stack_module_state`), runs them with `vmap`, evaluates
# the diffusion model once on all their actions with the same noise, and steps them with one
# Adam. A test checks that it gives the same policies as `train_policy` one at a time, to
# floating-point rounding (`tests/test_ablations.py`, 30 steps). Over 10,000 steps those
# rounding differences grow, as they would between two machines, so one seed's policy is not bit-identical either way. Compare the λ = 5 row below (stacked) with the full-DBC row
# of the normalization study (one by one, same seeds), which can differ by a few episodes
# per seed. The core of the loop:

# %%
chapters.show_source(stacked_training.train_policies_batched, start="    for step in tqdm",
                     stop="    for k, pol in enumerate")

# %% [markdown]
# `python -m dbc_book benchmark batched-training` prints the speed-up on your machine. On
# a CPU the diffusion model's forward and backward pass on $K$ times the rows costs about $K$
# times as much, so stacking saves mostly the per-step overhead. On a GPU it saves far more.
#
# ## λ: train a grid yourself
#
# The next cells are a small λ study, and you can run them. They take our expert's 100 demonstrations (chapter {doc}`03_dbc`'s data) and fit one diffusion model on them from seed 1, then freeze it. Then they train one policy for each λ in the list `lams`, all from seed 1 and in one stacked loop. Each trains for 10,000 gradient steps at lr 10⁻³ decayed to 0, as in the stored study further down. BC is λ = 0. The values 100 and 1000 lie far beyond the paper's grid of 1 to 20
# (exercise 1), which the stored study covers over five seeds. The progress bars show the
# diffusion model's loss and the steps of the stacked training. Change `lams` and run the cells again. Each λ you add costs about a minute on one core, since on a CPU the stacked
# loop saves little over training the policies one by one (see above).

# %%
demos = experts.collect("maze", 100, seed=0)  # our expert's 100 demonstrations (chapter 3)
seed = 1  # the seed of the diffusion model and of every policy below

# chapter 2's diffusion model of the pairs (s, a): fit once, then frozen
guide = fit_guide(demos, budget.dm_steps, budget.dm_lr, seed=seed, progress=True)

# %%
steps, lr = budget.policy_steps, budget.policy_lr  # 10,000 steps at lr 1e-3
lams = (0.0, 100.0, 1000.0)  # λ = 0 is BC; change the list and rerun

# one policy per λ, all from the same seed: the same initialization, minibatches and
# diffusion noise, trained side by side on the one frozen guide
members = [stacked_training.Member(seed=seed, lam=lam) for lam in lams]
pols, hist = stacked_training.train_policies_batched(demos, steps, lr, members, guide=guide)

# %% mystnb={"figure": {"caption": "Your \u03bb grid (10,000 steps, seed 1): MAZE success rate (%) of each policy of the stacked training above (left) and the share of its steps on which the max of Eq. 5 clipped $L_\\text{DM}$ to 0 (right), against \u03bb on a categorical axis.", "name": "fig-lambda-live"}}
episodes = budget.eval_episodes  # 100 episodes, the same for every λ
success = {lam: evaluate(pol.act, "maze", episodes, seed=seed).success_rate
           for lam, pol in zip(lams, pols)}
dm_zero = (np.asarray(hist["dm_loss"]) == 0).mean(axis=0)  # (steps, K) -> a share per λ
tail = max(1, steps // 20)  # L_BC over the last 5% of the steps
display(chapters.table(pd.DataFrame({
    "success rate (%)": [f"{success[lam]:.1f}" for lam in lams],
    "steps with L_DM = 0": ["— (BC)" if lam == 0 else f"{z:.0%}" for lam, z in zip(lams, dm_zero)],
    "final L_BC": [f"{hist['bc_loss'][-tail:, k].mean():.4f}" for k in range(len(lams))],
}, index=pd.Index([f"{lam:g}" for lam in lams], name="λ"))))

x = np.arange(len(lams))  # a categorical axis: the λ values evenly spaced, in list order
dbc = np.array(lams) > 0
fig, axes = plt.subplots(1, 2, figsize=(10, 3.2))
rates = [success[lam] for lam in lams]
axes[0].plot(x, rates, "o-")
axes[0].set_ylim(max(0, min(rates) - 10), 101)
axes[0].set_ylabel("MAZE success rate (%)")
axes[1].bar(x[dbc], 100 * dm_zero[dbc], color="C1")
axes[1].set_ylim(0, 100)
axes[1].set_ylabel("steps with $L_{DM}$ = 0 (%)")
for ax in axes:
    ax.set_xticks(x, ["0 (BC)" if lam == 0 else f"{lam:g}" for lam in lams])
    ax.set_xlabel("λ (evenly spaced, not to scale)")
fig.suptitle(f"Your run: seed {seed}, {steps:,} steps, {episodes} episodes per λ")
plt.tight_layout()
plt.show()

# %% [markdown]
# Left, the success rate of each policy against λ, on a categorical axis: the λ values are
# evenly spaced in the order of `lams`, not to scale (a log axis could not show λ = 0). In
# the run shown here BC succeeds in 94% of the 100 episodes, DBC at λ = 100 in 98% and at λ = 1000 in 99%. Two hundred times the paper's weight does not hurt on this seed. Right,
# the share of steps on which the max in Eq. 5 clipped $L_\text{DM}$ to 0 (BC has no
# $L_\text{DM}$): 43% at both λ. The last column of the table shows what the large λ cost. The final $L_\text{BC}$ is 0.076 for BC, 0.160 at λ = 100 and 0.174 at λ = 1000. So the policies moved away from the expert's actions on the training pairs, and still succeed as
# often or more.

# %% tags=["hide-input"]
stored_grid = chapters.stored("lambda", quiet=True)
if stored_grid is not None:
    grid_df, grid_meta = stored_grid
    key = {lam: ("BC", "λ=0") if lam == 0 else ("DBC", f"λ={lam:g}") for lam in lams}
    label = {lam: "BC" if lam == 0 else f"λ = {lam:g}" for lam in lams}
    present = set(zip(grid_df.method, grid_df.variant))
    shared = [lam for lam in lams if key[lam] in present]
    if shared:
        chapters.your_run_and_stored(
            {label[lam]: success[lam] for lam in shared}, grid_df,
            {label[lam]: key[lam] for lam in shared},
            f"seed {seed}, {steps:,} steps, {episodes} episodes; the stored runs trained "
            f"{grid_meta['config']['budget']['policy_steps']:,} steps")
        rates_by_seed = grid_df[grid_df.metric == "success_rate"].pivot_table(
            index=["method", "variant"], columns="seed", values="value")
        says = []
        for lam in shared:
            theirs = rates_by_seed.loc[key[lam]]
            low, high = theirs.min(), theirs.max()
            where = ("inside" if low <= success[lam] <= high else
                     "below" if success[lam] < low else "above")
            says.append(f"{label[lam]}: yours {success[lam]:.1f}%, stored seed {seed} "
                        f"{theirs.get(seed, np.nan):.1f}%, {where} the stored seeds' range "
                        f"{low:.0f} to {high:.0f}%")
        display(Markdown("; ".join(says) + "."))
    others = [label[lam] for lam in lams if lam not in shared]
    if others:
        stored_lams = sorted({float(v.split("=")[1]) for v in grid_df.variant})
        display(Markdown(f"Not in the stored study (λ ∈ "
                         f"{{{', '.join(f'{lam:g}' for lam in stored_lams)}}}): "
                         f"{', '.join(others)}."))

# %% [markdown]
# Your run is one seed; the lines above set it beside the stored study's five. Its BC is the
# stored seed 1's BC to the episode (94.0%: the same data, initialization and minibatches). It is 1.6 points above the five seeds' mean of 92.4 ± 2.7%, inside their range of 89 to 96%.
# λ = 100 and 1000 have no stored rows. Where the live seed differs from the stored seeds is in how high it goes. 98 and 99% lie above the mean of every stored λ (96.4% at most, at λ = 20). They are not above every stored seed, though (λ = 10 reaches 99% on one seed, λ = 20 98%
# on three, seed 1 among them). One seed cannot tell whether λ = 100 or 1000 beats λ = 20
# or BC: the stored seeds spread by 2 to 4 points around their means, as much as these
# gaps. What it does show is that a very large λ need not cost success.
#
#
# ## λ: the stored study's own code

# %% tags=["hide-cell", "code-runs"]
live_df, live_meta, source = chapters.live("lambda", budget)
print(f"{source}: {stats.describe(live_meta)}")
chapters.table(ablations.lambda_table(live_df)[["λ", "ours (mean ± std)", "seeds", "paper"]])

# %% [markdown]
# The collapsed cell above runs the stored study's own code (`ablations.run_lambda`). In a quick check it trains the whole grid for a few hundred steps and checks its numbers against a stored reference. At the default settings it reads the stored five-seed
# results, set beside the paper's below.
#
# ## λ: five seeds, next to the paper

# %% mystnb={"figure": {"caption": "MAZE success rate (%) of DBC against \u03bb, stored runs (10,000 steps each), mean \u00b1 std over 5 seeds; black diamonds: the paper's Table 3.", "name": "fig-lambda"}} tags=["hide-input"]
lam_columns = ["λ", "ours (mean ± std)", "seeds", "paper"]
stored_lam = chapters.show_stored("lambda", ablations.lambda_table, lam_columns)
if stored_lam is not None:
    lam_df, lam_meta, lam_table = stored_lam
    ax = plotting.plot_lambda_curve(lam_table)
    ax.set_title(f"MAZE, stored runs, {lam_df.seed.nunique()} seeds × "
                 f"{lam_meta['config']['budget']['eval_episodes']} episodes")
    plt.show()

# %% [markdown]
# Success rate against $\lambda$ (the λ values evenly spaced, not to scale; $\lambda = 0$ is BC). We show our mean over seeds with its standard deviation, and the paper's Table 3 (with Table 1's BC at $\lambda = 0$) as
# black diamonds.
#
# ### Which of the paper's orderings we reproduce
#
# Each row is one ordering of Table 3, decided by the book's one rule (the page {doc}`../book/claims`). The policies of two λ that share a seed also share their diffusion model, initialization, minibatches and evaluation episodes. So each seed gives one paired difference. A paired t interval (SciPy's `ttest_1samp`) puts a 95% interval on their mean. The ordering is *reproduced* when the interval lies above 0, *contradicted* when it
# lies below 0, *inconclusive* otherwise. "λ = 5 is the best λ" is one ordering per other λ. It holds only if λ = 5 beats each of them. The column *family-wise* keeps a verdict only
# where it survives Holm's correction over the table's rows. Holm's correction makes each test stricter when many tests are made at once, so that the chance of even one false verdict among them stays at most 5% (see {ref}`glossary`).

# %% tags=["hide-input"]
if stored_lam is not None:
    chapters.show_verdict(ablations.lambda_claims(lam_df))

# %% [markdown]
# What the rule says on the stored run (5 seeds × 100 episodes):
#
# - **DBC > BC** is reproduced at λ = 20 only (+4.0 points [+0.4, +7.6]), and it does not
#   survive Holm's correction over the study's 9 comparisons. It is inconclusive at
#   λ = 10 (+3.2 [−1.6, +8.0]) and at λ = 1, 2 and the paper's λ = 5 (+0.4, +0.4 and +0.8
#   points, each interval about ±5 points around it).
# - **λ = 5 is the best λ** is not borne out: every one of its four orderings is
#   inconclusive with 5 seeds. Against λ = 1 and 2 the mean differences are +0.4 points. Against λ = 10 and 20 they are −2.4 and −3.2, intervals reaching above 0 (to +3.6 and
#   +3.3). If our runs point to a best λ, it is a larger one.
# - The paper's curve is flat: every $\lambda$ from 1 to 20 lies within about two points of
#   the others, well inside one standard deviation. Ours rises from BC's 92.4% to 96.4% at
#   λ = 20, and the spread between seeds (2 to 4 points) is as large as most differences
#   between two λ. $L_\text{DM}$ is zero whenever the policy's pairs are already as good as
#   the expert's on a batch (the max in Eq. 5). So a larger $\lambda$ scales a correction that is often switched off. This is one reason the curve is flat in the paper.

# %% [markdown]
# ### The same grid under the authors' MAZE protocol
#
# The run above trains on our scripted expert's demonstrations and evaluates under our MAZE
# rules (gymnasium-robotics' PointMaze). Its only decided gain, at λ = 20, could belong to
# those rules rather than to DBC. The experiment `lambda_authors_protocol` reruns the grid, with the authors' own λ = 30 added. It runs on the authors' `maze.pt` under the authors' MAZE protocol (the rules of D4RL's `maze2d-medium`, chapter {doc}`08_benchmark`). It trains BC (λ = 0) and DBC at each λ, with the book's DDPM fit once per seed. Every policy of a seed is trained stacked on it, with the same initialization, minibatches and evaluation episodes; 5 seeds:
#
# ```bash
# python -m dbc_book reproduce lambda_authors_protocol --budget book --jobs 2   # about 26 minutes on 2 cores
# ```

# %% tags=["hide-input"]
stored_lap = chapters.show_stored("lambda_authors_protocol", ablations.lambda_table,
                                  lam_columns, ablations.lambda_claims)

# %% [markdown]
# What the rule says on this run (5 seeds × 100 episodes, the authors' data and protocol,
# where BC succeeds in 89.0 ± 1.9% of the episodes):
#
# - **The gain at λ = 20 does not carry over**: −0.2 points [−4.3, +3.9], *inconclusive*;
#   λ = 10 is inconclusive again (+0.2 [−3.0, +3.4]).
# - **At the paper's λ = 5 DBC is below BC**: −2.4 [−4.5, −0.3], *contradicted*, as in
#   Table 1's MAZE cell (−1.6 [−3.0, −0.2], chapter {doc}`08_benchmark`). Neither survives
#   Holm's correction over its study's comparisons (11 here, 12 in Table 1).
# - **The authors' λ = 30** is inconclusive against BC (−0.8 [−7.2, +5.6]) and against
#   λ = 5 (λ = 5 − λ = 30: −1.6 [−8.1, +4.9]). Nothing here says their λ is better or worse
#   than the book's.
# - **At λ = 1 DBC leads BC, but not decidedly**: +3.4 [−1.2, +8.0], *inconclusive*. Yet
#   "λ = 5 is the best λ" is *contradicted* against λ = 1 (−5.8 [−10.5, −1.1]); it does
#   not survive Holm's correction over the study's 11 comparisons. Under our protocol above
#   λ = 1 was no better than BC (+0.4 [−4.6, +5.4]): a lead for more seeds, not a finding.
#
# So no λ gives DBC a decided gain under the authors' protocol, nor one that holds under both. The λ at which DBC looks best moves with the data and the protocol. The spread between
# seeds (2 to 4 points) is as large as the differences between λ (1.9 to 4.4 points).

# %% [markdown]
# ## Normalization: $L_\text{DM}$ against $L^\text{agent}_\text{diff}$ alone
#
# The unnormalized variant replaces Eq. 5 by $L^\text{agent}_\text{diff}$, the same frozen
# model's loss on the agent's pair without the expert's subtracted. Both use $\lambda = 5$,
# the same seed, minibatches and noise, and the same DDPM:

# %%
chapters.show_source(guides.dm_loss, start="    x_agent = torch.cat")

# %% tags=["hide-cell", "code-runs"]
live_n_df, live_n_meta, source = chapters.live("normalization", budget)
print(f"{source}: {stats.describe(live_n_meta)}")
n_columns = ["method", "variant", "success rate (%, mean ± std)", "final L_BC (mean ± std)",
             "seeds", "paper"]
chapters.table(ablations.normalization_table(live_n_df)[n_columns])

# %% mystnb={"figure": {"caption": "DBC with the normalized loss $L_\\text{DM}$ against $L_\\text{agent}$ alone: MAZE success rate (%), stored runs (10,000 steps each), mean \u00b1 std over 5 seeds; black diamonds: the paper.", "name": "fig-normalization"}} tags=["hide-input"]
stored_n = chapters.show_stored("normalization", ablations.normalization_table, n_columns)
if stored_n is not None:
    n_df, n_meta, n_table = stored_n
    fig, ax = plt.subplots(figsize=(5, 3.5))
    x = np.arange(len(n_table))
    ax.bar(x, n_table["mean"], yerr=n_table["std"].fillna(0), capsize=4, alpha=0.8,
           label="ours (mean ± std over seeds)")
    ax.plot(x, n_table["paper"], "kD", label="paper")
    ax.set_xticks(x, ["$L_{DM}$ (Eq. 5)", "$L^{agent}_{diff}$ alone"])
    ax.set_xlabel("DBC's guide loss, λ = 5")
    ax.set_ylabel("MAZE success rate (%)")
    ax.set_ylim(0, 105)
    ax.legend(loc="lower right")
    plt.show()
    chapters.show_verdict(ablations.normalization_claims(n_df))

# %% [markdown]
# Success rate of DBC with the normalized and the unnormalized loss: bars are our means over seeds with their standard deviations. Black diamonds mark the paper's numbers (Section 5.6.2 and Table 1).
#
# Why the normalization should matter: $L^\text{agent}_\text{diff}$ alone is large in states that are hard to denoise whatever the action. Its gradient then pushes the action
# towards whatever the model denoises most easily in that state, even when the policy
# already matches the expert. Subtracting $L^\text{expert}_\text{diff}$ (same noise, same
# step) removes what the state contributes, and the max stops the push once the agent's pair
# is as good as the expert's. The final $L_\text{BC}$ column shows how much each loss pulls
# the policy away from the expert's actions on the training data.
#
# By the book's rule the paper's ordering, full DBC above DBC with
# $L^\text{agent}_\text{diff}$ alone, is **inconclusive with 5 seeds**. It is 94.0 ± 2.5% against 94.2 ± 0.8%, a mean paired difference of −0.2 points [−2.9, +2.5]. Full DBC is
# ahead on three seeds by one point each, level on one and behind on one by four. The
# paper's gap of 6.8 points (86.99% against 80.20%) would have shown: every per-seed
# difference we measured is smaller than that. What does differ on every seed is the final
# $L_\text{BC}$, 0.114 ± 0.002 with the unnormalized loss against 0.096 ± 0.002. This is the pull away from the expert's actions described above, too small here to cost episodes.

# %% [markdown]
# ### The same comparison under the authors' MAZE protocol
#
# That run, like the λ study's first, is on our expert's data under our MAZE protocol. The experiment `normalization_authors_protocol` repeats it on the authors' `maze.pt` under the authors' MAZE protocol (chapter {doc}`08_benchmark`). It uses the settings of Table 1's MAZE cell: the book's DDPM fit once per seed, λ = 5, and both policies trained from the same
# seed on that one frozen model, 5 seeds:
#
# ```bash
# python -m dbc_book reproduce normalization_authors_protocol --budget book --jobs 2   # about 7 minutes on 2 cores
# ```

# %% tags=["hide-input"]
stored_na = chapters.show_stored("normalization_authors_protocol",
                                 ablations.normalization_table, n_columns,
                                 ablations.normalization_claims)

# %% [markdown]
# What the rule says on this run (5 seeds × 100 episodes): the paper's ordering is again
# **inconclusive**. DBC with Eq. 5 succeeds in 87.4 ± 2.2% of the episodes, close to the paper's 86.99%. DBC with $L^\text{agent}_\text{diff}$ alone succeeds in 88.6 ± 2.1%, far above the paper's 80.20%. That is a mean paired difference of −1.2 points [−5.2, +2.8], per seed
# +1, −3, +1, +1 and −6. The unnormalized loss stays level with BC on these data (89.0 ±
# 1.9% in the λ study above). The final $L_\text{BC}$ is higher with the unnormalized loss
# on every seed, as under our protocol, by 0.006 to 0.009 (0.3135 ± 0.0026 against 0.3065 ± 0.0024). Its pull away from the expert's actions is there, and again too small to cost
# episodes. Under neither rule does the normalization show the paper's gain of 6.8 points.
#
# ## Summary
#
# - One frozen DDPM per seed serves every λ and both losses. Policies that share it are
#   trained together with the same result as one at a time.
# - The tables above put our 5-seed MAZE results next to the paper's Table 3 and Section
#   5.6.2 and decide each of the paper's orderings by the book's rule. On our expert's data and rules DBC beats BC at λ = 20 only, and not after Holm's correction over the study's 9 comparisons. The paper's λ = 5 is not shown to beat BC, nor any other λ. The normalization's gain does not show (inconclusive, −0.2 points).
# - Under the authors' data and MAZE protocol the gain at λ = 20 vanishes and no λ
#   decidedly beats BC (λ = 1 leads by +3.4, inconclusive). DBC at λ = 5 is below BC
#   (−2.4 points, contradicted; it does not survive Holm's correction over the study's 11
#   comparisons), and the authors' λ = 30 is inconclusive. No λ helps under both rules.
# - The normalization's gain does not show under the authors' data and protocol either:
#   −1.2 points [−5.2, +2.8], inconclusive, with the unnormalized loss level with BC there.
#
# ## Exercises
#
# 1. **λ beyond the paper's grid.** The grid you trained above includes $\lambda = 100$ and
#    $\lambda = 1000$, on one frozen model. Where does the success rate start to fall, and
#    why does a large $\lambda$ hurt less than one might expect?
# 2. **How often is $L_\text{DM}$ switched off?** Use the `dm_loss` history of that training
#    to find the share of steps where $L_\text{DM}$ is exactly 0, for each λ, early and late
#    in the training. What does this say about the flatness of the λ curve?
# 3. **Batched or not.** Check yourself that `stacked_training.train_policies_batched` and
#    `policy.train_policy` give the same policy for one seed and λ = 5, for a few steps.

# %% [markdown] tags=["solution"]
# :::{dropdown} Solution 1
# With a very large λ, $L_\text{DM}$ dominates the gradient whenever it is positive. But the max in Eq. 5 switches it off on batches where the policy is already as good as the expert, and there $L_\text{BC}$ alone acts. The gradient is also clipped at 0.5, and Adam
# normalizes the step size, so a λ a thousand times larger does not make steps a thousand
# times larger. The success rate therefore degrades slowly. The cell below reads the grid
# trained above (λ = 100 and 1000 are in `lams`; put them back if you removed them).
# In the run shown here the success rate does not fall at all. It is 98% at λ = 100 and 99% at λ = 1000, against 94% for BC on the same seed and 92.8 to 96.4% for the stored λ from 1
# to 20 (means over five seeds). What a large λ changes is the fit to the expert's actions:
# the final $L_\text{BC}$ is about twice BC's. To see the success rate fall, go further
# (add 10⁴ or 10⁵ to `lams`), and train more seeds before calling a difference of a few
# points.
# :::

# %% tags=["solution", "hide-cell"]
for k, lam in enumerate(lams):  # the grid trained above
    print(f"λ = {lam:>6g}: success {success[lam]:5.1f}% (seed {seed}, {episodes} episodes), "
          f"final L_BC {hist['bc_loss'][-tail:, k].mean():.4f}")
if stored_lam is not None:  # the stored study, λ from 0 to 20, mean over its seeds
    print("stored:", ", ".join(f"λ = {lam:g} {m:.1f}%" for lam, m in
                               zip(lam_table["λ"], lam_table["mean"])))

# %% [markdown] tags=["solution"]
# :::{dropdown} Solution 2
# The training's history holds each policy's $L_\text{DM}$ at every step, one column per λ. The share of zeros is the share of steps where the max clipped the loss.
# In the run shown here $L_\text{DM}$ is 0 on 43% of the steps at both λ = 100 and 1000. It is about a quarter in the first tenth of the training and half in the last, as the policy's
# pairs become as good as the expert's on more batches. The share hardly depends on λ, so a
# larger λ scales how hard the term pushes on the other half of the steps, not how often it acts. With the gradient clipped at 0.5 and Adam's normalized steps, even that push is
# bounded. This is one reason the λ curve is flat.
# :::

# %% tags=["solution", "hide-cell"]
zero = np.asarray(hist["dm_loss"]) == 0  # (steps, K): True where the max of Eq. 5 clipped
tenth = max(1, steps // 10)
for k, lam in enumerate(lams):
    if lam > 0:  # BC computes no L_DM
        print(f"λ = {lam:>6g}: L_DM = 0 on {zero[:, k].mean():4.0%} of the steps "
              f"(first tenth {zero[:tenth, k].mean():4.0%}, last tenth "
              f"{zero[-tenth:, k].mean():4.0%}); success {success[lam]:.1f}%")

# %% [markdown] tags=["solution"]
# :::{dropdown} Solution 3
# `tests/test_ablations.py::test_batched_training_equals_one_by_one` does exactly this:
# train both ways with the same seed and compare parameters with `torch.testing.assert_close`. They agree to floating-point rounding, because the stacked
# loop draws the same minibatches and noise from a generator seeded like `train_policy`'s.
# :::
