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
# # The benchmark
#
# The paper's headline result is Table 1. It runs BC, Implicit BC {cite}`florence2022ibc`, Diffusion
# Policy {cite}`pearce2023diffusion` and DBC {cite}`chen2024dbc` on five tasks, from a point
# mass in a maze to a walking robot. This chapter builds the two baselines, the tasks and
# their experts, runs the benchmark, and puts our numbers next to the paper's, together with
# the paper's claim about inference speed (Section 5.3).
#
# **What you will learn**
#
# - how the four methods model the expert: $p(a \mid s)$ as one action (BC), as an energy
#   landscape (Implicit BC), as a denoising process (Diffusion Policy), or BC guided by a
#   model of the joint $p(s, a)$ (DBC);
# - what each costs at inference, and why the paper finds DBC 3.1 times faster than Implicit
#   BC and 22.3 times faster than Diffusion Policy;
# - the tasks of Table 1 (MAZE, FETCHPICK, FETCHPUSH, HANDROTATE, WALKER), where their
#   demonstrations come from, and what HANDROTATE would take;
# - how to run any cell of Table 1 on its own.
#
# **Run time**: about 3 minutes on one core (3.2 minutes measured on one core of our 2-core machine, beside one other chapter). It trains BC, DBC, Implicit BC and
# Diffusion Policy on MAZE for 3,000 steps each, and the small example of its second
# exercise, and reads Table 1 from `results/`.
# Table 1 itself is run
# cell by cell with `python -m dbc_book reproduce benchmark --budget book --task T --method M`
# and shown below from `results/`. It runs two cells at a time on 2 cores; the table below lists what each cell cost. Symbols: {ref}`notation`. Terms such as *seed*, *protocol* and *the rule* are explained in the {ref}`glossary`.

# %% tags=["hide-input"]
# %matplotlib inline
import inspect

import matplotlib.pyplot as plt
import numpy as np
import pandas as pd
import torch
from IPython.display import Markdown, display

from dbc_book import chapters, paper_numbers, plotting, registry
from dbc_lite import envs, evaluation, experts
from dbc_lite.core import demonstrations
from dbc_lite.core.guide import fit_guide
from dbc_lite.core.policy import train_policy
from dbc_lite.task_settings import MAZE
from dbc_book.experiments import authors_settings, baseline_checks, protocol_study, table1
from dbc_lite.baselines import diffusion_policy, ibc
from dbc_book.budget import get_budget
from dbc_book.provenance import machine_words

# These networks are small: one thread is about as fast as two, and on a busy machine
# two threads can be many times slower than one (they wait for each other).
torch.set_num_threads(1)
budget = get_budget()

# %% [markdown]
# ## The tasks
#
# Five tasks, each with its own demonstrations (the paper's Section 5.1 and its appendix):
#
# - **MAZE**: the point mass of the earlier chapters, the authors' 100 demonstrations
#   (`maze.pt`, 18,525 pairs, converted to PointMaze's frame).
# - **FETCHPICK** and **FETCHPUSH** {cite}`plappert2018multigoal`: a 7-DoF arm moves a block
#   to a goal, in the air (pick) or on the table (push). The action moves the gripper by up
#   to 5 cm per axis and opens or closes the fingers. Under the authors' protocol (Table 1 below) the block starts on one side of the gripper and the goal lies on the other. The policy sees 16 numbers: the 25-number observation without its velocities, and the 3-D goal. Success is the block within 5 cm of the goal at any step of the 50, which
#   ends the episode. Under our first protocol, gymnasium-robotics' own
#   resets, the full 25 + 3 numbers, and success at the episode's end. Our demonstrations
#   come from scripted controllers, as the authors' did.
# - **HANDROTATE**: a 24-DoF Shadow hand rotates a block about its vertical axis. It is
#   defined here but has no expert (see the end of the chapter).
# - **WALKER**: Walker2d-v4, scored by its return over 1000 steps; the authors' five expert
#   episodes (`walker.pt`).

# %% tags=["hide-input"]
paper_demos = {"maze": "100 (18,525 pairs)", "fetch_pick": "303 (10k pairs)",
               "fetch_push": "185 (10k pairs)", "hand_rotate": "515 (10k pairs), SAC expert",
               "walker": "5 (5k pairs)"}
per_episode = envs.get_task("fetch_push").max_steps
ours = {"maze": "maze.pt", "walker": "walker.pt", "hand_rotate": "none (no expert)",
        **{t: f"{budget.benchmark.fetch_transitions // per_episode} whole episodes"
           for t in ("fetch_pick", "fetch_push")}}
tasks = pd.DataFrame([
    {"task": t.id, "environment": t.gym_id, "obs": t.obs_dim, "action": t.action_dim,
     "episode length": t.max_steps, "metric": t.metric,
     "paper's demonstrations (episodes)": paper_demos[t.id],
     "ours": ours[t.id]}
    for t in map(envs.get_task, envs.BENCHMARK_TASKS)])
chapters.table(tasks)

# %% [markdown]
# The authors stopped each Fetch demonstration at the first success, which is how
# 10k pairs make 303 FETCHPICK episodes, and they score success at any step. Under the
# authors' protocol our FETCHPICK demonstrations do the same: a controller written after
# their script (above the block, descend, carry, hold), each episode ending
# at its first success. Our push controller's demonstrations are whole 50-step episodes
# under both protocols (the authors' push script is not public). Under our first protocol
# both tasks keep whole episodes, because it scores success at the episode's *end*. A policy must learn to hold the block at the goal, and it can only learn that from demonstrations
# that do.
#
# ## Scripted Fetch experts
#
# Both experts are P-controllers on the gripper position, $\Delta = k\,(\text{target} -
# \text{gripper})$, scaled down to at most one unit (5 cm). The push expert chooses its phase from the geometry at every step. It rises, travels to a point *behind* the block on the far side from the goal, and lowers. Then it pushes toward the goal, and holds still once the block is within 2 cm. The pick expert is a small state machine: above the block, descend, close the
# fingers for three steps, carry to the goal.
#

