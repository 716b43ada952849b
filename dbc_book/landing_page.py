"""The landing page: its headline, "What we found" (:func:`what_we_found`), with its figure
of DBC − BC under each MAZE setting (:func:`draw_maze_settings`), and its results at a
glance (:func:`glance_markdown`); and the page "Run it yourself"'s run times
(:func:`run_times_markdown`). The book's pages build them at every build from the stored
results; the detail behind the headline is on the page "Claims"
(:func:`dbc_book.claims_markdown.findings_in_detail`).
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from dbc_book import paper_numbers, stats
from dbc_book.budget import STORED_BUDGET, get_budget
from dbc_book.paper_claims import DECIDED, superseding_run, verdict_words
from dbc_book.provenance import machine_words
from dbc_book.chapters import Table
from dbc_book.stats import MISSING
from dbc_book.results import load_stored


def _maze_settings() -> tuple[tuple[str, str, str, str | None, str], ...]:
    """The MAZE settings of the figure, in the order a reader meets them: (label,
    stored experiment, its budget, the part of ``authors_settings`` or ``None``, the
    setting in a sentence of the headline). The
    book's own settings first, then the authors' pieces put back one group at a time,
    all on the authors' demonstrations under their MAZE protocol."""
    from dbc_book.registry import MAZE, lam_in_force

    ours = lam_in_force(MAZE, get_budget(STORED_BUDGET))[0]
    theirs = lam_in_force(MAZE.with_authors_settings(), get_budget(STORED_BUDGET))[0]
    return ((f"the book's own settings (λ = {ours:g})", "maze_power",
             STORED_BUDGET, None, "the book's settings"),
            (f"the authors' λ = {theirs:g} and network",
             "authors_settings", STORED_BUDGET, "a", "their weight and architecture"),
            ("… with their trained diffusion model", "authors_settings",
             STORED_BUDGET, "b", "their trained diffusion model at the book's length"),
            ("… at their training length", "authors_settings", "paper", "c",
             "their training length"),
            ("… in their own training loop", "authors_settings", "paper", "d",
             "their training loop"))


def maze_settings() -> pd.DataFrame:
    """DBC − BC on MAZE under each stored setting of :func:`_maze_settings`, by the
    book's rule: one row per setting (``setting``, ``seeds``, ``steps``, the policy's
    training steps, ``difference``, ``low``, ``high``, ``verdict``, and ``said``, the
    setting in words); a setting not stored has no row."""
    from dbc_book.experiments.authors_settings import AuthorsSettingsConfig, point_keys
    from dbc_book.experiments.differences import difference_curve

    rows = []
    for label, experiment, budget, part, said in _maze_settings():
        found = load_stored(experiment, budget)
        if found is None:
            continue
        curve = difference_curve(found[0], "policy_steps")
        if part is not None:
            keys = point_keys(AuthorsSettingsConfig.from_budget(get_budget(budget)))
            curve = curve[curve.variant == keys[part][1]]
        if len(curve) == 1:
            r = curve.iloc[0]  # a run without a steps row trained its budget's length
            steps = r.x if r.x == r.x else found[1]["config"]["budget"]["policy_steps"]
            rows.append({"setting": label, "said": said, "steps": int(steps), **{
                c: r[c] for c in ("seeds", "difference", "low", "high", "verdict")}})
    return pd.DataFrame(rows, columns=["setting", "said", "seeds", "steps", "difference",
                                       "low", "high", "verdict"])


def training_lengths(settings: pd.DataFrame) -> str:
    """How long the policies of :func:`maze_settings` train, top to bottom, in a sentence
    for the figure's caption: "Policies train 10,000 steps in the top 3 settings and
    288,000 in the bottom 2." """
    runs: list[list[int]] = []  # [steps, how many settings in a row]
    for steps in settings["steps"]:
        if runs and runs[-1][0] == steps:
            runs[-1][1] += 1
        else:
            runs.append([steps, 1])
    if len(runs) == 1:
        return f"Policies train {runs[0][0]:,} steps in every setting."
    where = ["in the top {}"] + ["in the next {}"] * (len(runs) - 2) + ["in the bottom {}"]
    said = [f"{steps:,}{' steps' if k == 0 else ''} {w.format(n)} setting{'s' * (n > 1)}"
            for k, ((steps, n), w) in enumerate(zip(runs, where))]
    return "Policies train " + ", ".join(said[:-1]) + " and " + said[-1] + "."


