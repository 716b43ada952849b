"""The landing page's results at a glance and the page "Run it yourself"'s run times (the
book's pages build them with :func:`glance_markdown` and :func:`run_times_markdown`, from
the stored ``book`` results).
"""

from __future__ import annotations

import functools

import pandas as pd

from dbc_book import paper_numbers, stats
from dbc_book.budget import STORED_BUDGET
from dbc_book.paper_claims import NORMALIZATION_RERUN
from dbc_book.chapters import Table
from dbc_book.stats import MISSING, format_mean_std, seed_values
from dbc_book.results import load_stored


# One value per seed of the matching rows; none match: an empty series, shown as a dash.
_values = functools.partial(seed_values, missing_ok=True)


def _ours(values: pd.Series, digits: int = 1) -> str:
    if values.empty:
        return MISSING
    return format_mean_std(values.mean(), values.std(), digits) + f" ({len(values)} seeds)"


def _paper(entry) -> str:
    return format_mean_std(*entry, digits=2) if entry else MISSING


def _decided(found, claims_fn, row: str, task: str | None = None) -> tuple[str, str]:
    """(DBC − BC with its 95% interval, verdict) of the row ``row`` of a chapter's claims
    table, decided by the book's rule from the stored runs; dashes where not stored."""
    if found is None:
        return MISSING, MISSING
    t = claims_fn(found[0])
    match = t["the paper's claim"] == row
    if task is not None:
        match &= t["task"] == task
    if match.sum() != 1:
        return MISSING, MISSING
    r = t[match].iloc[0]
    return f"{r['mean difference']} {r['95% interval']}", r["verdict"]


def _part(overview: pd.DataFrame, label: str) -> tuple[str, str]:
    """(difference with its interval, verdict) of a part of the page "Claims"."""
    r = overview[overview.part == label]
    if r.empty or r["95% interval"].iloc[0] == MISSING:
        return MISSING, MISSING if r.empty else r.verdict.iloc[0]
    r = r.iloc[0]
    verdict = r["verdict"]
    if r["superseded by"]:
        verdict = f"superseded by the 10-seed run (alone: {r['rule verdict']})"
    return f"{r['mean difference']} {r['95% interval']}", verdict


def _glance_chapters_3_to_5(add, overview) -> None:
    from dbc_book.experiments import maze as maze_experiment, paired_studies

    maze = load_stored("maze", STORED_BUDGET)
    for method, variant, data in [("BC", "ours data", "our expert's data"),
                                  ("DBC", "ours data, λ=5", "our expert's data"),
                                  ("BC", "authors data", "the authors' data"),
                                  ("DBC", "authors data, λ=5", "the authors' data")]:
        ours = _ours(_values(maze[0], method=method, variant=variant)) if maze else MISSING
        diff, verdict = (_decided(maze, maze_experiment.maze_claims,
                                  f"DBC (λ=5) > BC, {data}") if method == "DBC"
                         else (MISSING, MISSING))
        add("3", f"MAZE success (%), {method}, {data}", ours,
            _paper(paper_numbers.TABLE1[(method, "maze")]), diff, verdict)
    mp = load_stored("maze_power", STORED_BUDGET)
    for method in ("BC", "DBC"):
        ours = _ours(_values(mp[0], method=method)) if mp else MISSING
        diff, verdict = (_decided(mp, paired_studies.maze_power_claims,
                                  paired_studies.MAZE_POWER_CLAIM)
                         if method == "DBC" else (MISSING, MISSING))
        add("3", f"MAZE success (%), {method}, the authors' data and protocol, 10 seeds",
            ours, _paper(paper_numbers.TABLE1[(method, "maze")]), diff, verdict)

    gen = load_stored("generalization", STORED_BUDGET)
    for method, claim, part in [
            ("BC", "fails (Fig. 4a)", "π_BC: success on seen goals > on unseen goals"),
            ("DM only", "extrapolates somewhat", "unseen goals: π_DM > π_BC")]:
        ours = MISSING
        if gen:
            d = gen[0][(gen[0].method == method) & gen[0].variant.str.startswith("unseen")]
            ours = _ours(_values(d))
        add("4", f"open maze, unseen goals, success (%), π_{method.split()[0]}", ours, claim,
            MISSING, _part(overview, part)[1])

    spiral = load_stored("spiral", STORED_BUDGET)
    for method, claim in [("BC", "follows closely (Fig. 4c)"), ("DM only", "deviates")]:
        ours = (_ours(_values(spiral[0], "trajectory_distance", method=method,
                              variant="training starts"), 3) if spiral else MISSING)
        verdict = (_part(overview, "distance to the expert's trajectories: π_DM > π_BC "
                                   "(training starts)")[1] if method == "DM only" else MISSING)
        add("5", f"spiral, distance to the expert's trajectory (length units), "
                 f"π_{method.split()[0]}", ours, claim, MISSING, verdict)