# %% tags=["hide-cell", "code-runs"]
chapters.show_source(experts.FetchPushExpert.act)
n_check = 10 if budget.name == "smoke" else 50
for task_id in ("fetch_push", "fetch_pick"):
    rate = experts.fetch_expert_success_rate(task_id, n_check, seed=0)
    print(f"{task_id}: scripted expert ends at the goal in {rate:.0f}% of {n_check} episodes")

# %% [markdown]
# ## Four ways to imitate
#
# **BC** (chapter "Behavioral cloning on MAZE") regresses one action per state: it models
# $p(a \mid s)$ as a point, and acting is one forward pass of an MLP.
#
# **DBC** (chapter "DBC") is the same policy trained with $L_\text{BC} + \lambda L_\text{DM}$,
# where the frozen diffusion model of the joint $p(s, a)$ only shapes training. Acting
# costs exactly what BC's does.
#
# **Implicit BC** {cite}`florence2022ibc` learns an energy $E_\theta(s, a)$ with
# $p(a \mid s) \propto \exp(-E_\theta(s, a))$, which can have several modes. It is trained
# with InfoNCE: the expert action must win a softmax over $-E$ against counter-examples
# $\tilde a_j$ drawn uniformly in the action box (64 for MAZE, 256 elsewhere),
#
# $$L_\text{InfoNCE} = -\log \frac{e^{-E(s, a)}}{e^{-E(s, a)} + \sum_{j=1}^{K} e^{-E(s, \tilde a_j)}}.$$
#
# Acting is a *search*. It draws $N$ actions uniformly, then three times resamples them in
# proportion to $\mathrm{softmax}(-E)$ and jitters them with Gaussian noise ($\sigma = 0.33$, halved each round). It takes the best. That is $4N$ energy evaluations per state
# ($N = 1000$ in the authors' port; our budgets use fewer on a CPU), in 4 batched calls. The
# original authors note the search is reliable up to about 5 action dimensions: HANDROTATE
# has 20, which is where Implicit BC collapses in Table 1 (14.52%).

# %%
chapters.show_source(ibc.info_nce_loss)
chapters.show_source(ibc.dfo_argmin)

# %% [markdown]
# **Diffusion Policy** (after {cite}`pearce2023diffusion`) is a DDPM over the action *conditioned on* the state. The ε-network sees the state's embedding, the noisy action and the step's embedding. Sampling runs the reverse process from noise, with $T = 50$
# steps and a linear $\beta$ from $10^{-4}$ to $0.02$. It models $p(a \mid s)$ with all its
# modes, like Implicit BC, but acting costs $T = 50$ *sequential* network calls per step.
# Sequential calls are what a GPU cannot parallelize, which is why in the paper's
# measurement Diffusion Policy is the slowest of all.

# %%
chapters.show_source(diffusion_policy.DiffusionPolicy.sample)

# %% [markdown]
# ## The benchmark, live
#
# Now train the four methods yourself. The task is MAZE, with our expert's 100
# demonstrations (chapter {doc}`03_dbc`'s). Every model starts from seed 1 and uses Table 1's
# networks and learning rate, and DBC uses the book's λ = 5. Table 1 trains each model for
# 10,000 steps. Here each trains for 3,000, so that the cell finishes in about two minutes
# on one core. Implicit BC takes most of that time, since every one of its steps scores 64
# counter-examples per expert pair. Change `steps` and rerun to train longer.
#

# %%
demos = experts.collect("maze", 100, seed=0)  # our expert's 100 demonstrations
size = budget.benchmark  # Table 1's networks and learning rate
steps, lr, seed = 3 * size.steps // 10, size.lr, 1  # 3,000 of Table 1's 10,000 steps

guide = fit_guide(demos, steps, lr, seed=seed, progress=True)  # DBC's DDPM, then frozen
models = {
    "BC": train_policy(demos, steps, lr, lam=0.0, seed=seed)[0],
    "DBC": train_policy(demos, steps, lr, guide=guide, lam=MAZE.lam, seed=seed)[0],
    "Implicit BC": ibc.train_ibc(
        demos, steps, lr, n_counter=MAZE.n_counter, width=size.ibc.width,
        depth=size.ibc.depth, n_samples=size.ibc_samples, seed=seed)[0],
    "Diffusion Policy": diffusion_policy.train_diffusion_policy(
        demos, steps, lr, width=size.baseline.width, depth=size.baseline.depth,
        seed=seed)[0],
}


# %%
episodes = budget.eval_episodes // 5  # 20 of Table 1's 100, the same for every method
runs = {name: evaluation.evaluate(model.act, "maze", episodes, seed=seed)
        for name, model in models.items()}
speed = pd.Series({name: r.episodes_per_second for name, r in runs.items()})
chapters.table(pd.DataFrame({
    "success rate (%)": {name: r.success_rate for name, r in runs.items()},
    "episodes per second": speed,
    "DBC is faster by (×)": speed["DBC"] / speed,
}).round(1).rename_axis("method"))


