"""The page "Claims" as Markdown (the book's page builds it with :func:`claims_markdown`
and :func:`findings_in_detail`, the detail behind the landing page's headline), from the
claims and verdicts of :func:`dbc_book.paper_claims.claims_overview`.
"""

from __future__ import annotations

from typing import Callable

import pandas as pd

from dbc_book import paper_numbers
from dbc_book.budget import STORED_BUDGET, get_budget
from dbc_book.paper_claims import (CLAIMS, DECIDED, EVIDENCE_RULE, NORMALIZATION_RERUN, NOT_STORED,
                             NOT_TESTABLE, SUPERSEDED_VERDICT, TABLE2_RUNS, claims_overview,
                             superseding_run, verdict_words)
from dbc_book.stats import MISSING, interval_on_one_line
from dbc_book.results import load_stored


def _dp_steps_caveat() -> str:
    """C2's caveat (chapter 8): what our Diffusion Policy reaches with 4x Table 1's steps."""
    from dbc_book.experiments import baseline_checks

    bench, longer = load_stored("benchmark", STORED_BUDGET), load_stored("dp_steps", STORED_BUDGET)
    if bench is None or longer is None:
        return ""
    t = baseline_checks.dp_steps_table(bench[0], longer[0])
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
            verdict = verdict_words(r["verdict"], r["rule verdict"], r["superseded by"]
                                    and superseding_run(df, r["superseded by"]), bold=True)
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


