"""Mutation check: does a test fail when the behaviour it names breaks?

Each mutation below changes one piece of the library's behaviour (an equation's sign, a
seed, a schedule...). For each, in turn, the script copies the repository (its tracked
and untracked, not ignored files) into a temporary folder, applies the mutation there,
runs the tests that should catch it, and reports whether they failed ("killed") or all
passed ("SURVIVED"). The working tree is never modified.

Usage::

    OMP_NUM_THREADS=1 .venv/bin/python tools/mutation_check.py            # all mutations
    .venv/bin/python tools/mutation_check.py --list                       # their names
    .venv/bin/python tools/mutation_check.py dm_loss_no_hinge eq5_sign    # some of them

Exits with status 1 when a mutation survives, 2 when a mutation no longer applies (its
text is not found exactly once: the code moved on and the list needs updating) or the
unmutated tests fail.
"""

from __future__ import annotations

import argparse
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


@dataclass(frozen=True)
class Mutation:
    """One behavioural change to the library and the tests that should notice it.

    Attributes:
        name: short identifier.
        path: the file to change, relative to the repository root.
        edits: ``(old, new)`` text replacements; each ``old`` must occur exactly once.
        tests: pytest node ids or files (relative to the root) that should fail.
        what: the behaviour that breaks, in words.
        env: environment variables the tests run with (a simulated other kind of CPU).
    """

    name: str
    path: str
    edits: tuple[tuple[str, str], ...]
    tests: tuple[str, ...]
    what: str
    env: tuple[tuple[str, str], ...] = ()


# ATen's portable kernels instead of this CPU's vector ones: float rounding of a reader's
# machine of another kind, where the smoke references cannot match row by row.
FOREIGN_CPU = (("ATEN_CPU_CAPABILITY", "default"),)
MAZE_REFERENCE = "tests/test_results.py::test_reproduce_smoke_writes_results_with_provenance"