# %% [markdown]
# After 3,000 steps BC and DBC reach the goal in most episodes, while Implicit BC and Diffusion Policy are still far from it. The generative baselines need many more steps than
# a regression does (exercise 4 comes back to this). The table of the full runs, further
# down, trains every model for 10,000 steps and averages 5 seeds.
#
# ## What inference costs
#
# The same evaluation timed each method. It counts how many MAZE episodes per second it gets through,
# with all 20 episodes stepped together and one policy call per step for all of them. DBC
# acts exactly as BC does, with one forward pass of the same MLP, so the two differ only by
# timing noise. Implicit BC searches over hundreds of candidate actions at every step, and
# Diffusion Policy runs 50 denoising steps, one after another. On one CPU core both are tens
# of times slower than DBC.
#

# %% [markdown]
# The paper's measurement is on MAZE with one RTX 3080 Ti: DBC 30.79 episodes per
# second, Implicit BC 9.92, Diffusion Policy 1.38. The experiment `inference` measures the
# same on this machine (`python -m dbc_book reproduce inference --budget book`); its stored
# result, when there is one:

# %% tags=["hide-input"]
stored_speed = chapters.stored("inference", quiet=True)
if stored_speed is None:  # the paper's figures instead
    display(chapters.table(pd.Series(paper_numbers.INFERENCE_EPISODES_PER_SECOND, name="episodes/s (paper)")
                           .rename_axis("method").to_frame()))
else:
    speed_df, speed_meta = stored_speed
    machine = machine_words(speed_meta["runs"][0].get("machine", speed_meta["machine"]))
    print(f"measured on {machine}, {speed_meta['date']}")
    display(chapters.table(table1.inference_table(speed_df)))

# %% mystnb={"figure": {"caption": "Evaluation speed (episodes per second) of each method, stored runs (10,000 training steps, seed 1).", "name": "fig-speed"}} tags=["hide-input"]
if stored_speed is not None:
    rates = (speed_df[speed_df.metric == "episodes_per_second"]
             .groupby("method")["value"].mean())
    methods = ["BC", "DBC", "Implicit BC", "Diffusion Policy"]
    x = np.arange(len(methods))
    fig, ax = plt.subplots(figsize=(6.5, 3.2))
    ax.bar(x - 0.2, rates.reindex(methods), 0.4, label="ours (one CPU core)")
    ax.bar(x + 0.2, [paper_numbers.INFERENCE_EPISODES_PER_SECOND.get(m, np.nan) for m in methods],
           0.4, label="paper (one RTX 3080 Ti; no BC figure)")
    ax.set_xticks(x, methods)
    ax.set_yscale("log")
    ax.set_ylabel("MAZE episodes per second")
    ax.legend(fontsize=8)
    plt.show()

# %% [markdown]
# What the stored measurement says (one AMD EPYC core, one torch thread, no GPU, beside one
# other job; 100 MAZE episodes per method under the authors' MAZE protocol, seed 1):
#
# - **No verdict: one run.** The book's rule decides a claim from paired differences over seeds. This is one timing run (seed 1) on one machine, so the page
#   {doc}`../book/claims` lists the speed claim (C11) as not testable here. What the run
#   shows: DBC is much faster at inference than both generative baselines, and as fast as
#   BC: acting is one forward pass of the same MLP. DBC ran 174.12 episodes per second, BC 111.61. At inference both are the same 256 × 3 MLP, so the gap between them is timing
#   noise on a shared machine.
# - **Close to the paper for Diffusion Policy, far larger for Implicit BC:** DBC / Diffusion
#   Policy is 24.0 here against 22.3 in the paper, and DBC / Implicit BC 127 against 3.1.
# - **The other way round:** the paper's Implicit BC (9.92) is faster than its Diffusion
#   Policy (1.38); ours is the other way round (1.37 against 7.26). On a GPU the 4 × N
#   candidate actions of Implicit BC's search are scored in parallel at almost the cost of one. On one CPU core each of the 4 × 512 candidates per state costs its own arithmetic. Diffusion Policy's 50 sequential passes, in turn, each score only one action per state.
#   Exercise 1 asks you to count.
# - Episodes end on success, so a weaker policy also runs longer episodes: Diffusion Policy
#   reached the goal in 54% of them, Implicit BC in 67%, DBC and BC in 87%. The `steps/s`
#   column removes that effect: per environment step DBC is about 106 times faster than
#   Implicit BC and about 15 times faster than Diffusion Policy.
#

# %% [markdown]
# ## The whole table
#
# The benchmark at the full budget is run under the authors' protocols. (The section {ref}`authors-protocols` below builds them and measures what each part does to BC.) It has 5 seeds per cell, 10,000 training steps per model and 100 evaluation episodes per seed (20
# on WALKER). Every method of a seed sees the same demonstrations and the same evaluation
# episodes, and DBC's diffusion model of a seed is fitted once. The result is stored in
# `results/benchmark-book.csv` cell by cell. Each (task, method) cell is run on its own and
# merges into that file, and the cells not run yet are listed under the table. To run one:
#
# ```
# python -m dbc_book reproduce benchmark --budget book --task walker --method dbc
# ```
#
# Every (task, method, seed) of the table is independent of the others. With Ray installed (`pip install -e ".[cluster]"`), `--jobs N` runs them as `N` parallel tasks and writes the same rows as one process would. `--device cuda` trains on a GPU (the default with the authors' settings, where there is one):
#
# ```
# python -m dbc_book reproduce benchmark --budget paper --jobs 4
# ```
#

# %% tags=["hide-input"]
stored = chapters.stored("benchmark", quiet=True)
if stored is None:  # the paper's Table 1 instead
    display(chapters.table(pd.DataFrame(
        {t: {m: "{:.2f} ± {:.2f}".format(*paper_numbers.TABLE1[(m, t)]) for m in registry.METHODS}
         for t in envs.BENCHMARK_TASKS}).rename_axis("method")))
