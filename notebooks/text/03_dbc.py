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
# # DBC: behavioral cloning plus a diffusion-model loss
#
# BC models the conditional $p(a \mid s)$ and nothing else; the diffusion model of the
# previous chapter models the joint $p(s, a)$. Diffusion Model-Augmented Behavioral Cloning
# (DBC) {cite}`chen2024dbc` trains one deterministic policy with both. It adds to the BC loss a loss from the frozen diffusion model, which pushes the policy's state-action pairs towards
# the ones the model finds expert-like.
#
# **What you will learn**
#
# - the DBC objective, Eq. 1-6 of the paper, next to the code that implements them;
# - how to train and evaluate BC and DBC on MAZE, and how fast each runs;
# - what we measure against the paper's 79.35% (BC) and 86.99% (DBC), on our expert data
#   and on the authors' published demonstrations;
# - how to tell whether DBC beats BC at all: ten paired seeds, and the same pair trained
#   two and four times longer.
#
# **Run time**: about 4 minutes on one core (3.7 minutes measured on one core of our 2-core machine, beside one other chapter). The diffusion model and three policies (BC, DBC and the exercise's unnormalized DBC) train for
# about a minute each. The tables
# of 3 and 10 seeds are read from `results/` (the page {doc}`../book/run_it_yourself` gives
# the commands that make them and their times). Symbols: {ref}`notation`. Terms such as *seed*, *protocol* and *the rule* are explained in the {ref}`glossary`.

# %% tags=["hide-input"]
# %matplotlib inline
import tempfile
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
from IPython.display import Markdown, display

from dbc_book import chapters, paper_numbers, plotting, stats
from dbc_lite import data, envs, evaluation, experts, guides
from dbc_lite.core import policy
from dbc_lite.core.guide import dm_loss, fit_guide
from dbc_lite.task_settings import MAZE
from dbc_book.experiments import authors_settings, differences, maze, paired_studies
from dbc_book.budget import get_budget

budget = get_budget()  # the default settings: 10,000 steps (a quick check sets a few hundred)

# %% [markdown]
# ## The objective
#
# With the policy's action $\hat a = \pi(s)$ and the expert's $a$:
#
# $$L_\text{BC} = \lVert \hat a - a \rVert^2 \qquad \text{(Eq. 1)}$$
#
# The frozen DDPM $\phi$ scores both pairs with the same noise $\epsilon$ and step $n$:
#
# $$L^\text{agent}_\text{diff} = L_\text{diff}(s, \hat a, \phi), \qquad
# L^\text{expert}_\text{diff} = L_\text{diff}(s, a, \phi) \qquad \text{(Eq. 3, 4)}$$
#
# $L^\text{agent}_\text{diff}$ alone would also depend on how hard the state is to model, so
# DBC subtracts the expert's loss, and stops pushing once the agent's pair is as good as the
# expert's:
#
# $$L_\text{DM} = \max\big(L^\text{agent}_\text{diff} - L^\text{expert}_\text{diff},\; 0\big)
# \qquad \text{(Eq. 5)}$$
#
# $$L_\text{total} = L_\text{BC} + \lambda\, L_\text{DM} \qquad \text{(Eq. 6)}$$
#
# Only the policy is optimized. Here is the code. `L_expert` is computed without a graph because it does not depend on the policy. The max is taken once on the batch means,
# as in the authors' implementation.

# %% [markdown]
# :::{admonition} DBC in one box
# :class: tip
#
# **Key equations.** A diffusion model $\phi$ is fit once on the expert's pairs
# $x = [s, a]$ and frozen. Its loss on a pair, for a step $n$ drawn uniformly from
# $\{0, \dots, T - 1\}$ and noise $\epsilon \sim \mathcal N(0, I)$, is
#
# $$L_\text{diff}(s, a) = \big\lVert \epsilon - \epsilon_\phi\big(\sqrt{\bar\alpha_n}\, x
# + \sqrt{1 - \bar\alpha_n}\, \epsilon,\ n\big) \big\rVert^2 .$$
#
# The policy $\pi_\theta$ then minimizes, with $\hat a = \pi_\theta(s)$,
#
# $$L_\text{total} = \lVert \hat a - a \rVert^2 + \lambda \max\big(L_\text{diff}(s, \hat a)
# - L_\text{diff}(s, a),\ 0\big).$$
#
# **Pseudocode.**
#
# ```text
# input: pairs D = {(s, a)}, weight λ, steps K
# 1. fit the diffusion model φ on D (Eq. 2), freeze it
# 2. initialize the policy π_θ
# 3. repeat K times:
#      draw a minibatch (s, a) from D
#      â ← π_θ(s)
#      draw steps n and noise ε, shared by both pairs
#      L_BC ← mean ‖â − a‖²                    (Eq. 1)
#      L_DM ← max(L_diff(s, â) − L_diff(s, a), 0)
#                                           (Eq. 3-5)
#      θ ← Adam step on L_BC + λ·L_DM          (Eq. 6)
#        (gradient clipped at 0.5, rate decayed to 0)
# 4. return π_θ: it acts without the diffusion model
# ```
#
# `λ = 0` is BC. The code of each line is below: `bc_loss`, `dm_loss` and
# `policy.train_policy`.
# :::
#

