"""compare.md/.csv, compare_claims.csv, the comparison figure and the overview of every
experiment, from the measures and verdicts of :mod:`fpfm_cli.analysis.compare`."""

from __future__ import annotations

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
    difference_name,
    is_difference,
)
from fpfm_cli.report import plots
from fpfm_cli.report.markdown import frame_label, headline, markdown_table, model_text
from fpfm_cli.results.folder import load_summary, load_trace
from fpfm_cli.runtime.files import atomic_savefig, atomic_write, atomic_write_text

FIGURE = "compare_trajectories.png"
CLAIMS_FILE = "compare_claims.csv"
OVERVIEW = "compare_overview.md"


# --- compare.md -------------------------------------------------------------------------------

RULE = (
    f"How a verdict is reached: per measure, the per-seed differences A − B (the first "
    f"controller against a baseline) give a mean "
    f"with a {stats.PERCENT} BCa bootstrap interval ({stats.RESAMPLES:,} resamples, "
    f"generator seed {stats.SEED}). A is *the same* when that interval lies inside "
    "± the measure's margin, else *better* or *worse* when it lies wholly on A's "
    "favourable or unfavourable side of 0 and Wilcoxon's signed-rank test of the same "
    "differences agrees (p < 0.05), else *inconclusive*. The claim is **not "
    "supported** when A is worse on a deciding measure or the same on all of them, "
    "**supported** when it is better on one and no interval reaches a disadvantage beyond "
    "the margin, and **inconclusive** otherwise, or with fewer than "
    f"{stats.MIN_PAIRS} paired runs. Counts of runs "
    "(collisions, stalls) carry a Wilson interval and decide only as paired 0/1 "
    "differences. See docs/statistics.md."
)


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
    """Wilcoxon's p-value as "p = 0.012", "p < 0.001", or "p —" when every difference is 0."""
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
    B the first controller A − B, Wilcoxon's p, the margin and A's outcome."""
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
        out[f"Wilcoxon{tag}"] = [p_text(diff.loc[k, "p_value"]) for k in ALL]
        if b == baselines[0]:
            out["margin"] = [f"±{m.margin:g}" for m in ALL.values()]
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
        f"**{deciding['verdict'].iloc[0]}** (runs paired by seed: {pairs}).",
        "",
    ]
    if pairs < stats.MIN_PAIRS:
        lines += [
            f"Fewer than {stats.MIN_PAIRS} pairs decide nothing (here {pairs}; "
            "`fpfm compare` runs 20 by default).",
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
    """A difference row as "label: mean [low, high] unit, Wilcoxon p, margin ±m unit"."""
    m = ALL[measure]
    unit = f" {m.unit}" if m.unit else ""
    return (
        f"{m.label}: {interval_text(measure, row, sign=True)}{unit}, Wilcoxon "
        f"{p_text(row['p_value'])}, margin ±{m.margin:g}{unit}"
    )


def console_verdicts(frame: pd.DataFrame, experiment: str) -> list[str]:
    """``fpfm compare``'s verdict lines: per baseline the claim and its verdict, then each
    deciding measure's difference (mean [interval]), Wilcoxon's p, margin and outcome."""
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
            f"verdict: {deciding['verdict'].iloc[0]} ({pairs} runs paired by seed{few}); "
            f"deciding measures, {subject} − {versus} (mean [{stats.PERCENT} interval]):",
        ]
        lines += [f"  {measured_difference(k, r)}: {r['outcome']}" for k, r in deciding.iterrows()]
    return lines


def _controllers_note(summary: dict[str, Any], labels: dict[str, str]) -> str:
    """Each controller's label, name and settings (its registry entry's ``about``)."""
    parts = []
    for c, label in labels.items():
        text = about(tables.controller_runs(summary, c))
        parts.append(f"{label} (`{c}`" + (f": {text})" if text else ")"))
    return f"Controllers: {'; '.join(parts)}."


def _markdown_text(summary: dict[str, Any], frame: pd.DataFrame) -> str:
    name = summary["experiment"]
    controllers = _controllers(frame)
    labels = {c: tables.label(summary, c) for c in controllers}
    runs = tables.controller_runs(summary, controllers[0])
    metric = summary["settings"].get("metrics", {})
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
        *verdict_lines(frame, name),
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
    from the folder unless the caller has them already."""
    folder = Path(exp_dir)
    summary = load_summary(folder / "summary.json") if summary is None else summary
    frame = compare_frame(summary)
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
        atomic_write_text(folder / "compare.md", _markdown_text(summary, frame)),
    ]


# --- all experiments ------------------------------------------------------------------------

_OVERVIEW_MEASURES = (
    "success",
    "collision",
    "stall",
    "stuck_time",
    "longest_stuck",
    "omega_reversals_per_s",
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
    differences."""
    found, stale = {}, []
    for path in sorted(Path(root).glob("*/compare.csv")):
        frame = pd.read_csv(path)
        if "measure" in frame.columns:
            found[path.parent.name] = frame
        else:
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
        f"- **{name}**: compare.csv predates the intervals; rerun `fpfm compare {name}`."
        for name in stale
    ]
    return "\n".join(lines) + "\n"


def write_overview(root: Path) -> Path:
    """Write ``root/compare_overview.md`` from every ``root/*/compare.csv``."""
    return atomic_write_text(Path(root) / OVERVIEW, overview_text(root))
