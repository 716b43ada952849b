"""The paper's eleven claims, C1-C11, and what became of each (the book's page "Claims").

Each claim is split into the parts our experiments test one at a time (C2, for instance,
is DBC against three baselines on two tasks: six parts). A testable part is one row of a
chapter's claims table, so the page and the chapter decide it with the same code and the
same rule (:func:`dbc_book.stats.decide`: paired differences over seeds, their 95%
t interval). A part the stored results cannot test says so and why, with what we
measured where there is something, and never gets a verdict. Everything is read from the
stored ``book`` results at every build, so more seeds change the page with no change here.
The page's Markdown and the landing page's headline: :mod:`dbc_book.claims_markdown`.
"""

from __future__ import annotations

import functools
import os
from dataclasses import dataclass, field
from typing import Callable

import pandas as pd

from dbc_book import paper_numbers
from dbc_book.budget import STORED_BUDGET, in_words
from dbc_book.experiments import (ablations, authors_settings, generalization,
                                  generative_models, maze, paired_studies, spiral, table1)
from dbc_book.stats import MISSING, format_mean_std
from dbc_book.results import load_stored, results_dir

NOT_TESTABLE = "not testable here"
NOT_STORED = "not stored yet"
DECIDED = ("reproduced", "contradicted", "inconclusive")

OVERVIEW_COLUMNS = ["claim", "part", "paper", "ours", "seeds", "mean difference",
                    "95% interval", "verdict", "chapter"]
SUPERSEDED_VERDICT = "superseded"

# The evidence rule, the same on this page and in every chapter: where two stored runs
# test the same part of a claim and the larger one repeats the smaller one's seeds number
# for number and adds more, the larger run decides; the smaller one is shown, marked
# superseded, and not counted. (Part label -> the label of the part that supersedes it.)
SUPERSEDED = {
    "the authors' data, the authors' protocol (Table 1, chapter 8)":
        "the authors' data, the authors' protocol, 10 seeds",
}
EVIDENCE_RULE = ("Where two stored runs test the same part of a claim and the larger one "
                 "repeats the smaller one's seeds number for number and adds more, the "
                 "larger run decides; the smaller one is shown as superseded and not "
                 "counted.")


def verdict_words(verdict: str, rule_verdict: str | None = None,
                  superseded_by: str | None = None, bold: bool = False) -> str:
    """A part's verdict as every page writes it (the Claims page, the landing page's glance
    table and the chapters' claims tables): the rule's verdict, or, for a part the evidence
    rule supersedes, that it is superseded, by which run, and what it says alone; ``bold``
    in Markdown (the Claims page)."""
    mark = "**" if bold else ""
    if superseded_by:
        return f"{mark}{SUPERSEDED_VERDICT}{mark} by {superseded_by} (alone: {rule_verdict})"
    return f"{mark}{verdict}{mark}"


def superseding_run(overview: pd.DataFrame, label: str) -> str:
    """The part ``label`` that supersedes another, as the pages name it: "the 10-seed run"."""
    return f"the {overview[overview.part == label].seeds.iloc[0]}-seed run"


def superseded_rows(experiment: str) -> dict[tuple[str | None, str], str]:
    """The rows of ``experiment``'s claims table that the evidence rule supersedes
    (:data:`SUPERSEDED`), each as ``(task, claim row) -> the run that supersedes it``
    (:func:`superseding_run`), where that run is stored and decided (:func:`claims_overview`).

    Every chapter's verdict table asks (:func:`dbc_book.chapters.show_verdict`), and the
    overview reads every stored result: it is computed once per state of the results
    folder (:func:`_results_state`) for the process."""
    return dict(_superseded_by_experiment(*_results_state()).get(experiment, {}))


def _results_state() -> tuple[str, tuple[tuple[str, int, int], ...]]:
    """The results folder (:func:`dbc_book.results.results_dir`) and the name, size and
    modification time of each stored file in it: a new folder or a rewritten result
    changes it, and it costs a directory listing, not a read."""
    folder = results_dir().resolve()
    if not folder.is_dir():
        return str(folder), ()
    files = ((e.name, e.stat()) for e in os.scandir(folder)
             if e.is_file() and e.name.endswith((".csv", ".json")))
    return str(folder), tuple(sorted((n, st.st_size, st.st_mtime_ns) for n, st in files))