MUTATIONS: tuple[Mutation, ...] = (
    # ------------------------------------------------------ the core's mutations
    Mutation(
        "dm_loss_no_hinge", "dbc_lite/core/guide.py",
        (("    return torch.clamp(l_agent - l_expert, min=0.0)\n\n\nclass DiffusionGuide",
          "    return l_agent - l_expert\n\n\nclass DiffusionGuide"),),
        ("tests/test_dm_loss.py",),
        "Eq. 5 without max(·, 0)"),
    Mutation(
        "run_maze_dbc_without_guide", "dbc_book/experiments/maze.py",
        (("guide=guide if run.lam > 0 else None, lam=run.lam, bc=run.bc,",
          "guide=None, lam=0.0, bc=run.bc,"),),
        ("tests/test_maze_experiment.py::test_run_maze_trains_dbc_rows_with_the_guide",),
        "the MAZE experiment's DBC rows (train_runs) are plain BC"),
    Mutation(
        "ddpm_sample_sign", "dbc_lite/core/diffusion.py",
        (("x = (x - b / (1.0 - ab).sqrt() * eps_hat) / a.sqrt()",
          "x = (x + b / (1.0 - ab).sqrt() * eps_hat) / a.sqrt()"),),
        ("tests/test_diffusion.py",),
        "the reverse step of DDPM sampling adds the predicted noise"),
    Mutation(
        "evaluate_expert_seeds", "dbc_lite/evaluation.py",
        (("reset(batch, i, episode_seed(seed, i), i)", "reset(batch, i, seed * 100_003 + i, i)"),
         ("reset(batch, i, episode_seed(seed, next_episode), next_episode)",
          "reset(batch, i, seed * 100_003 + next_episode, next_episode)")),
        ("tests/test_policy.py",),
        "evaluation episodes are reset with the expert's collection seeds"),
    Mutation(
        "evaluate_task_ignores_seed", "dbc_lite/evaluation.py",
        (("env.reset(seed=episode_seed(seed, k))", "env.reset(seed=episode_seed(0, k))"),
         ("envs[i].reset(seed=episode_seed(seed, next_episode))",
          "envs[i].reset(seed=episode_seed(0, next_episode))")),
        ("tests/test_benchmark_tasks.py::test_evaluate_task_scores_the_expert_and_is_seeded",
         "tests/test_benchmark_tasks.py::test_evaluate_task_starts_episode_k_from_its_evaluation_seed"),
        "evaluate_task runs the same episodes whatever its seed"),
    Mutation(
        "ibc_search_other_search", "dbc_book/experiments/baseline_checks.py",
        (("model.n_samples = n_samples\n        model.generator.manual_seed(seed)",
          "model.n_samples = 1\n        model.generator.manual_seed(seed + 1)"),),
        ("tests/test_baseline_checks.py::"
         "test_ibc_search_repeats_table1s_cell_at_the_budgets_own_search_size",),
        "ibc_search evaluates with 1 search sample and another generator seed"),
    Mutation(
        "ibc_search_other_generator_seed", "dbc_book/experiments/baseline_checks.py",
        (("model.n_samples = n_samples\n        model.generator.manual_seed(seed)",
          "model.n_samples = n_samples\n        model.generator.manual_seed(seed + 1)"),),
        ("tests/test_baseline_checks.py::"
         "test_ibc_search_repeats_table1s_cell_at_the_budgets_own_search_size",),
        "ibc_search's search draws differ from Table 1's (same search size)"),
    Mutation(
        "dp_schedule_geometric", "dbc_lite/baselines/diffusion_policy.py",
        (("return torch.linspace(beta_start, beta_end, n_steps)",
          "return torch.logspace(math.log10(beta_start), math.log10(beta_end), n_steps)"),),
        ("tests/test_baselines.py::test_diffusion_policy_schedule_is_pearce_et_al",
         "tests/test_baselines.py::test_diffusion_policy_reproduces_a_bimodal_action_distribution"),
        "Diffusion Policy's linear β schedule made geometric"),
    Mutation(
        "plot_generalization_swapped", "dbc_book/plotting.py",
        (("ok = [t for t, s in zip(trajectories, success) if s]",
          "ok = [t for t, s in zip(trajectories, success) if not s][:1]"),
         ("bad = [t for t, s in zip(trajectories, success) if not s]",
          "bad = [t for t, s in zip(trajectories, success) if s]")),
        ("tests/test_generalization_spiral.py::test_generalization_and_spiral_figures_draw_without_a_display",
         "tests/test_generalization_spiral.py::test_generalization_figure_draws_each_outcome_in_its_colour"),
        "Fig. 4a draws reached episodes as failed (and drops trajectories)"),
    # -------------- a change of method fails the reference check on another kind of CPU
    Mutation(
        "foreign_cpu_dm_loss_no_hinge", "dbc_lite/core/guide.py",
        (("    return torch.clamp(l_agent - l_expert, min=0.0)\n\n\nclass DiffusionGuide",
          "    return l_agent - l_expert\n\n\nclass DiffusionGuide"),),
        (MAZE_REFERENCE,),
        "Eq. 5 without max(·, 0), where the rows cannot match the reference (another CPU)",
        FOREIGN_CPU),
    Mutation(
        "foreign_cpu_dbc_trained_as_bc", "dbc_book/experiments/maze.py",
        (("guide=guide if run.lam > 0 else None, lam=run.lam, bc=run.bc,",
          "guide=None, lam=0.0, bc=run.bc,"),),
        (MAZE_REFERENCE,),
        "the MAZE experiment's DBC rows trained as BC, where the rows cannot match the "
        "reference (another CPU)", FOREIGN_CPU),
    # ------------------------------------------------------------------ and more
    Mutation(
        "eq5_sign", "dbc_lite/core/guide.py",
        (("    return torch.clamp(l_agent - l_expert, min=0.0)\n\n\nclass DiffusionGuide",
          "    return torch.clamp(l_expert - l_agent, min=0.0)\n\n\nclass DiffusionGuide"),),
        ("tests/test_dm_loss.py",),
        "Eq. 5 as max(L_expert − L_agent, 0)"),
    Mutation(
        "dm_loss_expert_fresh_noise", "dbc_lite/core/guide.py",
        (("l_expert = ddpm.diffusion_loss(torch.cat([states, expert_actions], 1), n, eps)",
          "l_expert = ddpm.diffusion_loss(torch.cat([states, expert_actions], 1), "
          "generator=generator)"),),
        ("tests/test_dm_loss.py",),
        "L_expert drawn with other noise and steps than L_agent (Eq. 3-4)"),
    Mutation(
        "antithetic_not_mirrored", "dbc_lite/core/diffusion.py",
        (("torch.cat([half, n_steps - 1 - half])[:batch]", "torch.cat([half, half])[:batch]"),),
        ("tests/test_diffusion.py",),
        "the second half of the steps repeats the first instead of mirroring it"),
    Mutation(
        "q_sample_swapped", "dbc_lite/core/diffusion.py",
        (("return ab.sqrt() * x0 + (1.0 - ab).sqrt() * eps",
          "return (1.0 - ab).sqrt() * x0 + ab.sqrt() * eps"),),
        ("tests/test_diffusion.py",),
        "forward noising with the weights of x_0 and ε swapped"),
    Mutation(
        "diffusion_loss_sum", "dbc_lite/core/diffusion.py",
        (("per_sample = (self.eps_net(self.q_sample(x0, n, eps), n) - eps).pow(2).mean(-1)",
          "per_sample = (self.eps_net(self.q_sample(x0, n, eps), n) - eps).pow(2).sum(-1)"),),
        ("tests/test_diffusion.py",),
        "L_diff summed over dimensions instead of averaged"),
    Mutation(
        "sample_noise_beta", "dbc_lite/core/diffusion.py",
        (("x = x + b.sqrt() * torch.randn(x.shape, generator=generator, device=on)",
          "x = x + b * torch.randn(x.shape, generator=generator, device=on)"),),
        ("tests/test_diffusion.py",),
        "sampling noise of standard deviation β_n instead of sqrt(β_n)"),
    Mutation(
        "sigmoid_schedule_range", "dbc_lite/core/diffusion.py",
        (("torch.linspace(-6.0, 6.0, n_steps, dtype=torch.float64)",
          "torch.linspace(-3.0, 3.0, n_steps, dtype=torch.float64)"),),
        ("tests/test_diffusion.py",),
        "the sigmoid β schedule over [−3, 3] instead of [−6, 6]"),
    Mutation(
        "train_policy_ignores_lambda", "dbc_lite/core/policy.py",
        (("total = (l_bc if bc else 0.0) + lam * l_dm",
          "total = (l_bc if bc else 0.0) + l_dm"),),
        ("tests/test_policy.py",),
        "Eq. 6 without λ"),
    Mutation(
        "gradient_clip_removed", "dbc_lite/core/nets.py",
        (("    nn.utils.clip_grad_norm_(params, max_norm)\n", ""),),
        ("tests/test_ablations.py::test_batched_training_equals_one_by_one",
         "tests/test_policy.py"),
        "training steps without the gradient clip at 0.5"),
    Mutation(
        "normalizer_std_ignored", "dbc_lite/core/demonstrations.py",
        (("z = ((x - self.mean) / (self.std + self.EPS)).clamp(-self.CLAMP, self.CLAMP)",
          "z = (x - self.mean).clamp(-self.CLAMP, self.CLAMP)"),),
        ("tests/test_data.py", "tests/test_policy.py::test_policy_act_denormalizes"),
        "the normalizer subtracts the mean but does not divide by the std"),
    Mutation(
        "normalizer_clamp_removed", "dbc_lite/core/demonstrations.py",
        (("z = ((x - self.mean) / (self.std + self.EPS)).clamp(-self.CLAMP, self.CLAMP)",
          "z = (x - self.mean) / (self.std + self.EPS)"),),
        ("tests/test_data.py",),
        "normalized values are no longer clamped to ±10"),
    Mutation(
        "episode_seed_collides", "dbc_lite/evaluation.py",
        (("return (seed + 10_000) * 100_003 + k", "return seed * 100_003 + k"),),
        ("tests/test_policy.py",),
        "evaluation seeds equal to the expert's collection seeds"),
    Mutation(
        "evaluate_success_always", "dbc_lite/evaluation.py",
        (("self.success[k], self.lengths[k] = reached, length",
          "self.success[k], self.lengths[k] = True, length"),),
        ("tests/test_policy.py",),
        "every episode counted as a success"),
    Mutation(
        "dp_sample_sign", "dbc_lite/baselines/diffusion_policy.py",
        # Its sampler is diffusion.ancestral_sample, shared with DBC's DDPM: negating the
        # ε it is given is its reverse step adding the predicted noise, for DP alone.
        (("return ancestral_sample(lambda a, n: self.eps_net(a, n, states),",
          "return ancestral_sample(lambda a, n: -self.eps_net(a, n, states),"),),
        ("tests/test_baselines.py",),
        "Diffusion Policy's reverse step adds the predicted noise"),
    Mutation(
        "dfo_argmax", "dbc_lite/baselines/ibc.py",
        (("best = energy(s, actions).argmin(dim=1)", "best = energy(s, actions).argmax(dim=1)"),),
        ("tests/test_baselines.py",),
        "Implicit BC's search returns the highest energy"),
    Mutation(
        "dfo_resample_sign", "dbc_lite/baselines/ibc.py",
        (("probs = torch.softmax(-energy(s, actions), dim=1)",
          "probs = torch.softmax(energy(s, actions), dim=1)"),),
        ("tests/test_baselines.py",),
        "Implicit BC's search resamples toward high energy"),
    Mutation(
        "info_nce_wrong_label", "dbc_lite/baselines/ibc.py",
        (("return nn.functional.cross_entropy(logits, torch.zeros(batch, dtype=torch.long,",
          "return nn.functional.cross_entropy(logits, torch.ones(batch, dtype=torch.long,"),),
        ("tests/test_baselines.py",),
        "InfoNCE's label points at a counter-example"),
    Mutation(
        "expert_preference_reversed", "dbc_lite/guides/common.py",
        (("return float((pos < neg).double().mean() + 0.5 * (pos == neg).double().mean())",
          "return float((pos > neg).double().mean() + 0.5 * (pos == neg).double().mean())"),),
        ("tests/test_ablations.py::test_guide_scores_expert_pairs_better_than_shuffled",),
        "the preference counts the corrupted action's wins"),
    Mutation(
        "ebm_loss_no_abs", "dbc_lite/guides/ebm.py",
        (("return (self.energies(states, agent_actions) - e_expert).abs().mean()",
          "return (self.energies(states, agent_actions) - e_expert).mean()"),),
        ("tests/test_ablations.py::test_ebm_and_gan_losses_follow_their_equations",
         "tests/test_ablations.py"),
        "L_EBM without the absolute value"),
    Mutation(
        "gan_loss_sign", "dbc_lite/guides/gan.py",
        (("return F.softplus(-self.logits(states, agent_actions)).mean()",
          "return F.softplus(self.logits(states, agent_actions)).mean()"),),
        ("tests/test_ablations.py::test_ebm_and_gan_losses_follow_their_equations",
         "tests/test_ablations.py"),
        "the GAN's generator loss pushes the policy away from expert-like pairs"),
    # ------------------------------------------- the authors' own loop (part d)
    Mutation(
        "authors_loop_book_gain", "dbc_book/authors_training.py",
        (("HIDDEN_GAIN = math.sqrt(2)", "HIDDEN_GAIN = 5 / 3"),),
        ("tests/test_authors_training.py",),
        "the authors' hidden layers initialized with Tanh's gain"),
    Mutation(
        "authors_loop_draws_with_replacement", "dbc_book/authors_training.py",
        (("perm = torch.randperm(n, generator=generator, device=generator.device)",
          "perm = torch.randint(0, n, (n,), generator=generator, device=generator.device)"),),
        ("tests/test_authors_training.py",),
        "the authors' epochs drawn with replacement"),
    Mutation(
        "authors_loop_default_eps", "dbc_book/authors_training.py",
        (("lr=lr, eps=ADAM_EPS, fused=True)", "lr=lr, fused=True)"),),
        ("tests/test_authors_training.py",),
        "the authors' loop with PyTorch's Adam eps"),
    # ------------------------------------------- statistics and verdicts of the book
    Mutation(
        "interval_level", "dbc_book/stats.py",
        # The interval at 2·level − 1 (90% for 95%): the wrong quantiles of t.
        (("low, high = stats.ttest_1samp(d, 0.0, axis=-1).confidence_interval(CONFIDENCE)",
          "low, high = stats.ttest_1samp(d, 0.0, axis=-1).confidence_interval("
          "2 * CONFIDENCE - 1)"),),
        ("tests/test_stats.py", "tests/test_verdict_rule.py"),
        "the rule's interval at the wrong level"),
    Mutation(
        "success_ci_all_variants", "dbc_book/stats.py",
        (("(df.method == method) &\n               (df.variant == variant)]",
          "(df.method == method)]"),),
        ("tests/test_stats.py",),
        "success_ci pools every variant of a method"),
    Mutation(
        "summarize_std_is_var", "dbc_book/stats.py",
        # summarize's statistics are stats.seed_stats's.
        (('.agg(mean="mean", std="std", seeds="count").reset_index())',
          '.agg(mean="mean", std="var", seeds="count").reset_index())'),),
        ("tests/test_stats.py",),
        "summarize reports the variance as the std"),
    Mutation(
        "score_grid_steps_per_point", "dbc_lite/guides/landscape.py",
        (("n = torch.randint(0, guide.ddpm.n_steps, (1,), generator=g, device=on).expand(len(x))",
          "n = torch.randint(0, guide.ddpm.n_steps, (len(x),), generator=g, device=on)"),),
        ("tests/test_diffusion.py",),
        "the loss landscape draws other steps at each grid point"),
    Mutation(
        "score_grid_raw_actions", "dbc_lite/guides/landscape.py",
        (("x = torch.cat([states, action_normalizer.normalize(actions)], 1)",
          "x = torch.cat([states, actions], 1)"),),
        ("tests/test_diffusion.py",),
        "the loss landscape scores raw, unnormalized actions"),
    Mutation(
        "claims_ignore_paper_direction", "dbc_book/experiments/generative_models.py",
        # Table 2's ordering of a guide with BC against BC alone follows the paper's means.
        (("        if pa > pb:\n", "        if True:\n"),),
        ("tests/test_claims_tables.py",),
        "a guide with BC is claimed above BC alone, whichever way the paper has it"),
    Mutation(
        "table2_best_guide_by_paper", "dbc_book/experiments/generative_models.py",
        (('ours("DM", kind), ours(g, kind)) for g in GUIDES if g != "DM"]',
          'ours("DM", kind), ours(g, kind)) for g in GUIDES if g != "DM" and '
          'theirs(g, kind) == max(theirs(h, kind) for h in GUIDES if h != "DM")]'),),
        ("tests/test_claims_tables.py",),
        "DM is compared with the paper's best other guide only, not with every other guide"),
    Mutation(
        "lambda_best_excludes_nothing", "dbc_book/experiments/ablations.py",
        (("for lam in lams if lam != 5.0]", "for lam in lams]"),),
        ("tests/test_claims_tables.py",),
        "λ = 5 also compared with itself (\"λ=5 > λ=5\")"),
    Mutation(
        "generalization_seen_unseen_swapped", "dbc_book/experiments/generalization.py",
        (("f\"{success('BC', unseen)} ({success('BC', seen)})\"",
          "f\"{success('BC', seen)} ({success('BC', unseen)})\""),),
        ("tests/test_claims_tables.py",),
        "π_BC's row shows seen-goal success as unseen"),
    Mutation(
        "spiral_new_starts_for_training", "dbc_book/experiments/spiral.py",
        (("f\"{value('BC', 'training starts', dist)}; {value('BC', 'new starts', dist)}\"",
          "f\"{value('BC', 'new starts', dist)}; {value('BC', 'new starts', dist)}\""),),
        ("tests/test_claims_tables.py",),
        "π_BC's trajectory distance from new starts shown for the training starts"),
)