else:
    book_df, book_meta = stored
    completed = {tuple(pair) for pair in book_meta["completed"]}
    print(f"stored runs: {len(completed)} (task, method) pairs, "
          f"machine: {machine_words(book_meta['machine'])}, "
          f"{book_meta['wall_seconds'] / 3600:.1f} h of runs in all")
    display(chapters.table(table1.table1(book_df)))
    missing = [f"{m} on {t}" for t in registry.TASKS for m in registry.METHODS
               if (t, m) not in completed]
    if missing:
        display(Markdown("**Not in the stored runs yet:** " + ", ".join(missing) + "."))


# %% mystnb={"figure": {"caption": "Table 1 as bars: success rate (%) or return per task and method, stored runs (10,000 training steps each, 5 seeds); black diamonds: the paper.", "name": "fig-table1"}} tags=["hide-input"]
if stored is not None:
    book_tasks = [t for t in registry.TASKS if t in set(book_df.task)]
    plotting.plot_table1(book_df, paper_numbers.TABLE1, list(registry.METHODS), book_tasks,
                         {t: envs.get_task(t).metric for t in book_tasks})
    plt.show()

# %% [markdown]
# What each cell of the table cost on the machine that ran it (training and evaluation,
# summed over the seeds):

# %% tags=["hide-input"]
if stored is not None:
    runs = pd.DataFrame(book_meta["runs"])
    minutes = (runs.assign(minutes=(runs.train_seconds + runs.eval_seconds) / 60)
               .pivot_table(index="method", columns="task", values="minutes", aggfunc="sum"))
    display(chapters.table(minutes.reindex(index=[m for m in registry.METHODS if m in minutes.index],
                            columns=[t for t in registry.TASKS if t in minutes.columns])
            .round(1).rename_axis("method"),
            note="minutes of one core, training and evaluation summed over the seeds"))

# %% [markdown]
# ### Which of the paper's orderings we reproduce
#
# The paper's claim is that DBC beats every baseline on every goal task and performs
# competitively with BC on WALKER. Each row below is one such ordering (or, for WALKER's
# DBC ≈ BC, a tie), decided by the book's one rule (the page {doc}`../book/claims`). The runs of DBC and the other method that share a seed (the same demonstrations and evaluation episodes) give one difference per seed. A paired t interval (SciPy's `ttest_1samp`) puts a 95% interval on their mean. An ordering is *reproduced* when the interval lies above
# 0, *contradicted* when it lies below 0, *inconclusive* otherwise. The WALKER tie is
# decided against a margin fixed in advance from the paper's numbers, 5% of the expert's return (±353). It is reproduced when the whole interval lies inside it, contradicted when it
# lies entirely outside. The column *family-wise* keeps a verdict only where it survives
# Holm's correction over the table's 12 rows.

# %% tags=["hide-input"]
if stored is not None:
    chapters.show_verdict(table1.table1_claims(book_df), prefix="task", experiment="benchmark")


# %% [markdown]
# ### Our first protocol beside the authors'
#
# Table 1 was first run here under our own protocol, with 3 seeds. That protocol has our scripted demonstrations, the full observation, gymnasium-robotics' own resets and success at the episode's last step on Fetch, and PointMaze's rules on MAZE. That run stays
# stored as the experiment `benchmark_v1`. BC and DBC under each protocol, beside the paper's
# (different seeds and protocols, so the columns are set side by side, not paired):

# %% mystnb={"figure": {"caption": "The same methods under our first protocol (3 seeds) and under the authors' protocols (5 seeds), per task; stored runs of 10,000 training steps each.", "name": "fig-protocols"}} tags=["hide-input"]
first = chapters.stored("benchmark_v1", quiet=True)
if first is not None:
    first_df = first[0]
    display(chapters.table(table1.protocols_table(
        first_df, book_df if stored is not None else first_df.iloc[:0])))
    plotting.plot_protocols(first_df, book_df if stored is not None else first_df.iloc[:0],
                            paper_numbers.TABLE1, ["maze", "fetch_pick", "fetch_push"])
    plt.show()