@functools.lru_cache(maxsize=8)
def _superseded_by_experiment(folder: str, files: tuple) -> dict[str, dict]:
    """:func:`superseded_rows` of every experiment, from the overview of ``folder`` in
    the state ``files`` (the cache's key, :func:`_results_state`)."""
    overview = claims_overview()
    parts = {p.label: p for c in CLAIMS for p in c.parts if isinstance(p, Part)}
    found: dict[str, dict] = {}
    for old, new in SUPERSEDED.items():
        part = parts[old]
        rows = overview[overview.part == old]
        if not rows.empty and rows["superseded by"].iloc[0]:
            found.setdefault(part.experiment, {})[(part.task, part.row)] = (
                superseding_run(overview, new))
    return found


# C8's part rerun on maze.pt under the authors' MAZE protocol
NORMALIZATION_RERUN = "the same, the authors' data and MAZE protocol"
# Table 2's two runs: (how a part's label begins, the experiment); the second is on
# maze.pt under the authors' MAZE protocol
TABLE2_RUNS = (("", "generative_models"),
               ("authors' protocol, ", "generative_models_authors_protocol"))


@dataclass(frozen=True)
class Part:
    """One testable part of a claim: the row of a chapter's claims table that decides it.

    ``experiment``: the stored results it reads; ``table``: the chapter's claims function
    (rows -> claims table); ``row``: the text of the row in that table's column "the
    paper's claim" (and, for Table 1, its task); ``label``: how the page names the part;
    ``methods``: for Table 1, stored cell by cell, the two methods it compares (their
    cells must both be stored); ``budget``: the stored budget it reads (``book``, or
    ``paper`` for a part run at the authors' training length).
    """

    label: str
    experiment: str
    table: Callable[[pd.DataFrame], pd.DataFrame]
    row: str
    task: str | None = None
    methods: tuple[str, ...] = ()
    budget: str = STORED_BUDGET


@dataclass(frozen=True)
class Untestable:
    """A part our stored results cannot test, the reason, and what we measured (if any)."""

    label: str
    reason: str
    ours: Callable[[], str] | None = None
    paper: str = MISSING


@dataclass(frozen=True)
class PaperClaim:
    """One of the paper's claims: its id, its statement, where the paper makes it, the
    chapter of the book that tests it, and its parts."""

    id: str
    text: str
    where: str
    chapter: str
    parts: tuple = field(default_factory=tuple)


def _t1(label: str, task: str, other: str, tie: bool = False) -> Part:
    """Table 1's row "DBC > other" (or "DBC ≈ other") on ``task``."""
    row = f"DBC {'≈' if tie else '>'} {other}"
    return Part(label, "benchmark", table1.table1_claims, row, task, ("DBC", other))


def _inference_ratio(baseline: str) -> str:
    found = load_stored("inference", STORED_BUDGET)
    if found is None:
        return MISSING
    df = found[0]
    v = df[(df.metric == "episodes_per_second_ratio") & (df.method == f"DBC / {baseline}")]
    return f"{v.value.mean():.1f}× (one run, seed {v.seed.iloc[0]})" if not v.empty else MISSING


def _dm_samples() -> str:
    found = load_stored("spiral", STORED_BUDGET)
    if found is None:
        return MISSING
    df = found[0]
    v = df[(df.method == "diffusion model") & (df.metric == "fraction_near_points")]
    d = v.groupby("seed")["value"].mean()
    return (f"{format_mean_std(d.mean(), d.std(), 3)} of the samples within "
            f"{spiral.SPIRAL_NEAR} of an action point ({len(d)} seeds)")


def _ratio(baseline: str) -> str:
    s = paper_numbers.INFERENCE_EPISODES_PER_SECOND
    return f"{s['DBC'] / s[baseline]:.1f}× ({s['DBC']} vs {s[baseline]} episodes/s)"


