"""The paper's eleven claims, C1-C11, and what became of each (the book's page "Claims").

Each claim is split into the parts our experiments test one at a time (C2, for instance,
is DBC against three baselines on two tasks: six parts). A testable part is one row of a
chapter's claims table, so the page and the chapter decide it with the same code and the
same rule (:func:`dbc_lite.report.decide`: paired differences over seeds, their 95%
bootstrap interval). A part the stored results cannot test says so and why, with what we
measured where there is something, and never gets a verdict. Everything is read from the
stored ``book`` results at every build, so more seeds change the page with no change here.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import pandas as pd

from dbc_lite import paper
from dbc_lite.budget import STORED_BUDGET, get_budget
from dbc_lite.experiments import (ablations, authors_settings, generative_models, maze,
                                  power, section54, table1)
from dbc_lite.report import MISSING, format_mean_std, interval_on_one_line
from dbc_lite.results import load_stored

NOT_TESTABLE = "not testable here"
NOT_STORED = "not stored yet"

OVERVIEW_COLUMNS = ["claim", "part", "paper", "ours", "seeds", "mean difference",
                    "95% interval", "verdict", "chapter"]
SUPERSEDED_VERDICT = "superseded"
FAMILY_LEVEL = 0.05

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
            f"{section54.SPIRAL_NEAR} of an action point ({len(d)} seeds)")


def _ratio(baseline: str) -> str:
    s = paper.INFERENCE_EPISODES_PER_SECOND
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
             power.maze_power_claims, power.MAZE_POWER_CLAIM),
        # The same with the authors' own pieces, one group at a time (chapter 3)
        Part("(a) the authors' λ = 30 and DDPM architecture, book budget", "authors_settings",
             authors_settings.claims, authors_settings.claim_text("book", "a")),
        Part("(b) the authors' λ = 30 and trained maze_ddpm.pt, book budget",
             "authors_settings", authors_settings.claims,
             authors_settings.claim_text("book", "b")),
        Part("(c) the authors' λ, maze_ddpm.pt and training length (paper budget)",
             "authors_settings", authors_settings.claims,
             authors_settings.claim_text("paper", "c"), budget="paper"),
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
                              paper=f"{paper.TABLE1[('DBC', 'hand_rotate')][0]:.2f} vs "
                                    f"{paper.TABLE1[('Implicit BC', 'hand_rotate')][0]:.2f}"),
                   _t1("WALKER (6-D actions): DBC > Implicit BC (return)", "walker",
                       "Implicit BC"),
               )),
    PaperClaim("C5", "the diffusion model is the best guide, with and without BC", "Table 2",
               "06_generative_models", tuple(
                   Part(f"{kind}: DM > {g}", "generative_models",
                        generative_models.table2_claims,
                        f"DM {kind} > {g} {kind} (DM is the best guide)")
                   for kind in ("with BC", "without BC") for g in ("EBM", "VAE", "GAN"))),
    PaperClaim("C6", "every guide improves when BC is added", "Table 2", "06_generative_models",
               tuple(Part(f"{g}: with BC > without BC", "generative_models",
                          generative_models.table2_claims, f"{g}: with BC > without BC")
                     for g in ("EBM", "VAE", "GAN", "DM"))),
    PaperClaim("C7", "λ = 5 is the best λ", "Table 3, Section 5.6.1", "07_ablations", tuple(
        Part(f"λ=5 > λ={lam}", "lambda", ablations.lambda_claims,
             f"λ=5 > λ={lam} (λ=5 is the best λ)") for lam in (1, 2, 10, 20))),
    PaperClaim("C8", "normalizing by the expert's diffusion loss helps", "Section 5.6.2",
               "07_ablations", (
                   Part("DBC with L_DM > DBC with L_agent alone", "normalization",
                        ablations.normalization_claims,
                        "DBC with L_DM (Eq. 5) > DBC with L_agent alone"),)),
    PaperClaim("C9", "π_BC fails on unseen goals, while π_DM extrapolates", "Section 5.4, "
               "Fig. 4a", "04_generalization", (
                   Part("π_BC: success on seen goals > on unseen goals", "generalization",
                        section54.generalization_verdicts,
                        "π_BC: seen goals > unseen goals (π_BC fails on the unseen goals)"),
                   Part("unseen goals: π_DM > π_BC", "generalization",
                        section54.generalization_verdicts,
                        "π_DM > π_BC on the unseen goals (π_DM extrapolates)"),
                   # the stricter test: stopping at the nearest seen goal scores 0 there
                   Part("stricter test: π_BC, seen goals > unseen goals",
                        "generalization_strict", section54.generalization_verdicts,
                        "π_BC: seen goals > unseen goals (π_BC fails on the unseen goals)"),
                   Part("stricter test: unseen goals, π_DM > π_BC", "generalization_strict",
                        section54.generalization_verdicts,
                        "π_DM > π_BC on the unseen goals (π_DM extrapolates)"),
               )),
    PaperClaim("C10", "the diffusion model struggles on the spiral, while π_BC follows it",
               "Section 5.4, Fig. 4b-c", "05_manifold_overfitting", (
                   Part("distance to the expert's trajectories: π_DM > π_BC (training starts)",
                        "spiral", section54.spiral_verdicts,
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
        if points and not any(part.row.endswith(variant) for _, variant in points):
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


DECIDED = ("reproduced", "contradicted", "inconclusive")


def _family_wise(df: pd.DataFrame) -> pd.DataFrame:
    """Holm-adjusted p-values (:func:`dbc_lite.report.holm`) over every counted, decided
    part, and the verdict they give at the 5% family-wise level: the direction of the
    mean difference where the adjusted p-value is below 0.05 (for the tie C3, reproduced),
    inconclusive otherwise."""
    from dbc_lite.report import holm

    df = df.copy()
    df["Holm p"] = float("nan")
    df["family-wise verdict"] = MISSING
    counted = df.verdict.isin(DECIDED) & df.p.notna()
    if counted.any():
        df.loc[counted, "Holm p"] = holm(df.loc[counted, "p"])
        for i in df.index[counted]:
            tie = "≈" in df.at[i, "part"]
            below = df.at[i, "Holm p"] < FAMILY_LEVEL
            diff = float(str(df.at[i, "mean difference"]).replace("−", "-"))
            df.at[i, "family-wise verdict"] = (
                "inconclusive" if not below else "reproduced" if tie or diff > 0
                else "contradicted")
    return df


def _dp_steps_caveat() -> str:
    """C2's caveat (chapter 8): what our Diffusion Policy reaches with 4x Table 1's steps."""
    from dbc_lite.experiments import budget_checks

    bench, longer = load_stored("benchmark", STORED_BUDGET), load_stored("dp_steps", STORED_BUDGET)
    if bench is None or longer is None:
        return ""
    t = budget_checks.dp_steps_table(bench[0], longer[0])
    names = {"fetch_pick": "FETCHPICK", "fetch_push": "FETCHPUSH"}
    steps = [c for c in t.columns if c.endswith(" steps") and c != "Table 1's steps"][0]
    before = "Table 1's steps"
    moves = "; on ".join(f"{names.get(task, task)} from {r[before]} to {r[steps]}"
                         for task, r in t.iterrows())
    return (f"Our Diffusion Policy is a baseline trained at one budget: with {steps} "
            f"instead of Table 1's it goes, on {moves} (success rate, %; chapter 8). The "
            f"verdicts against it hold for Table 1's steps only.")


CAVEATS: dict[str, Callable[[], str]] = {"C2": _dp_steps_caveat}


def family_wise_sentence(df: pd.DataFrame) -> str:
    """One sentence on what the Holm-adjusted verdicts mean for a reader."""
    counted = df[df["family-wise verdict"] != MISSING]
    fw = counted["family-wise verdict"].value_counts()
    return (f"Each part above is decided at 95% on its own; with {len(counted)} parts "
            f"tested, a few verdicts could be chance. The column *family-wise* asks more: "
            f"paired t-tests over seeds (SciPy), Holm-adjusted over all {len(counted)} "
            f"parts, so that all its verdicts together are wrong with a chance of at most "
            f"5%. By it, {fw.get('reproduced', 0)} parts are reproduced and "
            f"{fw.get('contradicted', 0)} contradicted; a part reproduced by the rule but "
            f"inconclusive here is a weaker result than one reproduced by both.")


def claims_markdown() -> str:
    """:func:`claims_overview` as the Markdown of the page "Claims": for each claim, its
    statement with a link to its chapter, then a small table of its parts with the
    verdict first (narrow enough to read without scrolling), the family-wise verdict
    beside it, the reason under every part that is not testable here, and the claim's
    caveat; then the count of verdicts, the evidence rule and the family-wise view."""
    df = claims_overview()
    lines, notes = [], []
    for c in CLAIMS:
        link = f"{{doc}}`chapter {c.chapter[:2].lstrip('0')} <../notebooks/{c.chapter}>`"
        lines += [f"**{c.id}** {c.text} ({c.where}; {link})", "",
                  "| part | verdict | family-wise | difference [95% interval] | ours | paper "
                  "| seeds |",
                  "|---|---|---|---|---|---|---|"]
        for r in df[df.claim == c.id].to_dict("records"):
            verdict = f"**{r['verdict']}**"
            if r["superseded by"]:
                verdict = (f"**{SUPERSEDED_VERDICT}** by the next row (alone: "
                           f"{r['rule verdict']})")
            if r["reason"]:
                notes.append(f"[{len(notes) + 1}] {r['claim']}, {r['part']}: {r['reason']}.")
                verdict += f" [{len(notes)}]"
            interval = (MISSING if r["95% interval"] == MISSING
                        else f"{r['mean difference']} {r['95% interval']}")
            cells = [r["part"], verdict, str(r["family-wise verdict"]),
                     interval_on_one_line(interval), str(r["ours"]), str(r["paper"]),
                     str(r["seeds"])]
            cells = [x.replace(" ± ", "\u00a0±\u00a0").replace(" vs ", "\u00a0vs ")
                     .replace("|", "\\|") for x in cells]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
        caveat = CAVEATS[c.id]() if c.id in CAVEATS else ""
        if caveat:
            lines += [f"*Caveat:* {caveat}", ""]
    counts = df.verdict.value_counts()
    decided = [f"{counts.get(v, 0)} {v}" for v in DECIDED]
    seeds = sorted({s for s in df.seeds if s != MISSING})
    summary = (f"Of the {len(df)} parts of the eleven claims, tested on "
               f"{' or '.join(map(str, seeds)) or 'no'} seeds: {', '.join(decided)}; "
               f"{counts.get(NOT_TESTABLE, 0)} {NOT_TESTABLE}"
               + (f"; {counts[SUPERSEDED_VERDICT]} {SUPERSEDED_VERDICT} and not counted"
                  if SUPERSEDED_VERDICT in counts else "")
               + (f"; {counts[NOT_STORED]} {NOT_STORED}" if NOT_STORED in counts else "")
               + ".")
    return ("\n".join(lines) + "\n" + "\n\n".join(notes) + "\n\n" + summary + "\n\n"
            + f"**The evidence rule.** {EVIDENCE_RULE}\n\n"
            + f"**Family-wise view.** {family_wise_sentence(df)}")


def what_we_found() -> str:
    """The landing page's headline, "What we found": a few sentences whose every number is
    read from the stored results and decided by the book's rule (the MAZE comparison with
    10 seeds, the count of verdicts with and without Holm's correction, the only decided
    gains of DBC over BC, and the baselines DBC beats), with links to the chapters."""
    from dbc_lite.experiments import ablations

    df = claims_overview()
    counted = df[df.verdict.isin(DECIDED)]
    v = counted.verdict.value_counts()
    fw = counted["family-wise verdict"].value_counts()
    ten = df[df.part == "the authors' data, the authors' protocol, 10 seeds"]
    lines = []
    if not ten.empty and ten.verdict.iloc[0] in DECIDED:
        r = ten.iloc[0]
        dbc, bc = str(r["ours"]).split(" vs ")
        lines.append(
            f"On MAZE, the paper's main task, DBC does not beat BC in our runs: with 10 "
            f"paired seeds under the authors' protocol, BC succeeds in {bc}% of the "
            f"episodes and DBC in {dbc}%, a difference of {r['mean difference']} points "
            f"{interval_on_one_line(r['95% interval'])}, *{r['verdict']}* "
            f"({{doc}}`chapter 3 <../notebooks/03_dbc>`); the paper reports a gain of "
            f"{paper.TABLE1[('DBC', 'maze')][0] - paper.TABLE1[('BC', 'maze')][0]:.1f}.")
    # C1's parts with the authors' settings, as the overview above decided them
    said = {"(a)": "their DDPM architecture, trained here",
            "(b)": "their own trained diffusion model"}
    parts = df[(df.claim == "C1") & df.part.str[:3].isin(said) & df.verdict.isin(DECIDED)]
    if not parts.empty:
        lines.append(
            "Nor does it with the authors' λ = 30: with "
            + "; with ".join(f"{said[p[:3]]}, {d} points {interval_on_one_line(i)}, *{v}*"
                             for p, d, i, v in zip(parts.part, parts["mean difference"],
                                                   parts["95% interval"], parts.verdict))
            + f" ({parts.seeds.iloc[0]} seeds each, at the full budget's "
              f"{get_budget(STORED_BUDGET).policy_steps:,} policy steps; the "
              "authors' own training length is not yet run; "
              "{doc}`chapter 3 <../notebooks/03_dbc>`).")
    lam = load_stored("lambda", STORED_BUDGET)
    if lam is not None:
        t = ablations.lambda_claims(lam[0])
        gains = t[t["the paper's claim"].str.endswith("> BC") & (t.verdict == "reproduced")]
        paper_lam = t[t["the paper's claim"] == "DBC (λ=5) > BC"]
        if not gains.empty:
            listed = " and ".join(
                f"{c.split(' > ')[0].replace('DBC (', '').rstrip(')')} "
                f"({d} {interval_on_one_line(i)})"
                for c, d, i in zip(gains["the paper's claim"], gains["mean difference"],
                                   gains["95% interval"]))
            lines.append(
                f"The only gains of DBC over BC that the rule can tell from zero are on our "
                f"expert's MAZE data with larger weights than the paper's, {listed} points "
                f"over {gains.seeds.iloc[0]} seeds, each decided on its own "
                f"({{doc}}`chapter 7 <../notebooks/07_ablations>`)"
                + (f"; at the paper's λ = 5 the difference is "
                   f"{paper_lam['mean difference'].iloc[0]} "
                   f"{interval_on_one_line(paper_lam['95% interval'].iloc[0])}."
                   if not paper_lam.empty else "."))
    wins = counted[(counted.claim.isin(["C2", "C4"])) & (counted.verdict == "reproduced")]
    if not wins.empty:
        lines.append(
            "DBC does beat the other imitation methods where they are weak: "
            + "; ".join(f"{p.split(': ')[0].split(' (')[0]} against "
                        f"{p.split('DBC > ')[1].split(' (')[0]} ({d})"
                        for p, d in zip(wins.part, wins["mean difference"]))
            + " ({doc}`chapter 8 <../notebooks/08_benchmark>`), though our Diffusion Policy "
              "is a baseline trained at one budget (see the caveat on {doc}`claims`).")
    lines.append(
        f"Of the {len(counted)} parts of the paper's claims the stored runs decide, the "
        f"rule reproduces {v.get('reproduced', 0)}, contradicts "
        f"{v.get('contradicted', 0)} and leaves {v.get('inconclusive', 0)} inconclusive; "
        f"corrected for testing {len(counted)} parts at once (Holm), "
        f"{fw.get('reproduced', 0)} remain reproduced and {fw.get('contradicted', 0)} "
        f"contradicted, parts of "
        f"{', '.join(sorted(set(counted[counted['family-wise verdict'].isin(['reproduced', 'contradicted'])].claim), key=lambda c: int(c[1:])))}"
        f" (the page {{doc}}`claims`).")
    return " ".join(lines)


__all__ = ["what_we_found", "SUPERSEDED", "EVIDENCE_RULE", "family_wise_sentence", "CLAIMS", "PaperClaim", "Part", "Untestable", "claims_overview",
           "claims_markdown", "NOT_TESTABLE", "NOT_STORED"]