def repo_files(root: Path) -> list[str]:
    """Tracked and untracked (not ignored) files: the tree as a fresh clone plus local work."""
    out = subprocess.run(["git", "ls-files", "-z", "--cached", "--others", "--exclude-standard"],
                         cwd=root, capture_output=True, check=True).stdout
    return [p for p in out.decode().split("\0") if p and (root / p).is_file()]


def copy_repo(root: Path, dest: Path) -> None:
    for rel in repo_files(root):
        target = dest / rel
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(root / rel, target)


def apply(mutation: Mutation, tree: Path) -> str:
    """Apply ``mutation`` in ``tree``; returns the original text of the file.

    Raises:
        LookupError: an ``old`` text is not found exactly once.
    """
    path = tree / mutation.path
    original = text = path.read_text()
    for old, new in mutation.edits:
        count = text.count(old)
        if count != 1:
            raise LookupError(f"{mutation.name}: {old!r} occurs {count} times in {mutation.path}")
        text = text.replace(old, new)
    path.write_text(text)
    return original


def test_env(tree: Path) -> dict[str, str]:
    env = dict(os.environ, PYTHONPATH=str(tree), OMP_NUM_THREADS=os.environ.get(
        "OMP_NUM_THREADS", "1"), DBC_LITE_BUDGET="smoke", MPLBACKEND="Agg")
    env.pop("CI", None)  # a missing dataset skips here; the mutation check is not CI
    data = os.environ.get("DBC_LITE_DATA_DIR") or str(ROOT.parent / "shared/datasets/official-dbc")
    if Path(data).is_dir():
        env["DBC_LITE_DATA_DIR"] = str(Path(data).resolve())
    return env