_T = "the paper's claim"
CLAIMS: tuple[PaperClaim, ...] = (
    PaperClaim("C1", "DBC > BC on MAZE", "Table 1", "03_dbc", (
        Part("our expert's data, our MAZE rules", "maze", maze.maze_claims,
             "DBC (λ=5) > BC, our expert's data"),
        Part("the authors' data (maze.pt), our MAZE rules", "maze",
             maze.maze_claims, "DBC (λ=5) > BC, the authors' data"),
        _t1("the authors' data, the authors' protocol (Table 1, chapter 8)", "maze", "BC"),
        # Table 1's cell with 10 seeds, where 3 or 5 cannot decide a gap of a few points
        Part("the authors' data, the authors' protocol, 10 seeds", "maze_power",
             paired_studies.maze_power_claims, paired_studies.MAZE_POWER_CLAIM),
        # The same with the authors' own pieces, one group at a time (chapter 3)
        Part("(a) the authors' λ = 30 and DDPM architecture, full budget", "authors_settings",
             authors_settings.claims, authors_settings.claim_text("book", "a")),
        Part("(b) the authors' λ = 30 and trained maze_ddpm.pt, full budget",
             "authors_settings", authors_settings.claims,
             authors_settings.claim_text("book", "b")),
        Part("(c) the authors' λ, maze_ddpm.pt and training length",
             "authors_settings", authors_settings.claims,
             authors_settings.claim_text("paper", "c"), budget="paper"),
        Part("(b2) (b) at the authors' learning rate, full budget", "authors_settings",
             authors_settings.claims, authors_settings.claim_text("book", "b2")),
        Part("(d) (c) trained by the authors' own loop: their optimizer, initialization "
             "and minibatches", "authors_settings", authors_settings.claims,
             authors_settings.claim_text("paper", "d"), budget="paper"),
    )),
    PaperClaim("C2", "DBC > BC, Implicit BC and Diffusion Policy on FETCHPICK and FETCHPUSH",
               "Table 1", "08_benchmark", tuple(
                   _t1(f"{name}: DBC > {other}", task, other)
                   for task, name in (("fetch_pick", "FETCHPICK"), ("fetch_push", "FETCHPUSH"))
                   for other in ("BC", "Implicit BC", "Diffusion Policy"))),
    PaperClaim("C3", "DBC ≈ BC on WALKER (DBC performs competitively)", "Table 1, Section 5.3",
               "08_benchmark", (_t1("WALKER: DBC ≈ BC (return)", "walker", "BC", tie=True),)),
    PaperClaim("C4", "Implicit BC collapses on high-dimensional actions (HANDROTATE, 20-D; "
               "WALKER, 6-D), where DBC does not", "Section 5.3", "08_benchmark", (
                   Untestable("HANDROTATE (20-D actions): DBC > Implicit BC",
                              "no HANDROTATE demonstrations here: the authors published none "
                              "(their expert is a SAC agent trained for 10 million steps) and "
                              "no scripted controller rotates the block, so no method was run "
                              "on it",
                              paper=f"{paper_numbers.TABLE1[('DBC', 'hand_rotate')][0]:.2f} vs "
                                    f"{paper_numbers.TABLE1[('Implicit BC', 'hand_rotate')][0]:.2f}"),
                   _t1("WALKER (6-D actions): DBC > Implicit BC (return)", "walker",
                       "Implicit BC"),
               )),
    # C5 and C6: Table 2 on our expert's data and rules, then on maze.pt under the authors'
    # MAZE protocol (chapter 6)
    PaperClaim("C5", "the diffusion model is the best guide, with and without BC", "Table 2",
               "06_generative_models", tuple(
                   Part(f"{where}{kind}: DM > {g}", experiment,
                        generative_models.table2_claims,
                        f"DM {kind} > {g} {kind} (DM is the best guide)")
                   for where, experiment in TABLE2_RUNS
                   for kind in ("with BC", "without BC") for g in ("EBM", "VAE", "GAN"))),
    PaperClaim("C6", "every guide improves when BC is added", "Table 2", "06_generative_models",
               tuple(Part(f"{where}{g}: with BC > without BC", experiment,
                          generative_models.table2_claims, f"{g}: with BC > without BC")
                     for where, experiment in TABLE2_RUNS
                     for g in ("EBM", "VAE", "GAN", "DM"))),
    PaperClaim("C7", "λ = 5 is the best λ", "Table 3, Section 5.6.1", "07_ablations", tuple(
        Part(f"λ=5 > λ={lam}", "lambda", ablations.lambda_claims,
             f"λ=5 > λ={lam} (λ=5 is the best λ)") for lam in (1, 2, 10, 20))),
    PaperClaim("C8", "normalizing by the expert's diffusion loss helps", "Section 5.6.2",
               "07_ablations", (
                   Part("DBC with L_DM > DBC with L_agent alone", "normalization",
                        ablations.normalization_claims,
                        "DBC with L_DM (Eq. 5) > DBC with L_agent alone"),
                   # the same on maze.pt under the authors' MAZE protocol (chapter 7)
                   Part(NORMALIZATION_RERUN,
                        "normalization_authors_protocol", ablations.normalization_claims,
                        "DBC with L_DM (Eq. 5) > DBC with L_agent alone"),)),
    PaperClaim("C9", "π_BC fails on unseen goals, while π_DM extrapolates", "Section 5.4, "
               "Fig. 4a", "04_generalization", (
                   Part("π_BC: success on seen goals > on unseen goals", "generalization",
                        generalization.generalization_verdicts,
                        "π_BC: seen goals > unseen goals (π_BC fails on the unseen goals)"),
                   Part("unseen goals: π_DM > π_BC", "generalization",
                        generalization.generalization_verdicts,
                        "π_DM > π_BC on the unseen goals (π_DM extrapolates)"),
                   # the stricter test: stopping at the nearest seen goal scores 0 there
                   Part("stricter test: π_BC, seen goals > unseen goals",
                        "generalization_strict", generalization.generalization_verdicts,
                        "π_BC: seen goals > unseen goals (π_BC fails on the unseen goals)"),
                   Part("stricter test: unseen goals, π_DM > π_BC", "generalization_strict",
                        generalization.generalization_verdicts,
                        "π_DM > π_BC on the unseen goals (π_DM extrapolates)"),
               )),
    PaperClaim("C10", "the diffusion model struggles on the spiral, while π_BC follows it",
               "Section 5.4, Fig. 4b-c", "05_manifold_overfitting", (
                   Part("distance to the expert's trajectories: π_DM > π_BC (training starts)",
                        "spiral", spiral.spiral_verdicts,
                        "π_DM's distance to the expert's trajectories > π_BC's, training "
                        "starts"),
                   Untestable("the diffusion model's action samples miss the four action "
                              "points", "a property of one model per seed with nothing to "
                              "pair it with, and the paper states no threshold: the rule "
                              "decides comparisons, not this", _dm_samples,
                              paper="figure only (Fig. 4b)"),
               )),
    PaperClaim("C11", "DBC infers 3× faster than Implicit BC and 22× faster than Diffusion "
               "Policy", "Section 5.3", "08_benchmark", tuple(
                   Untestable(f"evaluation episodes per second, DBC / {b}",
                              "one timing run (seed 1) on one CPU machine, not seeds: there "
                              "is no spread to put an interval on, and the paper's ratio "
                              "is on a GPU", lambda b=b: _inference_ratio(b), _ratio(b))
                   for b in ("Implicit BC", "Diffusion Policy"))),
)