def _glance_chapters_6_and_7(add, overview) -> None:
    from dbc_book.experiments import ablations

    gm = load_stored("generative_models", STORED_BUDGET)
    for guide in ("EBM", "VAE", "GAN", "DM"):
        ours = MISSING
        if gm:
            d = gm[0][(gm[0].method == guide) & gm[0].variant.str.startswith("with BC")]
            ours = _ours(_values(d))
        verdict = (_part(overview, f"with BC: DM > {guide}")[1] if guide != "DM"
                   else MISSING)
        add("6", f"MAZE success (%), {guide} guide with BC", ours,
            _paper(paper_numbers.TABLE2[(guide, "with BC")]), MISSING,
            verdict if guide == "DM" or verdict == MISSING else f"DM > {guide}: {verdict}")

    lam = load_stored("lambda", STORED_BUDGET)
    for value in (1, 5, 10, 20):
        ours = _ours(_values(lam[0], variant=f"λ={value}")) if lam else MISSING
        diff, verdict = _decided(lam, ablations.lambda_claims, f"DBC (λ={value}) > BC")
        add("7", f"MAZE success (%), DBC with λ = {value}", ours, _paper(paper_numbers.TABLE3[value]),
            diff, verdict)
    for name, where, label in (
            ("normalization", "", "DBC with L_DM > DBC with L_agent alone"),
            ("normalization_authors_protocol", ", the authors' data and MAZE protocol",
             NORMALIZATION_RERUN)):
        norm = load_stored(name, STORED_BUDGET)
        ours = _ours(_values(norm[0], method="DBC, unnormalized")) if norm else MISSING
        add("7", f"MAZE success (%), DBC with L_agent alone (no normalization){where}", ours,
            f"{paper_numbers.UNNORMALIZED_MAZE:.2f}", MISSING,
            f"normalized > unnormalized: {_part(overview, label)[1]}")


def _glance_chapter_8(add, overview) -> None:
    bench = load_stored("benchmark", STORED_BUDGET)
    parts = {"maze": "the authors' data, the authors' protocol (Table 1, chapter 8)",
             "fetch_pick": "FETCHPICK: DBC > BC", "fetch_push": "FETCHPUSH: DBC > BC",
             "walker": "WALKER: DBC ≈ BC (return)"}
    for task, label in [("maze", "MAZE"), ("fetch_pick", "FETCHPICK"),
                        ("fetch_push", "FETCHPUSH"), ("walker", "WALKER (return)")]:
        for method in ("BC", "DBC"):
            metric, digits = ("return", 0) if task == "walker" else ("success_rate", 1)
            ours = (_ours(_values(bench[0], metric, task=task, method=method), digits)
                    if bench else MISSING)
            mean, std = paper_numbers.TABLE1[(method, task)]
            diff, verdict = (_part(overview, parts[task]) if method == "DBC"
                             else (MISSING, MISSING))
            add("8", f"Table 1 (the authors' protocols), {label}, {method}", ours,
                format_mean_std(mean, std, 2 * digits), diff, verdict)

    inference = load_stored("inference", STORED_BUDGET)
    for baseline in ("Implicit BC", "Diffusion Policy"):
        ratio = MISSING
        if inference:
            v = _values(inference[0], "episodes_per_second_ratio",
                        method=f"DBC / {baseline}")
            ratio = f"{v.mean():.1f}× (one run)" if not v.empty else MISSING
        theirs = (paper_numbers.INFERENCE_EPISODES_PER_SECOND["DBC"]
                  / paper_numbers.INFERENCE_EPISODES_PER_SECOND[baseline])
        add("8", f"evaluation speed, DBC / {baseline}", ratio, f"{theirs:.1f}×", MISSING,
            "not testable here (one timing run)")


