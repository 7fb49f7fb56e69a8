"""compare.md/.csv, compare_claims.csv, design.json, the comparison figure and the overview of
every experiment, from the measures and verdicts of :mod:`fpfm_cli.analysis.compare`."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pandas as pd
from matplotlib.figure import Figure

from fpfm_cli.analysis import stats, tables
from fpfm_cli.analysis.compare import (
    ALL,
    COUNTS,
    JITTER_NOTE,
    STALL,
    about,
    claim_of,
    claims_frame,
    compare_frame,
    default_design,
    difference_name,
    is_difference,
    load_claims,
    margin_of,
)
from fpfm_cli.analysis.design import Design
from fpfm_cli.report import plots
from fpfm_cli.report.markdown import frame_label, headline, markdown_table, model_text
from fpfm_cli.report.rule_activity_table import activity_sections
from fpfm_cli.results.folder import group_name, load_summary, load_trace, summary_settings
from fpfm_cli.runtime.errors import FpfmError, problem
from fpfm_cli.runtime.files import atomic_savefig, atomic_write, atomic_write_text

FIGURE = "compare_trajectories.png"
CLAIMS_FILE = "compare_claims.csv"
OVERVIEW = "compare_overview.md"
DESIGN_FILE = "design.json"  # settings group (hash-seed) -> the design its comparison ran


# --- design.json ------------------------------------------------------------------------------


def _designs(folder: Path) -> dict[str, dict[str, Any]]:
    path = Path(folder) / DESIGN_FILE
    if not path.is_file():
        return {}
    try:
        found = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as error:
        expected = "the designs of fpfm compare (JSON)"
        raise FpfmError(problem(str(path), "", expected, str(error))) from None
    if not isinstance(found, dict):
        raise FpfmError(problem(str(path), "", "a mapping settings group -> design"))
    return found


def stored_design(folder: Path, group: str) -> Design | None:
    """The design ``folder``'s comparison of settings group ``group`` ran (None: none)."""
    record = _designs(folder).get(group)
    if record is None:
        return None
    try:
        return Design(int(record["block"]), int(record["max_pairs"]), float(record["alpha"]))
    except (KeyError, TypeError, ValueError):
        raise FpfmError(
            problem(str(Path(folder) / DESIGN_FILE), group, "block, max_pairs, alpha", record)
        ) from None


def check_design(folder: Path, group: str, design: Design) -> None:
    """:class:`FpfmError` unless ``design`` is the one the folder's earlier comparison of
    these settings and seed ran (a design is fixed before any result: changing it after the
    looks were seen would spend α again)."""
    found = stored_design(folder, group)
    if found is not None and found != design:
        given = (
            f"--runs {found.block}"
            if found.is_fixed
            else (f"--block {found.block} --max-pairs {found.max_pairs}")
        )
        raise FpfmError(
            f"{Path(folder) / DESIGN_FILE}: {group}: expected the design these runs were "
            f"compared with ({given}), found block {design.block}, max pairs "
            f"{design.max_pairs}; a new design needs new runs (another --seed or --out)"
        )


def write_design(staging: Path, group: str, design: Design, previous: Path) -> Path:
    """Write ``staging/design.json``: ``previous``'s designs with ``group``'s set."""
    designs = _designs(previous) | {group: design.record()}
    return atomic_write_text(Path(staging) / DESIGN_FILE, json.dumps(designs, indent=2) + "\n")


def design_of_folder(folder: Path, summary: dict[str, Any]) -> Design | None:
    """The stored design of the summary's settings group in ``folder`` (None: none)."""
    return stored_design(folder, group_name(summary_settings(summary)))


# --- compare.md -------------------------------------------------------------------------------