def run_tests(tree: Path, tests: tuple[str, ...], timeout: float,
              env: tuple[tuple[str, str], ...] = ()) -> tuple[int, str]:
    cmd = [sys.executable, "-m", "pytest", "-q", "-x", "-p", "no:cacheprovider", "--tb=line",
           "-rfE", *tests]
    try:
        proc = subprocess.run(cmd, cwd=tree, env={**test_env(tree), **dict(env)},
                              capture_output=True, text=True, timeout=timeout)
    except subprocess.TimeoutExpired:
        return -1, "timeout"
    return proc.returncode, proc.stdout + proc.stderr


def first_failure(output: str) -> str:
    """``test id: file:line: error`` of the first failing test in pytest's output."""
    failed = re.search(r"^(?:FAILED|ERROR) (\S+)", output, re.M)
    where = re.search(r"^(\S+\.py:\d+: .*)$", output, re.M)
    parts = [failed.group(1) if failed else "?", where.group(1) if where else ""]
    return " | ".join(p for p in parts if p)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("names", nargs="*", help="mutations to run (all by default)")
    parser.add_argument("--list", action="store_true", help="list the mutations and exit")
    parser.add_argument("--timeout", type=float, default=900, help="seconds per mutation")
    parser.add_argument("--no-baseline", action="store_true",
                        help="skip the run of the tests on the unmutated copy")
    args = parser.parse_args(argv)
    by_name = {m.name: m for m in MUTATIONS}
    if args.list:
        for m in MUTATIONS:
            print(f"{m.name:32} {m.path:40} {m.what}")
        return 0
    unknown = [n for n in args.names if n not in by_name]
    if unknown:
        parser.error(f"unknown mutations {unknown}; see --list")
    selected = [by_name[n] for n in args.names] if args.names else list(MUTATIONS)

    status = 0
    with tempfile.TemporaryDirectory(prefix="dbc-lite-mutants-") as tmp:
        tree = Path(tmp)
        copy_repo(ROOT, tree)
        probe = subprocess.run([sys.executable, "-c", "import dbc_lite; print(dbc_lite.__file__)"],
                               cwd=tree, env=test_env(tree), capture_output=True, text=True)
        if not probe.stdout.strip().startswith(str(tree)):
            print(f"the copy's dbc_lite is not the one imported: {probe.stdout}{probe.stderr}")
            return 2
        if not args.no_baseline:
            tests = tuple(dict.fromkeys(t for m in selected for t in m.tests))
            code, output = run_tests(tree, tests, args.timeout)
            for env in sorted({m.env for m in selected if m.env}):  # and on the other CPUs
                if code == 0:
                    code, output = run_tests(tree, tuple(dict.fromkeys(
                        t for m in selected if m.env == env for t in m.tests)), args.timeout, env)
            if code != 0:
                print(f"the unmutated tests do not pass ({first_failure(output)}):\n{output[-3000:]}")
                return 2
            print(f"baseline: {len(tests)} test selections pass on the unmutated copy")
        survivors = []
        for m in selected:
            start = time.perf_counter()
            try:
                original = apply(m, tree)
            except LookupError as e:
                print(f"{m.name:32} NOT APPLIED  {e}")
                status = 2
                continue
            try:
                code, output = run_tests(tree, m.tests, args.timeout, m.env)
            finally:
                (tree / m.path).write_text(original)
            seconds = time.perf_counter() - start
            if code == 0:
                survivors.append(m)
                print(f"{m.name:32} SURVIVED     {seconds:5.0f}s  {m.what}; ran {' '.join(m.tests)}")
            elif code == 1:
                print(f"{m.name:32} killed       {seconds:5.0f}s  {first_failure(output)}")
            else:
                print(f"{m.name:32} error ({code})   {seconds:5.0f}s  {first_failure(output) or output[-300:]}")
                status = max(status, 2)
        print(f"\n{len(selected) - len(survivors)} of {len(selected)} mutations killed; "
              f"survivors: {[m.name for m in survivors] or 'none'}")
        if survivors:
            status = max(status, 1)
    return status


if __name__ == "__main__":
    sys.exit(main())