# %% [markdown]
# ### Where we agree with the paper and where we do not
#
# Read from the stored full-budget run under the authors' protocols (5 seeds per cell; 100
# evaluation episodes per seed, 20 on WALKER). Each paragraph takes one of the paper's
# orderings.
#
# #### DBC against BC: not reproduced on any task
#
# - **MAZE.** DBC has 87.4 ± 2.2 against BC 89.0 ± 1.9. The paired difference is −1.6, with
#   an interval of [−3.0, −0.2]. These 5 seeds alone say *contradicted*, though the verdict
#   does not survive Holm's correction over Table 1's 12 comparisons. DBC is below BC on four
#   seeds of five and level on one.
#   - A larger run decides over a smaller one whose seeds it repeats (the book's evidence
#     rule, on the page {doc}`../book/claims`). Chapter {doc}`03_dbc` runs this cell with 10
#     seeds, the first 5 of them these runs. It gives −1.9 [−4.4, +0.6], *inconclusive*, and
#     supersedes these 5 seeds.
#   - Our DBC matches the paper's (86.99 ± 2.84). Our BC is 10 points above the paper's
#     (79.35 ± 5.05).
# - **FETCHPICK.** Both methods are now off the ceiling. BC, at 73.8 ± 9.2, is near the
#   paper's 69.15. DBC is not ahead: 71.2 ± 10.9, a difference of −2.6 in [−14.3, +9.1],
#   inconclusive. The per-seed differences run from −15 to +9 points, so five seeds cannot
#   decide a gap of this size.
# - **FETCHPUSH.** Under the construction we chose for the authors' push protocol, both are
#   at the ceiling (BC 99.6, DBC 100.0; inconclusive, [−0.3, +1.1]).
#
# #### Which λ Table 1's MAZE cell uses
#
# At the full budget the cell trains DBC with the book's λ = 5, the paper's best in Table 3.
# With the authors' settings it takes their λ = 30 (their `configs/maze/dbc.yaml`), since
# that budget takes the authors' values per task; the stored rows record the λ in force. The
# DDPM is the book's ε-network at both.
#
# Do the authors' λ, architecture, trained diffusion model or training length change MAZE's
# verdict? Chapter {doc}`03_dbc`'s section "With the authors' own settings" asks this (C1 on
# the page {doc}`../book/claims`), and its parts are shown below as they are stored. At the
# full budget, with 10 seeds each, none of them gives DBC a reproduced gain:
#
# - With λ = 30 and the authors' architecture, DBC − BC is −2.1 [−5.3, +1.1], inconclusive,
#   as with λ = 5.
# - Guided by the authors' own trained diffusion model, it is −4.2 [−6.8, −1.6],
#   contradicted.
# - In the λ grid under the same protocol (chapter {doc}`07_ablations`, 5 seeds), λ = 5
#   against λ = 30 is inconclusive, −1.6 [−8.1, +4.9].
#
# So the cell keeps the book's λ = 5 and ε-network. It stays the cell that chapter
# {doc}`03_dbc` repeats with 10 seeds.
#
# At the authors' training length, their part (c) with 10 seeds, DBC − BC is +1.6
# [−1.1, +4.3], inconclusive. The length moves the difference by +5.8 [+2.3, +9.3] against
# the same parts at the full budget, a gain for DBC. But 10 seeds do not show DBC ahead, and
# the paper's 7.6 lies above the interval. The length belongs to the budget, not to the
# cell: with the authors' settings, Table 1's cells already train at the authors' lengths.
#
# #### DBC ≈ BC on WALKER: inconclusive
#
# DBC returns 5625 ± 646 against BC's 4945 ± 2015. BC's seed 5 collapsed to a return of 1487
# (its other seeds 4910 to 6477). That puts the interval, [−1706, +3065], beyond the margin
# of ±353 on both sides. The first run's 3 seeds leave the tie inconclusive too
# ([−226, +492]).
#
# WALKER's protocol did not change between the two runs, yet seeds 1-3 give other returns
# than in the first run. That run was made by earlier code on another machine (an Intel
# Xeon; this one is an AMD EPYC). A policy's return on WALKER amplifies the smallest
# difference in rounding.
#
# #### The protocol moves BC in both directions
#
# MAZE loses 5 points (94.0 → 89.0) and FETCHPICK 26 (100 → 73.8), both toward the paper's
# BC. FETCHPUSH gains 27 (72.7 → 99.6). There, success at any step, with the block starting
# beside the gripper, is easier for our push controller's policy than holding the block at
# the goal at the episode's end. So the authors' protocol makes FETCHPICK the one task of
# ours where BC sits where the paper's does. And there, DBC's 19.6-point gain in the paper
# does not appear.
#
# #### DBC against Diffusion Policy: reproduced on MAZE and WALKER only
#
# On the Fetch tasks it is inconclusive: +7.4 [−1.6, +16.4] on FETCHPICK and +1.6
# [−0.3, +3.5] on FETCHPUSH. Under our first protocol it was reproduced there. Diffusion
# Policy reaches 63.8 ± 7.4% on FETCHPICK and 98.4 ± 1.5% on FETCHPUSH under the authors'
# protocol, against 8.0% and 4.7% under ours. Success at any step counts a policy that
# reaches the goal and then drifts away, which our first protocol's rule did not. How much
# of Diffusion Policy's gain that accounts for we have not measured. On MAZE it reaches
# 54.6 ± 4.2% (paper 73.34), and on WALKER 2555 ± 171 (paper 6430).
#
# #### DBC against Implicit BC: reproduced on MAZE, FETCHPICK and FETCHPUSH
#
# The differences are +22.4 [+11.3, +33.5] on MAZE, +23.0 [+4.8, +41.2] on FETCHPICK and
# +3.2 [+0.5, +5.9] on FETCHPUSH. On the Fetch tasks they do not survive Holm's correction
# over Table 1's 12 comparisons.
#
# Our Implicit BC reaches 65.0 ± 8.5% on MAZE (paper 81.43 ± 4.88), 48.2 ± 9.9% on FETCHPICK
# (72.27 ± 6.71) and 96.8 ± 2.2% on FETCHPUSH (77.70 ± 4.42). The paper's Implicit BC beats
# its BC on all three goal tasks; ours is below BC on all three. The authors' protocol hardly
# moves it on FETCHPICK (45.0 ± 14.4% under our first, 3 seeds), while BC falls 26 points.
# So the gap between them shrinks from 55 to 26 points. On FETCHPUSH it rises with every
# other method (26.3% under our first protocol).
#
# On WALKER (6-D actions) Implicit BC collapses, as in the paper: a return of 1107 ± 262
# against the paper's 685.92 ± 150.26, far below BC and DBC. DBC > Implicit BC is
# reproduced, +4518 [+3895, +5141]. The paper reads this collapse as a property of
# high-dimensional actions (claim C4). Our Implicit BC is also below BC on the 2-D and 4-D
# tasks, so our runs cannot single out the action dimension.
#
# #### Under our first protocol
#
# Under our first protocol (3 seeds; the table above shows it beside the paper's), BC sat at
# or near the ceiling on MAZE and FETCHPICK. DBC > BC was inconclusive on every goal task,
# and the two baselines were far below the paper's:
#
# - **Implicit BC was below DBC on every task, as in the paper, but far below the paper's
#   own Implicit BC on MAZE and the Fetch tasks.**
#   - It reached 65.0 ± 2.6% on MAZE (paper 81.43 ± 4.88), 45.0 ± 14.4% on FETCHPICK
#     (72.27 ± 6.71) and 26.3 ± 4.0% on FETCHPUSH (77.70 ± 4.42). Unlike the paper's, which
#     beats BC on MAZE and the Fetch tasks, ours is below BC on every task.
#   - On WALKER it reaches a return of 986 ± 312 against the paper's 686 ± 150, far below BC
#     and DBC, as in the paper.
#   - Our Implicit BC is smaller than the authors' at this budget: an energy network of
#     2 × 128 units against 3 × 512, 512 search samples per state against 1,000, and 10,000
#     steps against 100,000. The experiment `ibc_search` below widens the search alone. It helps, but
#     closes less than a third of the FETCHPICK gap; the rest lies in the energy networks
#     themselves.
# - **Diffusion Policy is far below the paper's everywhere**, worst on the Fetch tasks (8.0%
#   and 4.7% against 74.37% and 86.93%).
#   - The full budget gives every method the same 10,000 steps, enough for BC's regression.
#     The experiment `dp_steps` below trains Diffusion Policy four times longer, all else
#     equal.
#   - On FETCHPICK it then reaches 97.3 ± 1.2%, above the paper's: there the budget was the
#     problem.
#   - On FETCHPUSH it only climbs to 18.3 ± 1.5%, with a final loss (0.020) close to
#     FETCHPICK's (0.017). There our Diffusion Policy is weak for a reason we have not found.
#   - So "DBC > Diffusion Policy" was reproduced in every cell of that table, but on the
#     Fetch tasks it says more about our baseline than about DBC. The same went for "DBC >
#     Implicit BC", reproduced in all four cells.