GLANCE_COLUMNS = ["chapter", "result", "ours (mean ± std)", "paper",
                  "DBC − BC [95% interval]", "verdict"]


def results_at_a_glance() -> Table:
    """Each experiment's headline numbers from the stored ``book`` results beside the
    paper's (the landing page), with DBC − BC and the verdict of the claim the row tests
    (the book's rule, the page "Claims"). Experiments without stored results show "—"."""
    from dbc_book.paper_claims import claims_overview

    overview = claims_overview()
    rows: list[tuple] = []

    def add(chapter, what, ours, theirs, diff=MISSING, verdict=MISSING) -> None:
        rows.append((chapter, what, ours, theirs, diff, verdict))

    for chapters in (_glance_chapters_3_to_5, _glance_chapters_6_and_7, _glance_chapter_8):
        chapters(add, overview)
    df = pd.DataFrame(rows, columns=GLANCE_COLUMNS)
    return Table(df, note=f"Ours: the stored {STORED_BUDGET}-budget runs in results/, mean ± "
                          "standard deviation over seeds. DBC − BC: the mean paired "
                          "difference over seeds (percentage points, or return) with its 95% "
                          "interval; verdict: the book's rule. The paper's Section 5.4 "
                          "results are figures, so its column states the claim. — : none.")


def glance_markdown() -> str:
    """:func:`results_at_a_glance` as a Markdown table with links to the chapters (the
    book's landing page builds it with this). Four columns, so that the verdict fits the
    page's text column beside its interval: each result names its chapter, and the
    verdict follows the difference it decides."""
    chapters = {p[:2].lstrip("0"): p for p in (
        "01_bc_maze", "02_diffusion_model", "03_dbc", "04_generalization",
        "05_manifold_overfitting", "06_generative_models", "07_ablations", "08_benchmark")}
    df = results_at_a_glance().df
    lines = ["| result (chapter) | ours (mean ± std) | paper "
             "| DBC − BC [95% interval]: verdict |", "|---|---|---|---|"]
    for chapter, what, ours, theirs, diff, verdict in df.itertuples(index=False):
        link = f"{{doc}}`chapter {chapter} <../notebooks/{chapters[chapter]}>`"
        shown = f"**{verdict}**" if verdict in ("reproduced", "contradicted") else verdict
        decided = (shown if diff == MISSING
                   else f"{stats.interval_on_one_line(diff)}: {shown}")
        cells = [f"{what} ({link})", ours.replace(" ± ", "\u00a0±\u00a0"),
                 theirs.replace(" ± ", "\u00a0±\u00a0"), decided]
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return "\n".join(lines)


def run_times_markdown() -> str:
    """The page "Run it yourself": per stored full-budget result, the command that makes
    it and its wall time as its provenance records it, on the machine it records."""
    from dbc_book.results import read_json, results_dir

    lines = ["| what | command | wall time of its runs (min) | machine, date |",
             "|---|---|---|---|"]
    for path in sorted(results_dir().glob(f"*-{STORED_BUDGET}.json")):
        meta = read_json(path)
        name = meta.get("experiment", path.stem.rsplit("-", 1)[0])
        wall = meta.get("wall_seconds")
        machine = meta.get("machine", {}).get("name") or "machine not recorded"
        lines.append(f"| `{name}` | `python -m dbc_book reproduce {name} --budget "
                     f"{STORED_BUDGET}` | {wall / 60:.0f} | {machine}, "
                     f"{str(meta.get('date', ''))[:10]} |" if wall is not None else
                     f"| `{name}` | `python -m dbc_book reproduce {name} --budget "
                     f"{STORED_BUDGET}` | — | {machine} |")
    return "\n".join(lines)