# %%
chapters.show_source(policy.bc_loss)
print()
chapters.show_source(dm_loss)

# %% [markdown]
# `policy.train_policy` adds them up, one minibatch at a time (an excerpt):
#
# ```python
# a_hat = policy(s)
# l_bc = bc_loss(a_hat, a)
# l_dm = guide.loss(s, a_hat, a, generator=g) if use_guide else torch.zeros(())
# total = (l_bc if bc else 0.0) + lam * l_dm
# ```
#
# ## BC and DBC on our demonstrations
#
# The next cells are the whole experiment, and you can run them. They collect the expert's demonstrations, and fit one diffusion model on them and freeze it. Then they train BC (`lam=0`)
# and DBC (`lam=5`, the paper's best value in Table 3) from the same seed, and evaluate both on the same episodes. (A seed fixes every random choice of a run: the data, the initialization, the minibatches and the evaluation episodes.) Each training call shows a progress bar with its losses; on one
# core the three take about two minutes together. Change `lam`, `steps` or `seed`
# and run them again.

# %%
demos = experts.collect("maze", 100, seed=0)  # our expert's demonstrations
steps, lr, seed = budget.policy_steps, budget.policy_lr, 1  # 10,000 at 1e-3

# chapter 2's diffusion model of the pairs (s, a): fit once, then frozen
guide = fit_guide(demos, steps=steps, lr=lr, seed=seed, progress=True)

# %%
bc_policy, bc_history = policy.train_policy(
    demos, steps, lr, lam=0.0, seed=seed)  # BC: L_BC alone
dbc_policy, dbc_history = policy.train_policy(
    demos, steps, lr, guide=guide, lam=MAZE.lam, seed=seed)  # DBC: L_BC + 5 L_DM