RULE = (
    "How a verdict is reached: the design above is fixed before any result. At look k the "
    "first k × block runs of each controller pair by seed; per measure the per-seed "
    "differences A − B (the first controller against a baseline) give a two-sided paired "
    "t-test of mean 0 (p) and the two one-sided tests of ± the measure's margin (TOST). A is "
    "*the same* when TOST rejects at the look's level (half of it per side), else *better* or "
    "*worse* when the t-test rejects, over the claim's measures by Holm's step-down (the "
    "j-th smallest p of m held to the look's level of the design spent at α / (m − j + 1)), "
    "else *inconclusive*. The claim is **not supported** when A is worse on a deciding "
    "measure or the same on all of them, **supported** when it is better on one and "
    "significantly above −margin on every one, and **inconclusive** otherwise (or with "
    f"fewer than {stats.MIN_PAIRS} pairs); an inconclusive look runs the next block, up to "
    "the cap. Intervals are descriptive (BCa bootstrap of the mean difference over the "
    "look's pairs). See docs/statistics.md."
)


def design_lines(design: Design, decided: dict[str, int]) -> list[str]:
    """compare.md's design: block, cap, each look's pairs, boundary, level and α spent, and
    the look each claim (baseline label → look) stopped at."""
    kind = (
        f"fixed n: one look at {design.block} pairs (`--runs {design.block}`)"
        if design.is_fixed
        else f"group-sequential: blocks of {design.block} pairs up to {design.max_pairs} "
        f"(`--block {design.block} --max-pairs {design.max_pairs}`)"
    )
    table = pd.DataFrame(
        {
            "pairs": [design.pairs(k) for k in range(1, design.looks + 1)],
            "boundary on |Z|": [f"{c:.3f}" for c in design.boundaries()],
            "two-sided level": [f"{design.level(k):.3g}" for k in range(1, design.looks + 1)],
            "α spent (cumulative)": [f"{a:.3g}" for a in design.spent()],
        },
        index=[f"look {k}" for k in range(1, design.looks + 1)],
    )
    stops = "; ".join(f"against {b}: look {k}" for b, k in decided.items())
    return [
        f"Design ({kind}), α = {design.alpha:g} two-sided, Lan–DeMets O'Brien–Fleming "
        f"spending; stored in `{DESIGN_FILE}`, so that a rerun continues it. Stopped {stops}.",
        "",
        markdown_table(table),
    ]


def interval_text(measure: str, row: pd.Series, sign: bool = False) -> str:
    """ "mean [low, high]" of a ``compare.csv`` row in the measure's decimals."""
    ci = stats.Interval(
        int(row["n"]), float(row["mean"]), float(row["ci_low"]), float(row["ci_high"])
    )
    return ci.text(ALL[measure].decimals, sign)


def count_text(row: pd.Series) -> str:
    """ "k/n" runs of a count measure's row."""
    return "—" if row["n"] == 0 else f"{round(row['mean'] * row['n'])}/{row['n']}"


def p_text(p: float) -> str:
    """A p-value as "p = 0.012", "p < 0.001", or "p —" when there is none."""
    if pd.isna(p):
        return "p —"
    return "p < 0.001" if p < 0.001 else f"p = {p:.3f}"


def _controllers(frame: pd.DataFrame) -> list[str]:
    return list(dict.fromkeys(frame.loc[~is_difference(frame), "controller"]))


def _baselines(frame: pd.DataFrame) -> list[str]:
    """The controllers the first one is paired with, in order."""
    return _controllers(frame)[1:]


def _by_measure(frame: pd.DataFrame, controller: str) -> pd.DataFrame:
    return frame[frame["controller"] == controller].set_index("measure")


def _difference(frame: pd.DataFrame, baseline: str) -> pd.DataFrame:
    """The difference rows first controller − ``baseline``, by measure."""
    return _by_measure(frame, difference_name(_controllers(frame)[0], baseline))