def _missing_cells(part: Part, found: tuple[pd.DataFrame, dict] | None) -> str:
    """Why the stored results cannot decide ``part`` yet ("" when they can): no valid
    stored result, or (Table 1, stored cell by cell) a cell it compares not run yet."""
    if found is None:
        return f"no valid results/{part.experiment}-{part.budget}.csv"
    if "point_hashes" in found[1]:  # stored point by point: is this part's point there?
        points = {tuple(c) for c in found[1].get("completed", [])}
        if points and not any(part.row.endswith(in_words(variant)) for _, variant in points):
            return (f"results/{part.experiment}-{part.budget}.csv does not hold this part "
                    "yet (it is stored point by point)")
    if not part.methods:
        return ""
    completed = {tuple(c) for c in found[1].get("completed", [])}
    absent = [m for m in part.methods if (part.task, m) not in completed]
    return (f"results/{part.experiment}-{STORED_BUDGET}.csv has no "
            f"{' or '.join(absent)} on {part.task} yet (Table 1 is stored cell by cell)"
            if absent else "")


def claims_overview() -> pd.DataFrame:
    """Every part of C1-C11 (:data:`CLAIMS`) with the paper's numbers, ours (mean ± std
    over seeds of each side), the seeds, the mean paired difference, its 95% interval and
    the verdict of the rule, read from the stored ``book`` results; "not testable here"
    with the reason for a part they cannot test; "not stored yet" where an experiment's
    results are missing."""
    stored: dict[tuple[str, str], tuple | None] = {}
    tables: dict[tuple[str, str, Callable], pd.DataFrame] = {}
    rows = []
    for claim in CLAIMS:
        for part in claim.parts:
            base = {"claim": claim.id, "part": part.label, "chapter": claim.chapter}
            if isinstance(part, Untestable):
                ours = part.ours() if part.ours else MISSING
                rows.append({**base, "paper": part.paper, "ours": ours, "seeds": MISSING,
                             "mean difference": MISSING, "95% interval": MISSING,
                             "verdict": NOT_TESTABLE, "reason": part.reason})
                continue
            where = (part.experiment, part.budget)
            if where not in stored:
                stored[where] = load_stored(part.experiment, part.budget)
            found = stored[where]
            missing = _missing_cells(part, found)
            if missing:
                rows.append({**base, "paper": MISSING, "ours": MISSING, "seeds": MISSING,
                             "mean difference": MISSING, "95% interval": MISSING,
                             "verdict": NOT_STORED, "reason": missing})
                continue
            df = found[0]
            key = (part.experiment, part.budget, part.table)
            if key not in tables:
                tables[key] = part.table(df)
            t = tables[key]
            match = t[_T] == part.row
            if part.task is not None:
                match &= t["task"] == part.task
            if match.sum() != 1:
                raise ValueError(f"{claim.id}: the claims table of {part.experiment!r} has "
                                 f"{match.sum()} rows {part.row!r} (task {part.task})")
            r = t[match].iloc[0]
            p_values = t.attrs.get("p_values")
            p = (p_values[list(t.index).index(r.name)]
                 if p_values is not None and len(p_values) == len(t) else float("nan"))
            rows.append({**base, **{c: r[c] for c in ("paper", "ours", "seeds",
                                                      "mean difference", "95% interval",
                                                      "verdict")}, "reason": "", "p": p})
    df = pd.DataFrame(rows, columns=[*OVERVIEW_COLUMNS, "reason", "p"])
    return _family_wise(_supersede(df))