def paper_maze_gain() -> float:
    """The paper's DBC − BC on MAZE (Table 1), in points."""
    return paper_numbers.TABLE1[("DBC", "maze")][0] - paper_numbers.TABLE1[("BC", "maze")][0]


def draw_maze_settings(path: Path) -> Path:
    """The landing page's figure, :func:`maze_settings` with the paper's gain marked
    (:func:`dbc_book.plotting.plot_setting_differences`), written as a PNG to ``path``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dbc_book.plotting import plot_setting_differences

    ax = plot_setting_differences(maze_settings(), paper_maze_gain())
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    ax.figure.savefig(path, dpi=150, bbox_inches="tight")
    plt.close(ax.figure)
    return path


_HEADLINE = {"reproduced": "On MAZE, the paper's main task, DBC beats BC",
             "contradicted": "On MAZE, the paper's main task, DBC falls behind BC",
             "inconclusive": "On MAZE, the paper's main task, DBC does not beat BC"}


def what_we_found(figure: str | None = None) -> str:
    """The landing page's headline: at most five plain bullets, every number read from
    the stored results and decided by the book's rule, then the figure at ``figure`` (a
    path relative to the page) when given.

    Raises:
        ValueError: when the book's own MAZE comparison is not stored (the headline is
            about it).
    """
    from dbc_book.paper_claims import claims_overview

    settings = maze_settings()
    if settings.empty or settings.setting.iloc[0] != _maze_settings()[0][0]:
        raise ValueError("the headline needs the stored maze_power results (python -m "
                         "dbc_book reproduce maze_power)")
    first = settings.iloc[0]
    bullets = [
        f"**{_HEADLINE[first.verdict]}.** We train both on the authors' demonstrations "
        f"with {first.seeds} seeds; each seed pairs a BC and a DBC run on the same data "
        f"and test episodes. DBC − BC, the difference of their success rates, is "
        f"{first.difference:+.1f} points, with a 95% interval (the range that likely holds "
        f"the true difference) from {first.low:+.1f} to {first.high:+.1f}. "
        f"The paper reports {paper_maze_gain():+.1f}. We call a gain *reproduced* when its "
        f"whole interval lies above zero, *contradicted* when it lies below, and "
        f"*inconclusive* otherwise."]
    rest = settings.iloc[1:]
    if not rest.empty:
        ahead = rest[rest.verdict == "reproduced"]
        behind = rest[rest.verdict == "contradicted"]
        said = ("none of them gives DBC a reproduced gain" if ahead.empty else
                "DBC's gain is reproduced with " + _listed(ahead.said))
        if not behind.empty:
            said += "; with " + _listed(behind.said) + ", DBC is behind"
        bullets.append(f"**{'Nor do' if ahead.empty else 'So do some of'} the authors' own "
                       f"settings** (the figure). Put back one at a time, {said}.")
    bullets += _lambda_bullet() + _baselines_bullet()
    overview = claims_overview()
    counted = overview[overview.verdict.isin(DECIDED)]
    v = counted.verdict.value_counts()
    bullets.append(
        f"**In all**, of the comparisons that test the paper's claims, our runs find "
        f"{v.get('reproduced', 0)} reproduced, {v.get('contradicted', 0)} contradicted "
        f"and {v.get('inconclusive', 0)} inconclusive; the page {{doc}}`claims` gives "
        f"each, in detail.")
    text = "\n".join(f"- {b}" for b in bullets)
    if figure:
        text += (f"\n\n```{{figure}} {figure}\n:alt: DBC minus BC on MAZE under each "
                 f"setting, with its interval, and the paper's gain\n:width: 100%\n\n"
                 f"DBC − BC on MAZE under each setting: the mean over seeds (dot) and its "
                 f"95% interval (bar), with the rule's verdict and its seeds; the dashed "
                 f"line is the paper's gain ({{doc}}`chapter 3 <../notebooks/03_dbc>`). "
                 f"{training_lengths(settings)}\n```")
    return text


def _lambda_bullet() -> list[str]:
    """The headline's bullet on the weight λ (chapter 7): where DBC − BC is reproduced
    on our expert's data, whether it survives the correction for the study's other
    comparisons, and what the same weights give on the authors' data."""
    from dbc_book.experiments import ablations

    found = load_stored("lambda", STORED_BUDGET)
    if found is None:
        return []
    t = ablations.lambda_claims(found[0])
    gains = t[t["the paper's claim"].str.endswith("> BC") & (t.verdict == "reproduced")]
    if gains.empty:
        return ["**No weight λ gives DBC a reproduced gain** over BC on our expert's "
                "demonstrations ({doc}`chapter 7 <../notebooks/07_ablations>`)."]
    listed = _listed(f"{c.split('(')[1].split(')')[0].replace('=', ' = ')} ({d} points)"
                     for c, d in zip(gains["the paper's claim"], gains["mean difference"]))
    held = (gains["family-wise"] == "reproduced").sum()
    said = (f"**A larger weight λ than the paper's helps a little, on our own data "
            f"only.** On our scripted expert's demonstrations DBC's gain is reproduced at "
            f"{listed}, ")
    said += ("and it survives" if held == len(gains) else "but it does not survive") + (
        " the correction for the study's other comparisons")
    theirs = load_stored("lambda_authors_protocol", STORED_BUDGET)
    if theirs is not None:
        a = ablations.lambda_claims(theirs[0])
        same = a[a["the paper's claim"].isin(gains["the paper's claim"])]
        if not same.empty:
            said += ("; on the authors' demonstrations it is " +
                     _listed(f"*{v}*" for v in same.verdict))
    return [said + " ({doc}`chapter 7 <../notebooks/07_ablations>`)."]