def measures_table(frame: pd.DataFrame) -> pd.DataFrame:
    """compare.md's table: a row per measure, mean [95 % CI] per controller, then per baseline
    B the first controller A − B at the deciding look, the t-test's p (and Holm's for a
    deciding measure), the margin and A's outcome."""
    out = pd.DataFrame(index=[m.heading for m in ALL.values()])
    controllers = _controllers(frame)
    labels = {c: frame_label(frame, c) for c in controllers}
    for c in controllers:
        rows = _by_measure(frame, c)
        out[labels[c]] = [
            (f"{count_text(rows.loc[k])} · " if k in COUNTS else "") + interval_text(k, rows.loc[k])
            for k in ALL
        ]
    baselines = _baselines(frame)
    for b in baselines:
        diff = _difference(frame, b)
        a_minus_b = f"{labels[controllers[0]]} − {labels[b]}"
        tag = "" if len(baselines) == 1 else f" ({labels[b]})"
        out[a_minus_b] = [interval_text(k, diff.loc[k], sign=True) for k in ALL]
        out[f"t-test p, Holm p{tag}"] = [
            p_text(diff.loc[k, "p_value"])
            + (f", Holm {p_text(diff.loc[k, 'p_holm'])[2:]}" if diff.loc[k, "decides"] else "")
            for k in ALL
        ]
        if b == baselines[0]:
            out["margin"] = [f"±{margin_of(k):g}" for k in ALL]
        out[f"{labels[controllers[0]]} is{tag}"] = [
            diff.loc[k, "outcome"] + (" (decides)" if diff.loc[k, "decides"] else "") for k in ALL
        ]
    return out


def _stall_counts(frame: pd.DataFrame) -> str:
    return ", ".join(
        f"{frame_label(frame, c)} {count_text(_by_measure(frame, c).loc['stall'])} runs"
        for c in _controllers(frame)
    )


def verdict_lines(frame: pd.DataFrame, experiment: str) -> list[str]:
    """compare.md's verdict: per baseline the claim, the verdict, the deciding differences;
    then the rule."""
    controllers = _controllers(frame)
    if len(controllers) < 2:
        return [
            "A verdict needs runs of two controllers on the same seeds; this summary has "
            + ", ".join(f"`{c}`" for c in controllers)
            + ".",
            "",
        ]
    lines: list[str] = []
    for baseline in _baselines(frame):
        lines += _verdict_against(frame, experiment, baseline)
    return [
        *lines,
        f"Stalls (stuck episodes over {STALL:g} s), a count shown beside the "
        f"stuck times and deciding nothing on its own: {_stall_counts(frame)}.",
        "",
        RULE,
        "",
    ]


def _verdict_against(frame: pd.DataFrame, experiment: str, baseline: str) -> list[str]:
    subject, versus = frame_label(frame, _controllers(frame)[0]), frame_label(frame, baseline)
    diff = _difference(frame, baseline)
    deciding = diff[diff["decides"].astype(bool)]
    pairs = int(deciding["n"].min())
    lines = [
        f"**Claim: {subject} lets the robots {claim_of(experiment).text}, against "
        f"{versus}.** Verdict: "
        f"**{deciding['verdict'].iloc[0]}** (look {int(deciding['look'].iloc[0])}, runs "
        f"paired by seed: {pairs}, boundary |Z| ≥ {float(deciding['boundary'].iloc[0]):.3f}).",
        "",
    ]
    if pairs < stats.MIN_PAIRS:
        lines += [
            f"Fewer than {stats.MIN_PAIRS} pairs decide nothing (here {pairs}; "
            "`fpfm compare` runs blocks of 20 by default).",
            "",
        ]
    lines += [
        f"Deciding measures, {subject} − {versus} (mean over the pairs "
        f"[{stats.PERCENT} interval]):",
        "",
    ]
    for key, r in deciding.iterrows():
        lines.append(f"- {measured_difference(key, r)}: **{r['outcome']}**.")
    return [*lines, ""]


def measured_difference(measure: str, row: pd.Series) -> str:
    """A difference row as "label: mean [low, high] unit, t-test p, Holm p (level), margin"."""
    m = ALL[measure]
    unit = f" {m.unit}" if m.unit else ""
    return (
        f"{m.label}: {interval_text(measure, row, sign=True)}{unit}, t-test "
        f"{p_text(row['p_value'])}, Holm {p_text(row['p_holm'])} (level "
        f"{row['level']:.3g}), margin ±{margin_of(measure):g}{unit}"
    )