def _supersede(df: pd.DataFrame) -> pd.DataFrame:
    """Apply :data:`SUPERSEDED` (the evidence rule): the superseded part keeps its numbers,
    its verdict becomes "superseded", and ``rule verdict`` keeps what the rule said."""
    df = df.copy()
    df["rule verdict"] = df["verdict"]
    df["superseded by"] = ""
    for old, new in SUPERSEDED.items():
        rows, by = df.part == old, df[df.part == new]
        if rows.any() and not by.empty and by.verdict.iloc[0] in DECIDED:
            df.loc[rows, "verdict"] = SUPERSEDED_VERDICT
            df.loc[rows, "superseded by"] = new
    return df


def _family_wise(df: pd.DataFrame) -> pd.DataFrame:
    """Holm-adjusted p-values (:func:`dbc_book.stats.holm`) over every counted, decided
    part, and the verdict they give at the 5% family-wise level
    (:func:`dbc_book.stats.family_wise`: the rule's verdict where the adjusted p-value of
    that verdict is below 0.05, inconclusive otherwise)."""
    from dbc_book.stats import family_wise, holm

    df = df.copy()
    df["Holm p"] = float("nan")
    df["family-wise verdict"] = MISSING
    counted = df.verdict.isin(DECIDED) & df.p.notna()
    if counted.any():
        df.loc[counted, "Holm p"] = holm(df.loc[counted, "p"])
        df.loc[counted, "family-wise verdict"] = family_wise(
            list(df.loc[counted, "rule verdict"]), list(df.loc[counted, "p"]))
    return df


__all__ = ["SUPERSEDED", "EVIDENCE_RULE", "CLAIMS", "DECIDED", "PaperClaim", "Part",
           "Untestable", "claims_overview", "NOT_TESTABLE", "NOT_STORED"]