def _baselines_bullet() -> list[str]:
    """The headline's bullet on the other imitation methods: the parts of C2 and C4
    (DBC against Implicit BC and Diffusion Policy) whose gain is reproduced."""
    from dbc_book.paper_claims import claims_overview

    df = claims_overview()
    wins = df[df.claim.isin(["C2", "C4"]) & (df.verdict == "reproduced")
              & ~df.part.str.contains("DBC > BC")]
    if wins.empty:
        return []
    by_method: dict[str, list[str]] = {}
    for part in wins.part:
        task, other = part.split(": DBC > ")
        by_method.setdefault(other.split(" (")[0], []).append(task.split(" (")[0])
    said = "; over ".join(f"{m} ({_METHODS[m]}) on {_listed(tasks)}"
                          for m, tasks in by_method.items())
    return [f"**DBC does beat {'a weaker method' if len(by_method) == 1 else 'weaker methods'}"
            f".** Its gain is reproduced over {said} "
            f"({{doc}}`chapter 8 <../notebooks/08_benchmark>`)."]


# The other imitation methods, in a reader's words (the headline names them before the
# chapter that defines them)
_METHODS = {"Implicit BC": "a policy that scores actions with a learned energy",
            "Diffusion Policy": "a policy that samples its actions from a diffusion model"}


def _listed(items) -> str:
    """``"a, b and c"``."""
    items = list(items)
    return " and ".join(items) if len(items) < 3 else ", ".join(items[:-1]) + " and " + items[-1]


# The glance table's rows: (what the row shows, in a reader's words; the label of the part
# of the page "Claims" it reads). Twelve of the claims' parts, so that the table is read
# at a glance; the page "Claims" has them all.
GLANCE_PARTS = (
    ("MAZE, the book's settings: DBC > BC",
     "the authors' data, the authors' protocol, 10 seeds"),
    ("MAZE, the authors' settings and training loop: DBC > BC", "(d)"),
    ("Open maze, stricter test: BC reaches seen goals more often than unseen ones",
     "stricter test: π_BC, seen goals > unseen goals"),
    ("Spiral: π_DM strays further from the expert's path than π_BC",
     "distance to the expert's trajectories: π_DM > π_BC (training starts)"),
    ("Guides, with BC: DM > EBM", "with BC: DM > EBM"),
    ("DM guide: with BC > without BC", "DM: with BC > without BC"),
    ("The weight: λ = 5 > λ = 20", "λ=5 > λ=20"),
    ("The normalized loss > the loss without normalization",
     "DBC with L_DM > DBC with L_agent alone"),
    ("FETCHPICK: DBC > BC", "FETCHPICK: DBC > BC"),
    ("FETCHPICK: DBC > Implicit BC", "FETCHPICK: DBC > Implicit BC"),
    ("WALKER: DBC ≈ BC (return)", "WALKER: DBC ≈ BC (return)"),
    ("WALKER: DBC > Implicit BC (return)", "WALKER (6-D actions): DBC > Implicit BC (return)"),
)