def findings_in_detail() -> str:
    """The detail behind the landing page's headline (the page "Claims"): a few
    sentences whose every number is read from the stored results and decided by the
    book's rule (the MAZE comparison with 10 seeds and with the authors' settings, the
    count of verdicts with and without Holm's correction, the only decided gains of DBC
    over BC, and the baselines DBC beats), with links to the chapters."""
    from dbc_book.experiments import ablations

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
            f"{paper_numbers.TABLE1[('DBC', 'maze')][0] - paper_numbers.TABLE1[('BC', 'maze')][0]:.1f}.")
    # C1's parts with the authors' settings, as the overview above decided them
    said = {"(a)": "their DDPM architecture, trained here",
            "(b)": "their own trained diffusion model",
            "(c)": "their trained diffusion model and their own training length"}
    parts = df[(df.claim == "C1") & df.part.str[:4].str.rstrip().isin(said)
               & df.verdict.isin(DECIDED)]
    if not parts.empty:
        book, long = parts[parts.part.str[:3] != "(c)"], parts[parts.part.str[:3] == "(c)"]

        def one(r):
            return (f"{said[r.part[:3]]}, {r['mean difference']} points "
                    f"{interval_on_one_line(r['95% interval'])}, *{r.verdict}*")

        lead = ("Nor does it with the authors' λ = 30: with "
                if (parts.verdict != "reproduced").all() else "With the authors' λ = 30: with ")
        sentence = lead + "; with ".join(one(r) for _, r in book.iterrows())
        if not book.empty:
            sentence += (f" ({book.seeds.iloc[0]} seeds each, at the full budget's "
                         f"{get_budget(STORED_BUDGET).policy_steps:,} policy steps)")
        if long.empty:
            sentence += "; the authors' own training length is not yet stored"
        else:
            r = long.iloc[0]
            sentence += (f"{'; and with ' if not book.empty else ''}"
                         f"{one(r)}"
                         f" ({r.seeds} seeds, {get_budget('paper').policy_steps:,} policy "
                         f"steps)")
        lines.append(sentence + " ({doc}`chapter 3 <../notebooks/03_dbc>`).")
        lines += _training_length_moves()
        lines += _exact_pipeline(df)
    lam = load_stored("lambda", STORED_BUDGET)
    if lam is not None:
        t = ablations.lambda_claims(lam[0])
        gains = t[t["the paper's claim"].str.endswith("> BC") & (t.verdict == "reproduced")]
        paper_lam = t[t["the paper's claim"] == "DBC (λ=5) > BC"]
        if not gains.empty:
            listed = " and ".join(
                f"{_lam_of(c)} ({d} {interval_on_one_line(i)})"
                for c, d, i in zip(gains["the paper's claim"], gains["mean difference"],
                                   gains["95% interval"]))
            held = (gains["family-wise"] == "reproduced").sum()
            family = ("which survives" if held == len(gains) else
                      "which does not survive" if held == 0 else f"{held} of which survive")
            lines.append(
                f"On our expert's MAZE data the rule tells a gain of DBC over BC from zero "
                f"only with larger weights than the paper's, {listed} points over "
                f"{gains.seeds.iloc[0]} seeds, {family} Holm's correction over the λ "
                f"study's {len(t)} comparisons "
                f"({{doc}}`chapter 7 <../notebooks/07_ablations>`)"
                + (f"; at the paper's λ = 5 the difference is "
                   f"{paper_lam['mean difference'].iloc[0]} "
                   f"{interval_on_one_line(paper_lam['95% interval'].iloc[0])}."
                   if not paper_lam.empty else "."))
            lines += _lambda_under_the_authors_protocol(list(gains["the paper's claim"]))
    lines += _table2_and_normalization_under_the_authors_protocol(df)
    wins = counted[(counted.claim.isin(["C2", "C4"])) & (counted.verdict == "reproduced")]
    if not wins.empty:
        lines.append(
            "DBC does beat the other imitation methods where they are weak: "
            + "; ".join(f"{p.split(': ')[0].split(' (')[0]} against "
                        f"{p.split('DBC > ')[1].split(' (')[0]} ({d})"
                        for p, d in zip(wins.part, wins["mean difference"]))
            + _table1_family(wins)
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


def _table2_and_normalization_under_the_authors_protocol(df: pd.DataFrame) -> list[str]:
    """The detail's sentence on Table 2 (C5, C6) and the normalization (C8) rerun on
    the authors' data under their MAZE protocol, where stored: the rule's verdicts there,
    beside those on our expert's data and rules, from the page's own overview ``df``."""
    prefix = TABLE2_RUNS[1][0]
    table2 = df[df.claim.isin(["C5", "C6"]) & df.verdict.isin(DECIDED)]
    theirs = table2[table2.part.str.startswith(prefix)]
    ours = table2[~table2.part.str.startswith(prefix)]
    norm = df[(df.part == NORMALIZATION_RERUN) & df.verdict.isin(DECIDED)]
    if theirs.empty and norm.empty:
        return []

    def counts(rows):
        v = rows.verdict.value_counts()
        return (f"{v.get('reproduced', 0)} reproduced, {v.get('contradicted', 0)} "
                f"contradicted, {v.get('inconclusive', 0)} inconclusive")

    said = []
    if not theirs.empty:
        against = theirs[theirs.verdict == "contradicted"]
        said.append(f"Table 2's {len(theirs)} orderings (C5, C6) come out {counts(theirs)} "
                    f"({theirs.seeds.iloc[0]} seeds"
                    + ("; every contradiction is of \"DM is the best guide\", C5"
                       if not against.empty and (against.claim == "C5").all() else "")
                    + f"), against {counts(ours)} on our expert's data "
                      "({doc}`chapter 6 <../notebooks/06_generative_models>`)")
    if not norm.empty:
        r = norm.iloc[0]
        said.append(f"the normalization's gain (C8) is {r['mean difference']} points "
                    f"{interval_on_one_line(r['95% interval'])}, *{r.verdict}* "
                    f"({{doc}}`chapter 7 <../notebooks/07_ablations>`)")
    return ["Rerun on the authors' data under their MAZE protocol, " + "; and ".join(said)
            + "."]


def _training_length_moves() -> list[str]:
    """The detail's sentence on what the authors' training length alone does to
    DBC − BC (part (c) against (b), seed by seed), where both are stored."""
    from dbc_book.experiments import authors_settings

    book, long = (load_stored("authors_settings", b) for b in (STORED_BUDGET, "paper"))
    if book is None or long is None:
        return []
    t = authors_settings.length_comparison(book[0], long[0])
    if t.empty:
        return []
    r = t.iloc[0]
    lead = ("Of their settings, the longer training at their learning rate is the one that "
            "moves DBC − BC: set" if r.verdict in ("reproduced", "contradicted")
            else "Their training length and rate: set")
    said = [f"{lead} seed by seed against the same runs at the full budget's length and "
            f"rate, it moves the difference by {r['mean difference']} points "
            f"{interval_on_one_line(r['95% interval'])} ({r.seeds} seeds), "
            + {"reproduced": "a gain the rule tells from zero.",
               "contradicted": "a loss the rule tells from zero."}.get(
                   r.verdict, "which the rule cannot tell from zero.")]
    apart = authors_settings.rate_comparisons(book[0], long[0])
    if len(apart) == 6:  # the rate alone (b2 − b), then the length alone (c − b2)
        rate, length = apart.iloc[0], apart.iloc[3]
        said.append(f"Apart (10 seeds): their slow rate alone, at the book's length, moves "
                    f"it by {rate['mean difference']} "
                    f"{interval_on_one_line(rate['95% interval'])}, *{rate.verdict}*, and "
                    f"their long training alone, at that rate, by "
                    f"{length['mean difference']} "
                    f"{interval_on_one_line(length['95% interval'])}, *{length.verdict}*.")
    return said


def _table1_family(wins: pd.DataFrame) -> str:
    """Which of the wins over the baselines (``wins``: parts of C2 and C4 of the page's
    overview) survive Holm's correction within Table 1, the study they come from, as a
    clause ("" when all do)."""
    from dbc_book.experiments import table1

    found = load_stored("benchmark", STORED_BUDGET)
    if found is None:
        return ""
    t = table1.table1_claims(found[0])
    names = {"fetch_pick": "FETCHPICK", "fetch_push": "FETCHPUSH", "walker": "WALKER",
             "maze": "MAZE"}
    kept = {(names.get(task, task), claim.split("DBC > ")[-1])
            for task, claim, fw in zip(t.task, t["the paper's claim"], t["family-wise"])
            if fw == "reproduced"}
    lost = [f"{p.split(': ')[0].split(' (')[0]} against {p.split('DBC > ')[1].split(' (')[0]}"
            for p in wins.part
            if (p.split(': ')[0].split(' (')[0], p.split('DBC > ')[1].split(' (')[0])
            not in kept]
    if not lost:
        return ""
    return (f"; within Table 1's {len(t)} comparisons (Holm's correction) "
            f"{' and '.join(lost)} {'does' if len(lost) == 1 else 'do'} not survive")


def _exact_pipeline(df: pd.DataFrame) -> list[str]:
    """The detail's sentence on part (d), the authors' own training loop, where
    stored: DBC − BC there, and whether their loop moves BC towards the paper's weaker BC
    ((d) against (c), seed by seed)."""
    from dbc_book.experiments import authors_settings

    part = df[(df.claim == "C1") & df.part.str.startswith("(d)") & df.verdict.isin(DECIDED)]
    long = load_stored("authors_settings", "paper")
    if part.empty or long is None:
        return []
    r, t = part.iloc[0], authors_settings.pipeline_comparison(long[0])
    dbc, bc = str(r["ours"]).split(" vs ")
    sentence = (f"Trained by the authors' own loop (their Adam eps, initialization and "
                f"minibatches; {r.seeds} seeds), DBC reaches {dbc}% and BC {bc}%, a "
                f"difference of {r['mean difference']} points "
                f"{interval_on_one_line(r['95% interval'])}, *{r.verdict}*")
    if not t.empty:
        b = t.iloc[2]  # BC: their loop against ours
        sentence += (f"; against the book's loop their loop moves BC by "
                     f"{b['mean difference']} {interval_on_one_line(b['95% interval'])}, "
                     + {"contradicted": "so their loop explains part of the paper's weaker BC",
                        "reproduced": "up, so it does not explain the paper's weaker BC"}.get(
                            b.verdict, "which the rule cannot tell from zero: it does not "
                                       "explain the paper's weaker BC")
                     + f" ({paper_numbers.TABLE1[('BC', 'maze')][0]:.2f})")
    return [sentence + " ({doc}`chapter 3 <../notebooks/03_dbc>`)."]


def _lambda_under_the_authors_protocol(ours_gains: list[str]) -> list[str]:
    """The detail's sentence on the λ grid rerun under the authors' data and MAZE
    protocol (``lambda_authors_protocol``), where stored: what became of the gains found
    under our rules (``ours_gains``, claims such as "DBC (λ=10) > BC"), and the gains
    decided there."""
    from dbc_book.experiments import ablations

    found = load_stored("lambda_authors_protocol", STORED_BUDGET)
    if found is None:
        return []
    t = ablations.lambda_claims(found[0])
    t = t[t["the paper's claim"].str.endswith("> BC")]

    def said(rows):
        return " and ".join(
            f"{_lam_of(c)} ({d} {interval_on_one_line(i)}, *{v}*)"
            for c, d, i, v in zip(rows["the paper's claim"], rows["mean difference"],
                                  rows["95% interval"], rows.verdict))

    again = t[t["the paper's claim"].isin(ours_gains)]
    theirs = t[t.verdict == "reproduced"]
    sentence = (f"Under the authors' data and MAZE protocol ({t.seeds.iloc[0]} seeds), "
                f"the same weights give {said(again)}" if not again.empty else
                f"Under the authors' data and MAZE protocol ({t.seeds.iloc[0]} seeds)")
    if theirs.empty:
        sentence += ", and no λ gives a gain the rule can tell from zero"
    else:
        held = set(theirs["the paper's claim"]) & set(ours_gains)
        sentence += (f"; there the rule tells a gain from zero only at {said(theirs)}, one "
                     f"of {len(t)} comparisons with BC"
                     + ("" if held else ", and not one that also holds under our rules"))
    return [sentence + " ({doc}`chapter 7 <../notebooks/07_ablations>`)."]


def _lam_of(claim: str) -> str:
    """``"λ=10"`` of the claim ``"DBC (λ=10) > BC"``."""
    return claim.split(" > ")[0].replace("DBC (", "").rstrip(")")