def console_verdicts(frame: pd.DataFrame, experiment: str) -> list[str]:
    """``fpfm compare``'s verdict lines: per baseline the claim, its verdict and look, then each
    deciding measure's difference (mean [interval]), p, Holm's p, margin and outcome."""
    controllers = _controllers(frame)
    if len(controllers) < 2:
        return []
    subject, lines = frame_label(frame, controllers[0]), []
    for baseline in controllers[1:]:
        diff = _difference(frame, baseline)
        deciding = diff[diff["decides"].astype(bool)]
        pairs = int(deciding["n"].min())
        few = f"; fewer than {stats.MIN_PAIRS} decide nothing" if pairs < stats.MIN_PAIRS else ""
        versus = frame_label(frame, baseline)
        lines += [
            f"claim: {subject} lets the robots {claim_of(experiment).text}, against {versus}",
            f"verdict: {deciding['verdict'].iloc[0]} (look {int(deciding['look'].iloc[0])}: "
            f"{pairs} runs paired by seed{few}); "
            f"deciding measures, {subject} − {versus} (mean [{stats.PERCENT} interval]):",
        ]
        lines += [f"  {measured_difference(k, r)}: {r['outcome']}" for k, r in deciding.iterrows()]
    return lines


def _labels(summary: dict[str, Any]) -> dict[str, str]:
    return {c: tables.label(summary, c) for c in tables.controllers(summary)}


def _controllers_note(summary: dict[str, Any], labels: dict[str, str]) -> str:
    """Each controller's label, name and settings (its registry entry's ``about``)."""
    parts = []
    for c, label in labels.items():
        text = about(tables.controller_runs(summary, c))
        parts.append(f"{label} (`{c}`" + (f": {text})" if text else ")"))
    return f"Controllers: {'; '.join(parts)}."


def _decided_looks(frame: pd.DataFrame) -> dict[str, int]:
    """Baseline label → the look its claim stopped at."""
    return {
        frame_label(frame, b): int(_difference(frame, b)["look"].iloc[0]) for b in _baselines(frame)
    }


def _markdown_text(
    summary: dict[str, Any], frame: pd.DataFrame, design: Design, activity: list[str]
) -> str:
    name = summary["experiment"]
    controllers = _controllers(frame)
    labels = {c: tables.label(summary, c) for c in controllers}
    runs = tables.controller_runs(summary, controllers[0])
    metric = summary["settings"].get("metrics", {})
    reasons = load_claims().reasons
    lines = [
        f"# {name}: {' against '.join(labels.values())}",
        "",
        summary.get("description", ""),
        "",
        f"Source `{summary.get('source', '?')}`, fpfm {summary.get('fpfm_version', '?')}. "
        f"Every controller ran runs {runs[0]['run']}–{runs[-1]['run']} of base seed "
        f"{runs[0]['seed']}: run k draws the same start jitter, LiDAR and comms noise "
        "streams for each, so runs pair by seed.",
        "",
        _controllers_note(summary, labels),
        "",
        f"Perception and contact: {model_text(summary)}.",
        "",
        "## Measures",
        "",
        f"Mean over runs [{stats.PERCENT} interval] of each run's worst robot (max "
        "of stuck, oscillation and error, min of clearance and distance); intervals are "
        "BCa bootstrap over runs, Wilson for the counts of runs (k/n · fraction). A − B "
        "(the first controller against another): the mean of the per-seed differences with "
        'its bootstrap interval; "A is" applies the margin (see the verdict\'s rule).',
        "",
        markdown_table(measures_table(frame)),
        "## Verdict",
        "",
        *design_lines(design, _decided_looks(frame)),
        *verdict_lines(frame, name),
        "Margins (`fpfm_cli/data/claims.yaml`): "
        + "; ".join(f"{ALL[k].label} ±{margin_of(k):g}: {r}" for k, r in reasons.items())
        + ".",
        "",
        *activity,
        "## Definitions",
        "",
        f"Stuck: E_t > {metric.get('stuck_e_t', '?')} m while |v| < "
        f"{metric.get('stuck_speed', '?')} m/s or the net displacement over the last "
        f"{metric.get('stuck_window', '?')} s is below that speed; a stall is a stuck "
        f"episode over {STALL:g} s; success: within {metric.get('success_tolerance', '?')} m "
        f"of the final target at most {metric.get('success_grace', '?')} s after the "
        "reference stopped, no contact (a body within 1 mm of an obstacle or another "
        "robot), through every `metrics.gates` segment; ω reversals outside a "
        f"{metric.get('omega_deadband', '?')} rad/s dead band. {JITTER_NOTE}",
        "",
        "Headlines: " + "; ".join(headline(summary, c) for c in controllers) + ".",
        "",
        "## Figures",
        "",
        f"![Trajectories of run {runs[0]['run']} per controller]({FIGURE})",
        "",
        f"*Run {runs[0]['run']} of each controller in full, the other runs thinly; same axes.*",
        "",
    ]
    return "\n".join(lines)