# %% tags=["hide-input"]
authors_parts = chapters.stored("authors_settings", quiet=True)
if authors_parts is not None:  # C1 with the authors' λ and DDPM (chapter 3)
    chapters.show_verdict(authors_settings.claims(authors_parts[0]))

# %% [markdown]
# The experiment `dp_steps` (`python -m dbc_book reproduce dp_steps --budget book`) trains Diffusion Policy four times longer on the two Fetch tasks. It keeps the same network, data,
# seeds and evaluation as its row in the first run of Table 1 (`benchmark_v1`, our
# protocol):

# %% tags=["hide-input"]
dp_stored = chapters.stored("dp_steps", quiet=True)
if first is not None and dp_stored is not None:
    dp_df, dp_meta = dp_stored
    print(f"{dp_meta['wall_seconds'] / 60:.0f} min, {dp_meta['date']}")
    display(chapters.table(baseline_checks.dp_steps_table(first_df, dp_df)))

# %% [markdown]
# In that first run Implicit BC was far below the paper's on FETCHPICK too, and its three
# seeds disagreed (61%, 33% and 41%). Its actions come from a search (`ibc.dfo_argmin`) over 512 samples
# per state at the full budget, against 1,000 in the authors' port. If the search were what
# limits it, a wider one would help. The experiment `ibc_search`
# (`python -m dbc_book reproduce ibc_search --budget book`) trains the three models of that cell again, the same way and from the same seeds. It evaluates each with a quarter of, all of, and four times the budget's search samples. The middle row repeats the first run's cell.
# It also runs each search on 2,000 of the demonstrations' own states. `search missed` is the share of them where the search returns an action of *higher* energy than the expert's, $E(s, \hat a) > E(s, a)$. There a better search would have found a lower
# one (one number per seed).

# %% tags=["hide-input"]
search_stored = chapters.stored("ibc_search", quiet=True)
if search_stored is not None:
    search_df, search_meta = search_stored
    print(f"{search_meta['wall_seconds'] / 60:.0f} min, {search_meta['date']}")
    display(chapters.table(baseline_checks.ibc_search_table(search_df)))

# %% [markdown]
# What the stored run says (3 seeds × 100 FETCHPICK episodes per search size):
#
# - **The models are the first run's:** the 512-sample row repeats its cell seed for seed
#   (61, 33 and 41%).
# - **The search matters.** A quarter of the samples (128) brings every seed down to 14 or
#   15%. Four times as many (2,048, twice the authors' 1,000) lifts every seed, by 13, 4
#   and 5 points, to 52.3 ± 19.3%.
# - **It is not the whole gap, and the rest is the energies'.** Even at 2,048 samples the
#   mean stays 20 points below the paper's 72.27%, and the seeds still range from 37 to
#   74%. Yet at 2,048 samples the search misses on only 2.5 to 3.6% of the demonstrations' states (at 512 on about a third, at 128 on 80%). It finds an action the energy likes at
#   least as much as the expert's almost everywhere. Seeds 2 and 3 fail with a search as
#   good as seed 1's, so what is worse is their energies, whose minima lie away from the
#   expert's actions. Whether a larger network or longer training would fix them we have
#   not measured.
# - A wider search costs in proportion: 14.4, 8.0 and 1.9 episodes per second (every
#   FETCHPICK episode is 50 steps).