# %% mystnb={"figure": {"caption": "Training losses of BC and DBC (\u03bb = 5) in the run above (10,000 steps each, seed 1): $L_\\text{BC}$ of both (left), $L_\\text{DM}$ of DBC (right).", "name": "fig-dbc-losses"}}
def smooth(x):
    w = max(1, len(x) // 50)
    return np.convolve(x, np.ones(w) / w, mode="valid")

fig, axes = plt.subplots(1, 2, figsize=(10, 3.2))
axes[0].plot(smooth(bc_history["bc_loss"]), label="BC")
axes[0].plot(smooth(dbc_history["bc_loss"]), label="DBC")
axes[0].set_ylabel("$L_{BC}$")
axes[1].plot(smooth(dbc_history["dm_loss"]), color="C1")
axes[1].set_ylabel("$L_{DM}$ of DBC")
for ax in axes:
    ax.set_xlabel("gradient step")
    ax.set_yscale("log")
axes[0].legend()
plt.tight_layout()
plt.show()
clipped = np.mean(np.asarray(dbc_history["dm_loss"]) == 0)
print(f"L_DM was 0 (clipped by the max of Eq. 5) on {clipped:.0%} "
      "of DBC's steps")

# %% [markdown]
# $L_\text{DM}$ is small from the start, less than a fiftieth of $L_\text{BC}$, since a policy that imitates the expert well already produces expert-like pairs. On the share of
# steps printed above the max in Eq. 5 clips it to zero. It acts as a correction on top of
# BC rather than a second objective of the same size; with it, $L_\text{BC}$ ends a little
# higher than BC's own.

# %%
episodes = budget.eval_episodes  # 100 episodes, the same for both
results = {}
for name, pol in [("BC", bc_policy), ("DBC (λ=5)", dbc_policy)]:
    results[name] = evaluation.evaluate(pol.act, "maze", episodes, seed=1)
display(chapters.table(pd.DataFrame({
    "success rate (%)": {k: r.success_rate for k, r in results.items()},
    "episodes per second":
        {k: r.episodes_per_second for k, r in results.items()},
    "mean episode length (steps)":
        {k: r.lengths.mean() for k, r in results.items()},
}).round(1).rename_axis("method")))

# %% tags=["hide-input"]
stored = chapters.stored("maze", quiet=True)
if stored is not None:
    book_df, book_meta = stored
    chapters.your_run_and_stored(
        {"BC": results["BC"].success_rate, "DBC (λ = 5)": results["DBC (λ=5)"].success_rate},
        book_df, {"BC": ("BC", "ours data"), "DBC (λ = 5)": ("DBC", "ours data, λ=5")},
        f"seed {seed}, {episodes} episodes")

# %% [markdown]
# Your run is one seed evaluated on 100 episodes; the line above sets it beside the stored
# runs of the same cells at three seeds (the table further down). Both policies are the same
# network, so they evaluate at the same speed: DBC's diffusion model is used in training
# only. (The paper reports 30.79 episodes per second for DBC on a GPU; our evaluation steps
# all episodes together on the CPU.)

# %% [markdown]
# A trained policy can be kept. `save` writes its network, its normalizers and a small
# manifest (kind, task, sizes, library version) to one file, and `Policy.load` refuses a file
# of another kind or task. The reloaded policy acts exactly as the one saved:

# %% tags=["hide-input"]
path = dbc_policy.save(Path(tempfile.mkdtemp()) / "dbc_maze.pt", task="maze")
loaded = policy.Policy.load(path, task="maze")  # the network, its normalizers, a manifest
again = evaluation.evaluate(loaded.act, "maze", episodes, seed=1)
print(f"saved and loaded {path.name}: success {again.success_rate:.1f}% on the same "
      f"{episodes} episodes (before saving: {results['DBC (λ=5)'].success_rate:.1f}%)")

# %% [markdown]
# ## The authors' demonstrations
#
# The authors published their MAZE data (`maze.pt`, 100 episodes, 18,525 pairs, recorded in
# D4RL's `maze2d-medium` {cite}`fu2020d4rl`). `data.load_official("maze")` checks its sha256
# and converts D4RL's frame, where cell (row $i$, column $j$) is centred at $(i, j)$, to
# PointMaze's: $x = y_\text{D4RL} - 3.5$, $y = 3.5 - x_\text{D4RL}$, with velocities, goals
# and actions rotated the same way. The dynamics are the same point mass, so a policy
# trained on their data runs in our MAZE.

# %% mystnb={"figure": {"caption": "The authors' MAZE demonstrations in PointMaze's frame (left) beside our expert's (right); positions in metres.", "name": "fig-authors-data"}}
authors = data.load_official("maze")
print(f"authors' data: {authors.n_episodes} episodes, {len(authors)} pairs")
fig, axes = plt.subplots(1, 2, figsize=(10, 5))
plotting.plot_trajectories(envs.MEDIUM_MAZE, [o for o, _ in authors.episodes()], ax=axes[0],
                           alpha=0.3, color="C1")
axes[0].set_title("the authors' demonstrations, in PointMaze's frame (x, y in m)")
plotting.plot_trajectories(envs.MEDIUM_MAZE, [o for o, _ in demos.episodes()], ax=axes[1],
                           alpha=0.3)
axes[1].set_title("our expert's demonstrations")
plt.show()

# %% [markdown]
# The two data sets cover the same corridors, which confirms the frame conversion. The
# authors' episodes are longer: 185 steps on average, against 118 for our expert's 100 episodes.
#
# ## Results: three seeds, next to the paper
#
# `python -m dbc_book reproduce maze --budget book` trains one diffusion model for each data source (ours and the authors') and each seed 1, 2, 3. It then trains BC, DBC with $\lambda = 5$
# (the paper's best, Table 3) and DBC with $\lambda = 30$ (the value in the authors'
# configuration files), each evaluated on 100 episodes. Below is the stored table.

# %% tags=["hide-input"]
stored = chapters.stored("maze")  # with its provenance line
if stored is not None:
    display(chapters.table(chapters.maze_table(book_df)))

# %% mystnb={"figure": {"caption": "MAZE success rate (%) of the stored runs (10,000 steps each), mean \u00b1 std over 3 seeds; black diamonds: the paper.", "name": "fig-maze-bars"}} tags=["hide-input"]
if stored is not None:
    s = stats.summarize(book_df)
    s["label"] = s["method"] + ", " + s["variant"]
    s["paper"] = s["method"].map(paper_numbers.maze_paper_value)
    ax = plotting.plot_result_bars(s)
    ax.set_ylim(0, 105)
    ax.set_title("MAZE success rate, stored runs, 3 seeds × 100 episodes")
    plt.show()
    # the 95% t interval of the mean success over the seeds (stats.success_ci)
    ci = pd.DataFrame(
        [(m, v, "[{:.1f}, {:.1f}]".format(*stats.success_ci(book_df, m, v)))
         for m, v in zip(s["method"], s["variant"])],
        columns=["method", "variant", "mean success, 95% interval over seeds"])
    display(chapters.table(ci))

# %% [markdown]
# Black diamonds are the paper's numbers; bars are our means over 3 seeds with their
# standard deviations. The table gives each configuration's 95% t interval of its mean success rate over the 3 seeds. It says how precisely that mean is measured, not whether
# two of them differ.
#
# ### Is DBC better than BC? The verdict by the book's rule
#
# Whether DBC beats BC is decided by one rule, the same in every chapter and on the page {doc}`../book/claims` (`stats.decide`). We call it *the rule*. The runs of DBC and BC that share a seed (the same demonstrations, diffusion model and evaluation episodes) give one difference per seed. A paired t interval (SciPy's `ttest_1samp`) puts a 95% interval on their mean: the *paired interval*. The claim is
# *reproduced* when the interval lies above 0, *contradicted* when it lies below 0,
# *inconclusive* otherwise. With three seeds the t quantile is 4.3, so only a large, steady
# difference is decided. The column *family-wise* keeps a verdict only where it survives Holm's correction over the table's rows. That correction makes each test stricter when a table makes several at once, so that the chance of even one false verdict in the table stays at most 5%.

# %% tags=["hide-input"]
if stored is not None:
    chapters.show_verdict(maze.maze_claims(book_df))

# %% [markdown]
# ### Where we agree with the paper, and where we do not
#
# What the stored full-budget table (3 seeds × 100 episodes, 10,000 gradient steps) shows,
# as measured on 13 December 2026:
#
# - **DBC > BC on MAZE is inconclusive with 3 seeds**, on either data set. On our expert's
#   data, BC reaches 94.0 ± 1.0% and DBC with λ = 5 reaches 94.3 ± 1.5%: the paired
#   difference is +0.3 points, with a 95% interval of [−5.4, +6.1]. On the authors' data,
#   94.0 ± 2.6% and 93.7 ± 0.6%: −0.3, interval [−6.6, +5.9]. Three seeds cannot tell a
#   difference this small from zero; the paper reports 79.35 ± 5.05% for BC and
#   86.99 ± 2.84% for DBC, a gain of 7.6 points.
# - **Our BC is much stronger than the paper's**, on our data and on theirs: 94% against
#   79%. So the paper's MAZE is a harder test for BC than ours, and the room DBC had to
#   improve on is mostly absent here. There are two candidate reasons. The paper evaluates in D4RL's `maze2d-medium` (400 steps, success within 0.5, start and goal noise ±0.1, and a ball drawn 0.2 off its joint). We evaluate in gymnasium-robotics' `PointMaze_Medium-v3` (600 steps, success within 0.45, start and goal cells drawn uniformly). And our budget trains 10,000
#   steps with a learning rate of 10⁻³, the authors 2,000 epochs at 5·10⁻⁵. Chapter
#   {doc}`08_benchmark` isolates the first. BC under D4RL's rules and offset reaches 88.7 ± 3.2%, 5.3 points below ours and still far above the paper's. The training budget
#   we have not isolated.
# - **λ = 30**, the value in the authors' configuration files, is inconclusive against BC on
#   both data sets. On our data: 94.0 ± 2.0%, a paired difference of +0.0, interval
#   [−2.5, +2.5]. On the authors' data: 89.0 ± 1.7%, 5.0 points below BC, interval
#   [−15.8, +5.8]. The paper's Table 3 finds the smaller λ = 5 best.
# - **The authors' data run in our MAZE.** After the change of frame, BC and DBC trained on
#   `maze.pt` succeed as often as those trained on our expert's data.
# - **Evaluation speed**: both policies are the same MLP and evaluate at the same speed. They ran 110 to 150 episodes per second in these runs on 2 shared CPU cores (failed episodes last 600
#   steps, so the rate depends on the success rate too). `python -m dbc_book benchmark
#   evaluation` measures it against the bare physics rate of the same episodes.
#
# A reader who wants to see DBC help should make BC's job harder: fewer demonstrations, a
# noisier expert, or fewer training steps (exercise 3).

# %% [markdown]
# ## Can we tell? Ten seeds, and longer training
#
# BC already succeeds in about 94% of the episodes in this chapter's table (88.7% under the authors' MAZE protocol, chapter {doc}`08_benchmark`). A protocol is the rules under which a task is run and scored: the episode length, the success test, how starts and goals are drawn. So a gain of DBC can be a few points at most. With three seeds the rule reproduces a claim only when every seed goes the
# claimed way. Two experiments ask whether more seeds, or longer training, let such a gain
# show. Both train on the authors' `maze.pt` under the authors' MAZE protocol (the rules of
# D4RL's `maze2d-medium-v2`, chapter {doc}`08_benchmark`), exactly as Table 1's MAZE cell is trained and evaluated there. They use the same training functions, sizes and evaluation, BC against DBC with λ = 5, paired by seed. The two runs of a seed share the demonstrations, initialization, minibatches and evaluation episodes; each DBC fits its own diffusion model from its seed.
#
# - `maze_power`: that cell with 10 seeds, 1 to 10; seeds 1 to 5 repeat Table 1's own runs.
# - `budget_study`: the same pair at 1, 2 and 4 times the benchmark's policy and diffusion-model steps (at the full budget 10,000 of each, so up to 40,000). The learning rate decays to zero over the longer run. It has 5 seeds at 1x and 10 at 2x and 4x (where 5 seeds left the interval straddling 0). Is the full budget's null result a
#   property of the method or of the budget?
#
# First the ten seeds, decided by the rule:

# %% tags=["hide-input"]
power_stored = chapters.stored("maze_power")
if power_stored is not None:
    chapters.show_verdict(paired_studies.maze_power_claims(power_stored[0]))

# %% [markdown]
# Then the training length. Each length is one *point* of the study, run on its own and merged into one stored result (`--point`). A point whose settings change (more seeds)
# reruns alone, beside the points it keeps. The times are those of the stored runs, each on
# one core of an AMD EPYC, beside one other run most of the time:
#
# ```bash
# python -m dbc_book reproduce maze_power --budget book                # about 20 minutes
# python -m dbc_book reproduce budget_study --budget book --point 1x   # about 9 minutes (5 seeds)
# python -m dbc_book reproduce budget_study --budget book --point 2x   # about 34 minutes (10 seeds)
# python -m dbc_book reproduce budget_study --budget book --point 4x   # about 68 minutes (10 seeds)
# ```

# %% tags=["hide-input"]
budget_stored = chapters.stored("budget_study")
if budget_stored is not None:
    chapters.show_verdict(paired_studies.budget_claims(budget_stored[0]))

# %% mystnb={"figure": {"caption": "DBC \u2212 BC on MAZE (percentage points) against the training length, with the rule's 95% intervals; stored runs of 10,000, 20,000 and 40,000 steps, 5, 10 and 10 seeds.", "name": "fig-budget-study"}} tags=["hide-input"]
shown = budget_stored
if shown is not None:
    ax = plotting.plot_paired_differences(
        differences.difference_curve(shown[0], "policy_steps"),
        xlabel="policy gradient steps (the diffusion model takes as many)",
        title="MAZE, the authors' data and protocol (stored runs)")
    plt.show()

# %% [markdown]
# Each point is DBC − BC averaged over the seeds, with the rule's 95% interval; a point
# whose interval lies above the dashed line at zero is a reproduced gain.
#
# What the stored 10-seed comparison says (`maze_power`, 100 episodes per seed): BC 89.1 ±
# 2.2, DBC 87.2 ± 3.2, a paired difference of −1.9 with an interval of [−4.4, +0.6]:
# *inconclusive*. Its seeds 1 to 5 are Table 1's runs number for number. With those 5 seeds
# the comparison is *contradicted* (−1.6, [−3.0, −0.2]). Seeds 6 to 10 went +5, −5, −4, +1
# and −8 points, which widens the interval to include 0. Ten seeds do not show the paper's gain of 7.6 points. If DBC helps on MAZE at this budget, it is by less
# than the spread between seeds, and the point estimate is below zero.
#
# What the stored budget study says (100 episodes per seed):
#
# - **At the full budget** (1x: 10,000 policy and 10,000 diffusion-model steps, 5 seeds)
#   DBC > BC is *contradicted*, −1.6 [−3.0, −0.2]: these are Table 1's MAZE runs, number
#   for number. Within the study's three lengths (Holm's correction) it is inconclusive.
# - **At 2x** (10 seeds) both policies gain, BC to 91.0 ± 3.2 and DBC to 90.6 ± 3.2, and
#   the difference moves to −0.4 [−2.3, +1.5]: *inconclusive*.
# - **At 4x** (40,000 of each, 10 seeds) BC reaches 90.2 ± 3.3 and DBC 91.7 ± 3.8, a difference of +1.5 [−1.2, +4.2]: *inconclusive*. DBC is ahead on six seeds of ten and
#   behind on four (by up to 6 points each way).
# - With their first 5 seeds these two points are −0.2 [−3.6, +3.2] and +1.8 [−2.1, +5.7].
#   The 10-seed run repeated seeds 1 to 5 number for number; seeds 6 to 10 moved both
#   estimates slightly down and narrowed the intervals, and both still straddle 0.
#
# So the full budget's negative result is partly a property of the budget. With longer training DBC is no longer below BC, and the estimate climbs by about 1.5 points per
# doubling. But no length shows a gain the rule can tell from zero, even with 10 seeds. The largest estimate, 1.5 points at 4x, is a fifth of the paper's 7.6.

# %% [markdown]
# ## With the authors' own settings
#
# Everything above decides DBC > BC with settings of the book's: λ = 5 (the paper's best in
# Table 3), our own ε-network, and 10,000 policy and diffusion-model steps at lr 1e-3. The
# authors ran their MAZE otherwise (their `configs/maze/dbc.yaml` and README). They use λ = 30 and their `MLPDiffusion`. One diffusion model is trained once for 8,000 epochs at lr 1e-4 and loaded for every seed (`maze_ddpm.pt`, which they publish). The policy trains for 2,000 epochs at lr 5e-5. A
# reader's first question is whether the paper's result holds with the authors' own settings.
# The experiment `authors_settings` puts them back one group at a time, on `maze.pt` under
# the authors' MAZE protocol, BC against DBC paired by seed as above:
#
# - **(a)** the full budget's training with the authors' λ = 30 and their DDPM architecture
#   (step embeddings on three hidden layers), the DDPM trained here from each seed, 10 seeds;
# - **(b)** the same, but DBC guided by the authors' own trained `maze_ddpm.pt`, 10 seeds:
#   beside (a) it separates our DDPM's training from the rest;
# - **(c)** (b) at the authors' training length, the authors' MAZE settings (288,000
#   policy steps at lr 5e-5 decaying to 0, batch 128, 256 × 3, λ = 30), 10 seeds;
# - **(b2)** (b) at the authors' learning rate (5e-5 decaying to 0) but the book's 10,000 steps, 10 seeds. (c) changes the length and the rate together, and (b2) tells them apart;
# - **(d)** (c) trained as the authors' own code trains it, for BC and DBC alike, 10 seeds. Their code uses Adam with eps 10⁻¹² where PyTorch's default is 10⁻⁸. It uses their initialization: hidden layers orthogonal with gain √2, PyTorch's default for the output layer. And it uses their minibatches: each epoch a new shuffle of the 18,525 pairs, cut into 144 batches of 128. Everything
#   else we checked line by line against their code is already the same.
#
# The authors' model was trained in D4RL's frame on pairs standardized with `maze.pt`'s own
# mean and standard deviation. So `dbc_book.authors_ddpm` maps our pairs back into that frame and
# that normalization before scoring them. Its loss over `maze.pt`'s 18,525 expert pairs is
# then 0.315, against 0.354 with the actions shuffled across pairs, as its publishers measured (0.315 and 0.355). With the frame map skipped it is 0.48, and with raw actions in
# place of standardized ones 0.330 (0.359 shuffled). Like the authors' DBC, we feed it
# standardized states and standardized actions, as it was trained. Their DBC standardizes the
# expert's actions before it trains on them, so its policy predicts standardized actions too.
# Its noise schedule is the authors' own, whose β does not quite reach 1e-4 and 0.02 at its
# ends as the book's does.
#
# ```bash
# python -m dbc_book reproduce authors_settings --budget book --point a    # about 50 minutes on one core
# python -m dbc_book reproduce authors_settings --budget book --point b    # about 35 minutes
# python -m dbc_book reproduce authors_settings --budget book --point b2   # about 15 minutes
# python -m dbc_book reproduce authors_settings --budget paper --point c --jobs 2   # about 72 core-minutes a seed
# python -m dbc_book reproduce authors_settings --budget paper --point d --jobs 2   # about 52 core-minutes a seed
# ```
#
# The stored parts, decided by the rule (a part not yet run shows the command that makes it):

# %% tags=["hide-input"]
authors_book = chapters.stored("authors_settings")
if authors_book is not None:
    chapters.show_verdict(authors_settings.claims(authors_book[0]))
    both = authors_settings.guide_comparison(authors_book[0])  # (b) against (a), seed by seed
    if not both.empty:
        chapters.show_verdict(both)
authors_paper = chapters.stored("authors_settings", "paper")
if authors_paper is not None:
    chapters.show_verdict(authors_settings.claims(authors_paper[0]))
    if authors_book is not None:  # (c) against (b), then the rate and the length apart (b2)
        for table in (authors_settings.length_comparison(authors_book[0], authors_paper[0]),
                      authors_settings.rate_comparisons(authors_book[0], authors_paper[0])):
            if not table.empty:
                chapters.show_verdict(table)
    exact = authors_settings.pipeline_comparison(authors_paper[0])  # (d) against (c)
    if not exact.empty:
        chapters.show_verdict(exact)

# %% [markdown]
# **What the parts show.** Parts (a) and (b) train at the full budget, 10 seeds each (the
# first table above).
#
# - **(a) The authors' λ = 30 and DDPM architecture, trained here:** DBC − BC = −2.1 points
#   [−5.3, +1.1], *inconclusive*. That is the same as the book's λ = 5 and ε-network in the
#   10-seed run above (−1.9 [−4.4, +0.6]). Neither λ nor the architecture moves the verdict.
# - **(b) Guided by the authors' own trained `maze_ddpm.pt`:** DBC falls further behind BC,
#   −4.2 [−6.8, −1.6], *contradicted* (DBC 84.9 ± 4.0 against BC 89.1 ± 2.2). The verdict
#   holds within its table (Holm).
#   - Set seed by seed against (a)'s DBC, the authors' model gives −2.1 [−5.8, +1.6],
#     inconclusive. So our own DDPM's training is not what keeps DBC from beating BC here.
#
# **(c) The authors' training length.** Part (c) trains 288,000 policy steps at lr 5·10⁻⁵
# decaying to 0, guided by `maze_ddpm.pt`, with λ = 30 and 10 seeds (the third table above).
#
# - DBC reaches 90.0 ± 4.0% and BC 88.4 ± 2.8%. DBC − BC = +1.6 points [−1.1, +4.3],
#   *inconclusive*.
# - DBC is ahead on seven seeds (by 11 points on one, 1 to 3 on the others), level on one
#   and behind on two (by 4 and 1).
# - With the first 5 seeds the interval is [−5.3, +8.9]. Seeds 6 to 10 each put DBC 1 or 2
#   points ahead, which narrowed it, but it still reaches below 0.
# - Part (b) is the same setup trained for the full budget's length (the table after it).
#   Set seed by seed against it, the authors' length and rate move DBC − BC by +5.8 points
#   [+2.3, +9.3]. The rule tells this from zero, also within that table's three comparisons
#   (Holm).
# - The move is on DBC's side: DBC gains 5.1 [+1.1, +9.1], while BC's change, −0.7
#   [−2.8, +1.4], is inconclusive.
#
# So of the authors' settings, the length and rate of training are what move the
# difference; λ, the architecture and the trained model do not move it towards DBC. They move
# it from a deficit the rule decides to a gain it cannot tell from zero. The paper's gain of
# 7.6 points lies above that interval: under the authors' own settings DBC is ahead of BC by
# at most about 4 points. If the seeds kept spreading as these do, telling +1.6 points from
# zero would take more than twice as many seeds.
#
# **(b2) The rate or the length?** Part (c) changes two things at once against (b): 288,000
# steps where (b) trains 10,000, and a learning rate of 5·10⁻⁵ where (b) uses 10⁻³. Part
# (b2) takes the authors' rate at the book's length (10 seeds).
#
# - There both policies are left far from trained: BC reaches 65.6 ± 6.4% and DBC
#   48.2 ± 4.2%. DBC − BC = −17.4 [−21.2, −13.6], *contradicted*.
# - Against (b), the slow rate alone moves DBC − BC by −13.2 points [−18.3, −8.1].
# - Against (c), the long training alone, at that rate, moves it by +19.0 [+13.9, +24.1].
#   Both survive Holm within their table.
#
# So the rate alone does not help DBC: at 10,000 steps it hurts DBC more than BC. What helps
# is the long training, at a rate slow enough for it. We have not run the fourth corner, the
# authors' length at the book's rate.
#
# **(d) The authors' own loop.** Part (d) trains as their code trains: Adam eps 10⁻¹², their
# initialization and their epoch-shuffled minibatches, with 10 seeds.
#
# - DBC reaches 92.3 ± 2.2% and BC 90.1 ± 2.6%. DBC − BC = +2.2 [−0.3, +4.7],
#   *inconclusive*.
# - DBC is ahead on eight seeds, by 2 to 5 points, and behind on two, by 5 and 3. The first
#   5 seeds gave +2.0 [−3.0, +7.0]; ten narrow the interval, but it still reaches below 0.
# - Set seed by seed against (c), their loop moves BC by +1.7 points [−0.7, +4.1] and DBC by
#   +2.3 [−0.2, +4.8], both inconclusive. It moves DBC − BC by only +0.6 [−2.2, +3.4].
# - With 5 seeds BC's rise, +3.2 [+1.2, +5.2], was decided; seeds 6 to 10 did not bear it
#   out. So the optimizer does not explain the paper's weaker BC (79.35): with their whole
#   loop our BC reaches 90.1%.
#
# So the book's answer to "does DBC beat BC with the authors' own settings?" is: not at the
# full budget's training length, with their λ, their architecture or their trained model. At
# their training length DBC is ahead on most seeds, by a point or two. Ten seeds cannot tell
# that from zero, and it is less than the paper reports.
#
# λ on its own, under the same protocol: chapter {doc}`07_ablations` reruns the paper's λ
# grid and the authors' λ = 30 on `maze.pt` (5 seeds, the book's DDPM). DBC is below BC at
# λ = 5 (−2.4 [−4.5, −0.3], contradicted, though not within the study's 11 comparisons) and
# inconclusive at λ = 30 (−0.8 [−7.2, +5.6]). No λ gives a gain the rule can tell from zero.

# %% [markdown]
# ## Summary
#
# - DBC adds one term to BC: $\lambda \max(L_\text{diff}(s, \hat a) - L_\text{diff}(s, a), 0)$
#   from a frozen diffusion model of expert pairs (Eq. 5-6). Training costs one extra
#   forward and backward pass through the diffusion model per step; inference costs nothing
#   extra.
# - Policies trained on the authors' published data run in our MAZE after a change of
#   frame.
# - The table above says where our numbers agree with the paper's and where they do not.
# - On MAZE under the authors' protocol, ten seeds do not show DBC ahead of BC at the full budget (−1.9, [−4.4, +0.6], inconclusive). With two and four times the training the difference rises to −0.4 and +1.5 points, still inconclusive with 10 seeds. Longer training removes DBC's deficit, but shows no gain of the paper's size.
# - With the authors' λ = 30 and their DDPM architecture, or guided by their own trained
#   diffusion model (10 seeds each, at the full budget's training), DBC is still not ahead of BC. It is −2.1 [−5.3, +1.1], inconclusive, and −4.2 [−6.8, −1.6], contradicted. At the
#   authors' training length (10 seeds) it is +1.6 [−1.1, +4.3], inconclusive, and the paper's 7.6 lies above that interval. The longer, slower training moves DBC − BC by
#   +5.8 [+2.3, +9.3] points (DBC gains 5.1; BC's change cannot be told from zero), the one
#   setting of theirs that does. It is the long training that helps, not the slow rate: at
#   their rate but our 10,000 steps both policies are undertrained and DBC falls 17.4
#   points behind BC.
# - Trained by the authors' own loop (their Adam eps, initialization and minibatches; 10
#   seeds), DBC − BC is +2.2 [−0.3, +4.7], inconclusive. Their loop does not make BC weaker
#   (+1.7 [−0.7, +4.1] against ours), so the optimizer does not explain the paper's weaker
#   BC. Across the λ grid under their protocol, no λ gives a gain
#   the rule can tell from zero (chapter {doc}`07_ablations`).
#
# ## Exercises
#
# 1. **The unnormalized loss.** Train DBC with `DiffusionGuide(..., normalized=False)` (the
#    guide's loss is then $L^\text{agent}_\text{diff}$ alone, Section 5.6.2). What happens
#    to $L_\text{BC}$ during training, and to the success rate?
# 2. **λ.** Train DBC with $\lambda \in \{1, 30, 100\}$ at this budget. When does the
#    diffusion loss start to hurt?
# 3. **Harder data.** BC is strong on our clean expert data. Make the data harder for BC (for
#    example 20 demonstrations, or the authors' data) and compare BC and DBC again.

# %% [markdown] tags=["solution"]
# :::{dropdown} Solution 1
# Without the expert's loss subtracted, the guide keeps pushing even where the policy's pair
# is already as good as the expert's, towards whatever actions the model finds easiest to denoise in that state. This pulls against $L_\text{BC}$, so $L_\text{BC}$ ends higher. The
# paper measures 80.20% against 86.99% for full DBC.
# :::

# %% tags=["solution", "hide-cell"]
# The same frozen DDPM, scoring the agent's pair alone: DiffusionGuide(..., normalized=False)
raw_guide = guides.DiffusionGuide(6, 2, normalized=False)
raw_guide.ddpm = guide.ddpm
raw_policy, raw_history = policy.train_policy(demos, steps, lr, guide=raw_guide, lam=MAZE.lam,
                                              seed=seed, progress=False)
raw_eval = evaluation.evaluate(raw_policy.act, "maze", episodes, seed=1)
final = {"normalized": np.mean(dbc_history["bc_loss"][-50:]),
         "unnormalized": np.mean(raw_history["bc_loss"][-50:])}
print(f"final L_BC: normalized {final['normalized']:.4f}, "
      f"unnormalized {final['unnormalized']:.4f}")
print(f"success: normalized {results['DBC (λ=5)'].success_rate:.1f}%, "
      f"unnormalized {raw_eval.success_rate:.1f}% (the same {episodes} episodes)")

# %% [markdown] tags=["solution"]
# :::{dropdown} Solution 2
# Loop over λ with the same guide and seed:
# `policy.train_policy(demos, budget.policy_steps, budget.policy_lr, guide=guide, lam=lam, seed=1)`.
# Since $L_\text{DM}$ is small compared with $L_\text{BC}$, moderate λ changes little; very
# large λ lets the diffusion model's preferences override the expert's actions. The
# chapter "Ablations" runs the paper's λ grid with five seeds.
# :::

# %% [markdown] tags=["solution"]
# :::{dropdown} Solution 3
# Collect `experts.collect("maze", 20, seed=0)`, fit a guide on it with
# `core.guide.fit_guide`, and train both policies as above. With few demonstrations BC
# sees fewer states, which is where a model of the joint distribution can help most.
# :::

# %% [markdown]
# :::{admonition} The code runs
# :class: dropdown
# The hidden cell below reruns this chapter's MAZE experiment and budget study at the budget
# this page was executed with and checks that they still make the numbers stored for that
# budget. In the built book that is a quick check of a few hundred steps: it proves that the
# code runs, and its numbers are not results.
# :::

# %% tags=["hide-cell", "code-runs"]
live_df, live_meta, source = chapters.live("maze", budget, progress=False)
print(f"maze, {budget.reader_name}, {source}: {len(live_df)} rows, "
      f"{live_meta['wall_seconds']:.0f} s")
budget_live = chapters.smoke_or_stored("budget_study", budget)
if budget_live is not None:
    print(f"budget_study, {budget.reader_name}: {budget_live[2]}, {len(budget_live[0])} rows")