def _stacked(traces: list[pd.DataFrame]) -> bool:
    """Panels one above the other when the scene is much wider than tall."""
    frame = pd.concat(traces)
    return bool(frame["x"].max() - frame["x"].min() > 2 * (frame["y"].max() - frame["y"].min()))


def plot_comparison(traces: dict[str, dict[int, pd.DataFrame]], summary: dict[str, Any]) -> Figure:
    """One trajectory panel per controller (first run in full, others thin), equal axes limits."""
    stacked = _stacked([t for runs in traces.values() for t in runs.values()])
    n = len(traces)
    size = (11.0, 0.6 + 3.2 * n) if stacked else (2.0 + 6.0 * n, 6.0)
    fig = Figure(figsize=size, layout="constrained")
    axes = (
        list(fig.subplots(n, 1) if stacked else fig.subplots(1, n)) if n > 1 else [fig.subplots()]
    )
    for k, (ax, (controller, runs)) in enumerate(zip(axes, traces.items(), strict=True)):
        first = min(runs)
        overlay = {f"run {r}": runs[r] for r in sorted(runs, key=lambda r: r != first)}
        text = about(tables.controller_runs(summary, controller))
        title = tables.label(summary, controller) + (f" ({text})" if text else "")
        title += f", run {first}"
        plots.draw_trajectories(
            ax, overlay, summary["geometry"], title, legend=k == (0 if stacked else n - 1)
        )
    limits = [ax.dataLim for ax in axes]
    corners = [(b.x0, b.y0) for b in limits] + [(b.x1, b.y1) for b in limits]
    for ax in axes:  # the same data limits and box: the same axes limits after equal aspect
        ax.update_datalim(corners)
        ax.autoscale_view()
    return fig


def write_compare(
    exp_dir: Path,
    summary: dict[str, Any] | None = None,
    traces: dict[str, dict[int, pd.DataFrame]] | None = None,
) -> list[Path]:
    """Write compare.csv, compare_claims.csv, compare.md and the trajectory figure of
    ``exp_dir``; return them. ``summary`` and ``traces`` (controller → run → trace) are read
    from the folder unless the caller has them already; the design is the folder's
    ``design.json``'s for the summary's settings (else the fixed n of the pairs there)."""
    folder = Path(exp_dir)
    summary = load_summary(folder / "summary.json") if summary is None else summary
    design = design_of_folder(folder, summary) or default_design(summary)
    frame = compare_frame(summary, design)
    if traces is None:
        traces = {
            c: {
                run["run"]: load_trace(folder / run["trace"])
                for run in tables.controller_runs(summary, c)
            }
            for c in tables.controllers(summary)
        }
    return [
        atomic_write(folder / "compare.csv", lambda fh: frame.to_csv(fh, index=False)),
        atomic_write(folder / CLAIMS_FILE, lambda fh: claims_frame(frame).to_csv(fh, index=False)),
        atomic_savefig(plot_comparison(traces, summary), folder / FIGURE, dpi=130),
        atomic_write_text(
            folder / "compare.md",
            _markdown_text(summary, frame, design, activity_sections(folder, _labels(summary))),
        ),
    ]