GLANCE_COLUMNS = ["chapter", "result", "ours", "paper", "difference [95% interval]", "verdict"]


def _overview_row(overview: pd.DataFrame, label: str) -> pd.Series | None:
    """The part of the page "Claims" labelled ``label`` (or whose label starts with it,
    for C1's lettered parts); ``None`` where there is none."""
    rows = overview[(overview.part == label)
                    | (label.startswith("(") & overview.part.str.startswith(label))]
    return rows.iloc[0] if len(rows) == 1 else None


def results_at_a_glance() -> Table:
    """Twelve of the claims' parts (:data:`GLANCE_PARTS`) as the page "Claims" decides
    them from the stored results: ours and the paper's numbers (the two sides of each
    comparison), the mean paired difference with its 95% interval, and the verdict (the
    landing page). A part without stored results shows "—"."""
    from dbc_book.paper_claims import claims_overview

    overview = claims_overview()
    rows = []
    for what, label in GLANCE_PARTS:
        r = _overview_row(overview, label)
        if r is None:
            rows.append((MISSING, what, MISSING, MISSING, MISSING, MISSING))
            continue
        diff = (MISSING if r["95% interval"] == MISSING
                else f"{r['mean difference']} {r['95% interval']}")
        verdict = verdict_words(r["verdict"], r["rule verdict"], r["superseded by"]
                                and superseding_run(overview, r["superseded by"]))
        rows.append((r["chapter"][:2].lstrip("0"), what, f"{r['ours']} ({r['seeds']} seeds)",
                     r["paper"], diff, verdict))
    df = pd.DataFrame(rows, columns=GLANCE_COLUMNS)
    return Table(df, note="Ours: mean ± standard deviation over seeds of the two sides of "
                          "each comparison (success rate in %, or return). The difference: "
                          "the result's first side minus its second (for most rows DBC − "
                          "BC), the mean over paired seeds with its 95% interval; the "
                          "verdict: the book's rule. — : none.")


def glance_markdown() -> str:
    """:func:`results_at_a_glance` as a Markdown table with links to the chapters (the
    book's landing page builds it with this). Three columns, so that it fits a phone:
    each result names its chapter, ours and the paper's numbers share a cell, and the
    verdict follows the difference it decides."""
    df = results_at_a_glance().df
    lines = ["| result A > B (chapter) | ours; the paper | A − B [95% interval]: verdict |",
             "|---|---|---|"]
    for chapter, what, ours, theirs, diff, verdict in df.itertuples(index=False):
        link = (f" ({{doc}}`chapter {chapter} <../notebooks/{_CHAPTERS[chapter]}>`)"
                if chapter in _CHAPTERS else "")
        shown = f"**{verdict}**" if verdict in ("reproduced", "contradicted") else verdict
        decided = shown if diff == MISSING else f"{stats.interval_on_one_line(diff)}: {shown}"
        numbers = f"ours {_nbsp(ours)}; the paper {_nbsp(theirs)}"
        cells = [f"{what}{link}", numbers, decided]
        lines.append("| " + " | ".join(c.replace("|", "\\|") for c in cells) + " |")
    return "\n".join(lines)


_CHAPTERS = {p[:2].lstrip("0"): p for p in (
    "01_bc_maze", "02_diffusion_model", "03_dbc", "04_generalization",
    "05_manifold_overfitting", "06_generative_models", "07_ablations", "08_benchmark",
    "09_where_dbc_helps")}


def _nbsp(text: str) -> str:
    """``"87.2 ± 3.2"`` kept on one line (a line may break before "vs")."""
    return text.replace(" ± ", "\u00a0±\u00a0")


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
        machine = machine_words(meta.get("machine"))
        lines.append(f"| `{name}` | `python -m dbc_book reproduce {name} --budget "
                     f"{STORED_BUDGET}` | {wall / 60:.0f} | {machine}, "
                     f"{str(meta.get('date', ''))[:10]} |" if wall is not None else
                     f"| `{name}` | `python -m dbc_book reproduce {name} --budget "
                     f"{STORED_BUDGET}` | — | {machine} |")
    return "\n".join(lines)