# %% [markdown]
# (authors-protocols)=
# ## Under the authors' protocols
#
# Our BC sits at or near the ceiling (MAZE 94%, FETCHPICK 100%, against the paper's 79% and
# 69%), so DBC's effect cannot show. The authors' code runs a different protocol from ours in three ways. First, their evaluation: FETCHPICK's object and goal are drawn from a grid of regions on either side of the gripper, widened 1.25 times beyond the demonstrations' range, and success at any step ends the episode (`dbc/envs/fetch/custom_fetch.py` and `dbc/envs/goal_check.py`). Second, their data: a scripted controller whose demonstrations stop at the first success (`dbc/envs/fetch/fetch_pickplace_dems.py`). Third, their observation: 16 numbers, the velocities dropped and the goal appended. On MAZE they use D4RL's
# `maze2d-medium-v2` rules (400 steps, success within 0.5, start and goal noise ±0.1, an
# initial velocity), and D4RL's ball sits 0.2 off its joint position relative to the walls.
# `dbc_lite.protocols` builds each of these as a named protocol of its task, with our own code. The experiment `protocol_study`
# (`python -m dbc_book reproduce protocol_study --budget book`) trains BC as Table 1 does,
# changing one part at a time, paired by seed:

# %% tags=["hide-input"]
study = chapters.stored("protocol_study")
if study is not None:
    display(chapters.table(protocol_study.protocol_table(study[0]),
                           note="at final / at any: success scored at the episode's last "
                                "step / at any step, from the same episodes (Fetch only)."))

# %% [markdown]
# What it shows (3 seeds each, 100 evaluation episodes per seed):
#
# - **The evaluation alone moves nothing.** With our demonstrations and observation, BC stays
#   at 100% on every seed under the authors' samplers at ratio 1.25 and their any-step rule
#   (row b).
# - **The data moves BC the most.** Demonstrations from a controller that follows the
#   authors' script drop BC to 37.7 ± 2.3% (every seed 35-39%, a paired change of −62 points).
#   Those demonstrations end at the first success, so the policy never sees how to hold the block. Scored at the last step it reaches the goal in 1.3% of episodes.
# - **Their 16-number observation then brings BC back to 80.7 ± 4.5%** (+41 to +46 points
#   over row c on every seed), near the paper's 69.15 ± 5.00%. Why dropping the velocities helps this much we have
#   not measured.
# - **On MAZE no single deviation reaches the paper's BC.** The maze2d-medium-v2 rules cost
#   1.3 ± 2.5 points, and with the 0.2 offset 5.3 ± 2.1, leaving BC at 88.7 ± 3.2% against
#   the paper's 79.35%.
#
# So the authors' protocol makes FETCHPICK a task where BC is off the ceiling and DBC's effect could show. Table 1 above is run under it (5 seeds), and there DBC does not beat
# BC. Of the three parts of the protocol, the data moved BC the most on FETCHPICK (row c);
# on MAZE, the 0.2 offset of D4RL's particle. A companion check, `dm_depth`, trains DBC on
# MAZE with the authors' ε-network (step embeddings after 3 hidden layers instead of our 4):
#

# %% tags=["hide-input"]
depth = chapters.stored("dm_depth")
if depth is not None:
    display(chapters.table(protocol_study.dm_depth_table(depth[0])))

# %% [markdown]
# With three seeds the two networks are within each other's spread (93.7 ± 0.6 against 91.0 ± 3.5; seed by seed 94/94/93 against 87/93/93). The depth is not what separates our
# DBC from the paper's.
#

# %% [markdown]
# ## What HANDROTATE would take
#
# HANDROTATE is defined (`envs.get_task("hand_rotate")`: 61 observations + a 7-D goal
# orientation, 20 joint commands, 100 steps), but nothing here can produce its
# demonstrations. No scripted controller rotates a block in a 24-DoF hand. The authors trained a SAC agent {cite}`haarnoja2018sac` for 10 million environment steps and recorded
# 10k pairs (515 episodes) from it. At the ~700 steps per second the environment runs on
# one core, 10M steps are four hours of simulation alone. SAC's gradient updates
# (one per step, on networks of 256 units) would take days on a laptop CPU: a GPU job.
# With such an expert saved as `Demonstrations`, the task needs no code of its own here:
# `evaluate_task` and the four methods already handle it. Expect Implicit BC to struggle,
# as in the paper: its derivative-free search over 20 action dimensions with 1,000 samples
# covers the box very thinly.
#
# ## Summary
#
# - Table 1 compares four ways to imitate: one action per state (BC), an energy landscape
#   searched at each step (Implicit BC), a conditional denoising process (Diffusion
#   Policy), and BC guided by a diffusion model of the joint (DBC).
# - DBC pays for its diffusion model at training time only; at inference it is a BC
#   policy, one forward pass per step. Implicit BC pays $4N$ energy evaluations, Diffusion
#   Policy $T = 50$ sequential denoising passes.
# - Our Fetch demonstrations come from scripted controllers that reach the goal in every
#   episode we checked; MAZE and WALKER use the authors' published data.
# - Table 1 is run under the authors' protocols with 5 seeds. There, by the book's rule, DBC > BC on MAZE is contradicted by these 5 seeds (−1.6 points, [−3.0, −0.2]; not after Holm's correction over Table 1's 12 comparisons). By the evidence rule it is decided by the 10-seed run instead: inconclusive (−1.9, [−4.4, +0.6]). DBC > BC is also inconclusive on FETCHPICK (BC off the ceiling, near the paper's, DBC not ahead) and FETCHPUSH (both at the ceiling). The WALKER tie is inconclusive (one BC seed collapsed). DBC > Implicit BC is reproduced on all four tasks (on the Fetch tasks not after Holm's correction). DBC > Diffusion Policy is reproduced on MAZE and WALKER only (inconclusive on the Fetch tasks). Our Implicit BC, unlike the paper's, stays below BC on the goal tasks too, and collapses on
#   WALKER.
# - Under our first protocol (3 seeds) BC sat at the ceiling on MAZE and FETCHPICK. The authors' protocol moves it toward the paper's BC on both, and their demonstrations, not
#   their evaluation, are what moves it on FETCHPICK. Both baselines were far below the
#   paper's there, partly for our budget. Diffusion Policy on FETCHPICK needed four times the steps; Implicit BC gains from a wider search, but most of its gap lies in its
#   energy networks.
# - The numbers above say which budget and protocol produced them; compare with the paper
#   only where the full budget's results exist.
#
# ## Exercises
#
# 1. **Counting the cost.** Per environment step, how many network evaluations do BC, DBC,
#    Implicit BC (with 1,000 samples and 3 rounds) and Diffusion Policy make, and how many
#    of them are sequential? Which would you expect to gain most from a GPU?
# 2. **Several modes.** Train BC and Diffusion Policy on actions that are $-1$ or $+1$ with
#    equal odds whatever the state. What does each predict?
# 3. **Holding still.** The push expert stops once the block is within 2 cm of the goal.
#    What would BC learn from demonstrations that end at the first success instead?
# 4. **The baselines' budgets.** (a) Train Diffusion Policy on FETCHPICK with this
#    budget's steps and with four times as many, from the same seed, and evaluate both.
#    What does the final loss say, and what does it mean for reading the Diffusion Policy
#    row of Table 1? (b) A wider search lifts seed 1 of Implicit BC on FETCHPICK by 13
#    points but seed 2 by only 4. Without training anything new, how could you tell, state
#    by state, a search that misses the energy's minimum from an energy whose minimum is
#    not the expert's action?