# --- all experiments ------------------------------------------------------------------------

_OVERVIEW_MEASURES = (
    "success",
    "collision",
    "stall",
    "stuck_time",
    "longest_stuck",
    "reversals_near_per_m",
    "min_clearance",
    "avg_E_t",
)


def _overview_cell(key: str, row: pd.Series) -> str:
    return count_text(row) if key in COUNTS else interval_text(key, row)


def _overview_verdicts(name: str, frame: pd.DataFrame) -> list[str]:
    controllers = _controllers(frame)
    lines = []
    for baseline in controllers[1:]:
        diff = _difference(frame, baseline)
        deciding = diff[diff["decides"].astype(bool)]
        parts = [
            f"{ALL[k].label} {interval_text(k, r, sign=True)} {ALL[k].unit} {r['outcome']}".replace(
                "  ", " "
            )
            for k, r in deciding.iterrows()
        ]
        lines.append(
            f"- **{name}** — {frame_label(frame, controllers[0])} lets the robots "
            f"{claim_of(name).text}, against {frame_label(frame, baseline)}: "
            f"**{deciding['verdict'].iloc[0]}** ({int(deciding['n'].min())} pairs; "
            f"{frame_label(frame, controllers[0])} − {frame_label(frame, baseline)}: "
            + "; ".join(parts)
            + ")."
        )
    return lines


def overview_text(root: Path) -> str:
    """Markdown: one row per experiment × controller of every ``root/*/compare.csv`` (mean
    [95 % CI], counts k/n runs), then each experiment's verdicts with their deciding
    differences. Hidden folders (another command's staging or debris) are not read."""
    found, stale = {}, []
    for path in sorted(Path(root).glob("[!.]*/compare.csv")):  # no command's hidden staging
        try:
            frame = pd.read_csv(path)
        except FileNotFoundError:  # its folder replaced since the scan: the next writer sees it
            continue
        if "measure" in frame.columns and set(_OVERVIEW_MEASURES) <= set(frame["measure"]):
            found[path.parent.name] = frame
        else:  # written before the intervals, or before a measure the overview shows
            stale.append(path.parent.name)
    if not found and not stale:
        return "No comparisons yet (run `fpfm compare FILE`).\n"
    rows, settings = {}, []
    for name, frame in found.items():
        for c in _controllers(frame):
            by = _by_measure(frame, c)
            rows[f"{name} — {frame_label(frame, c)}"] = {
                ALL[k].heading: _overview_cell(k, by.loc[k]) for k in _OVERVIEW_MEASURES
            }
            if isinstance(text := by["gains"].iloc[0], str) and text:
                settings.append(f"{name} {frame_label(frame, c)} {text}")
    lines = ["# Controllers compared, every experiment", ""]
    if rows:
        lines += [
            markdown_table(pd.DataFrame.from_dict(rows, orient="index")),
            f"Cells: mean over runs [{stats.PERCENT} interval] of each run's worst "
            "robot; collisions and stalls as k/n runs. Settings: " + "; ".join(settings) + ".",
            "",
        ]
    lines += [v for name, frame in found.items() for v in _overview_verdicts(name, frame)]
    lines += [
        f"- **{name}**: compare.csv predates the measures shown here; rerun `fpfm compare {name}`."
        for name in stale
    ]
    return "\n".join(lines) + "\n"


def write_overview(root: Path) -> Path:
    """Write ``root/compare_overview.md`` from every ``root/*/compare.csv``."""
    return atomic_write_text(Path(root) / OVERVIEW, overview_text(root))