# %% [markdown] tags=["solution"]
# :::{dropdown} Solution 1
# BC and DBC: 1 evaluation, sequential depth 1. Implicit BC: $4 \times 1000 = 4000$ energy
# evaluations per state, in 4 sequential batched calls. Diffusion Policy: 50, all
# sequential. On a GPU a batch of 4000 costs about as much as a batch of 1, so Implicit BC gains most and Diffusion Policy's 50 sequential calls dominate. The paper's DBC/DP ratio
# (22.3) is far larger than DBC/IBC (3.1). On a CPU the batch size costs time too, so
# Implicit BC can be the slowest there.
# :::

# %% tags=["solution", "hide-cell"]
from dbc_lite.core.policy import train_policy

rng = np.random.default_rng(0)
n = 2000
modes = demonstrations.Demonstrations(
    rng.standard_normal((n, 1)), (np.where(rng.random(n) < 0.5, -1.0, 1.0)
                                  + 0.1 * rng.standard_normal(n))[:, None], [n])
bc_model, _ = train_policy(modes, 300, 1e-3, width=64, depth=2, progress=False)
dp_model, _ = diffusion_policy.train_diffusion_policy(modes, 600, 1e-3, batch_size=256,
                                                      width=128, depth=2, progress=False)
probe = rng.standard_normal((1000, 1)).astype(np.float32)
bc_actions, dp_actions = bc_model.act(probe)[:, 0], dp_model.act(probe)[:, 0]
print(f"BC: mean action {bc_actions.mean():+.2f}, spread {bc_actions.std():.2f}")
print(f"Diffusion Policy: {np.mean(dp_actions < 0):.0%} of samples negative, "
      f"{np.mean(np.abs(dp_actions) < 0.5):.0%} between the modes")

# %% [markdown] tags=["solution"]
# :::{dropdown} Solution 2
# BC's squared error is minimized by the mean, so it predicts an action near 0, which no
# expert ever took. Diffusion Policy samples either mode, about half the time each, and
# almost never in between (the code cell above measures both). Implicit BC would also find
# one of the two modes. This is the case the generative baselines are built for; DBC keeps
# BC's single action, but its diffusion loss penalizes actions the joint model finds
# unlikely.
# :::

# %% [markdown] tags=["solution"]
# :::{dropdown} Solution 3
# Such demonstrations never show what to do once the block is at the goal. So a policy scored at the episode's end would keep pushing from states it has never seen, and often knock the block past the goal. Success *during* the episode (the authors' metric) would
# stay high while success at the end would drop. Keeping whole episodes, with the expert
# holding still, shows the policy what to do there.
# :::

# %% [markdown] tags=["solution"]
# :::{dropdown} Solution 4
# (a) The loss keeps falling well past the budget's steps, and on FETCHPICK the success rate with it. In the stored runs, 10,000 steps leave Diffusion Policy at 8.0 ± 3.6% and 40,000
# steps bring it to 97.3 ± 1.2% (experiment `dp_steps`). A row of Table 1 compares methods at *one* budget. A method that needs more steps than the budget gives is not shown at
# its best, and the comparison then says more about the budget than about the method. The
# table of `dp_steps` above gives the stored runs (3 seeds; about 3 minutes of training a
# seed at 40,000 steps on one core).
#
# (b) On the demonstrations' own states, compare two energies: $E(s, a)$ of the expert's action
# and $E(s, \hat a)$ of the action the search returns. Where $E(s, \hat a) > E(s, a)$,
# the model ranks the expert's action better and the search missed it: more samples would
# help there. Where $E(s, \hat a) < E(s, a)$, the search did its job and the model
# prefers another action: no search can fix that state, only a better energy. The share of
# states of each kind, per seed, tells how much of a seed's failure is the search's.
# `ImplicitBC.energy` and `ibc.dfo_argmin` give you both numbers in a few lines;
# `baseline_checks.search_missed` is this measurement, and `ibc_search` reports it above.
# :::
