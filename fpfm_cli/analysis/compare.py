"""The FIS against the fixed-gain baseline on the same seeds: one row per controller, verdicts.

Definitions (``compare.csv``, ``compare.md``, and the sweep's cells):

- A run's value of a statistic is that of its worst robot: the max of ``stuck_time``,
  ``longest_stuck``, ``omega_reversals_per_s``, ``dheading_near_obstacles``, ``avg_E_t`` and
  ``avg_E_f``; the min of ``min_clearance`` and ``min_robot_distance``. Robots for which a
  statistic is undefined (never near an obstacle, no other robot) are skipped.
- ``<statistic>_mean`` is the mean over runs of the run values, ``<statistic>_worst`` the worst
  run value (max, or min for clearance and distance); NaN when no run defines it.
- ``success_rate`` = successful robot-runs / robot-runs (arrived in time, never collided);
  ``collision_runs`` = runs in which a robot was in contact; ``stall_runs`` = runs whose
  longest stuck episode exceeds :data:`STALL` seconds. A controller *holds* (passes the
  scenario) when every robot-run succeeded and no run stalled.
- Verdicts compare the means of the two controllers: "the same" when they differ by at most the
  measure's absolute tolerance or :data:`RELATIVE` of the larger; counts (successes, collision
  runs) must be equal to be the same.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
from matplotlib.figure import Figure

from fpfm_cli.analysis import plots, tables
from fpfm_cli.analysis.report import (
    headline,
    load_summary,
    load_trace,
    markdown_table,
    model_text,
)
from fpfm_cli.io import atomic_savefig, atomic_write, atomic_write_text

STALL = 5.0  # s: a stuck episode longer than this is a stall
RELATIVE = 0.10  # differences within 10 % of the larger mean count as "the same"
NAMES = {"fis": "FIS", "fixed": "fixed gains"}
FIGURE = "compare_trajectories.png"
JITTER_NOTE = ("A robot blocked at an entrance jitters in place; the net-displacement test "
               "counts that as stuck, but a robot that creeps forward between pushes can still "
               "split a block into shorter episodes: high stuck time with a failed arrival is a "
               "block, not a pass.")
OVERVIEW = "compare_overview.md"


@dataclass(frozen=True)
class Measure:
    """How a per-robot statistic is labelled, rounded, compared and aggregated."""

    label: str
    unit: str
    decimals: int
    tolerance: float  # absolute difference of means that still counts as "the same"
    higher_is_better: bool = False  # True: the worst run is the minimum


MEASURES = {
    "stuck_time": Measure("stuck time", "s", 1, 0.5),
    "longest_stuck": Measure("longest stuck episode", "s", 1, 0.5),
    "omega_reversals_per_s": Measure("ω reversals", "/s", 3, 0.05),
    "dheading_near_obstacles": Measure("mean |Δθ| per step near obstacles", "rad", 4, 0.001),
    "avg_E_t": Measure("avg E_t", "m", 4, 0.005),
    "avg_E_f": Measure("avg E_f", "m", 4, 0.005),
    "min_clearance": Measure("min clearance", "m", 3, 0.005, higher_is_better=True),
    "min_robot_distance": Measure("min robot–robot distance", "m", 3, 0.005, True),
}


@dataclass(frozen=True)
class Claim:
    """A claim of the paper and the measures that test it (MEASURES keys, success, collisions)."""

    text: str
    measures: tuple[str, ...]


_MINIMA = Claim("escape local minima", ("success", "stuck_time", "longest_stuck"))
CLAIMS = {
    "narrow_passage": Claim(
        "pass a narrow passage without oscillating",
        ("success", "stuck_time", "longest_stuck", "omega_reversals_per_s",
         "dheading_near_obstacles"),
    ),
    "close_obstacles": Claim(
        "pass between two closely placed obstacles",
        ("success", "stuck_time", "longest_stuck", "collisions", "min_clearance"),
    ),
    "local_minimum_line": _MINIMA,
    "local_minimum_sine": _MINIMA,
}
GENERIC = Claim(
    "reach the end of the path without stalling, oscillating or colliding",
    ("success", "stuck_time", "longest_stuck", "omega_reversals_per_s", "collisions"),
)


def claim_of(experiment: str) -> Claim:
    """The paper's claim tested by an experiment (a generic one for unknown experiments)."""
    return CLAIMS.get(experiment, GENERIC)


# --- the table ----------------------------------------------------------------------------


def run_value(run: dict[str, Any], statistic: str) -> float | None:
    """The run's worst robot for ``statistic`` (None if no robot defines it)."""
    values = [s[statistic] for s in run["robots"] if s[statistic] is not None]
    if not values:
        return None
    return min(values) if MEASURES[statistic].higher_is_better else max(values)


def controller_row(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Counts, success rate, holds, and mean/worst over runs of every measure, of some runs."""
    robots = [s for run in runs for s in run["robots"]]
    successes = sum(s["success"] for s in robots)
    row: dict[str, Any] = {
        "runs": len(runs), "robot_runs": len(robots), "successes": successes,
        "success_rate": successes / len(robots),
        "collision_runs": sum(any(s["collided"] for s in run["robots"]) for run in runs),
        "stall_runs": sum(run_value(run, "longest_stuck") > STALL for run in runs),
    }  # fmt: skip
    row["holds"] = successes == len(robots) and row["stall_runs"] == 0
    for statistic, measure in MEASURES.items():
        values = [v for run in runs if (v := run_value(run, statistic)) is not None]
        worst = min if measure.higher_is_better else max
        row[f"{statistic}_mean"] = sum(values) / len(values) if values else math.nan
        row[f"{statistic}_worst"] = worst(values) if values else math.nan
    return row


def gains_text(controller: str, fixed: dict[str, float]) -> str:
    """"FIS-tuned", or the fixed gains as ``k_tar=…, k_obs=…, k_form=…``."""
    if controller == "fis":
        return "FIS-tuned"
    return ", ".join(f"{name}={fixed[name]:.4g}" for name in ("k_tar", "k_obs", "k_form"))


def compare_table(summary: dict[str, Any]) -> pd.DataFrame:
    """One row per controller of the summary (see the module docstring for the columns)."""
    return pd.DataFrame([
        {"controller": c, "gains": gains_text(c, summary["fixed_gains"])}
        | controller_row(tables.controller_runs(summary, c))
        for c in tables.controllers(summary)
    ])  # fmt: skip


# --- verdicts -----------------------------------------------------------------------------


def _outcome(fis: float, fixed: float, higher_is_better: bool, tolerance: float = 0.0,
             relative: float = 0.0) -> str:  # fmt: skip
    """better / same / worse (for the FIS), or "not comparable" when either is undefined."""
    if math.isnan(fis) or math.isnan(fixed):
        return "not comparable"
    if abs(fis - fixed) <= max(tolerance, relative * max(abs(fis), abs(fixed))):
        return "same"
    return "better" if (fis > fixed) == higher_is_better else "worse"


_SAYS = {"better": "FIS better", "same": "the same", "worse": "FIS worse",
         "not comparable": "not comparable (undefined for one controller)"}


def _value(value: float, measure: Measure) -> str:
    return "—" if math.isnan(value) else f"{value:.{measure.decimals}f} {measure.unit}"


def _aspect(key: str, rows: dict[str, pd.Series]) -> tuple[str, str]:
    """(outcome, sentence) of one measure, FIS first."""
    fis, fixed = rows["fis"], rows["fixed"]
    if key == "success":
        outcome = _outcome(fis["successes"], fixed["successes"], higher_is_better=True)
        text = ("arrival (in time, no contact, through the gates): " + ", ".join(
            f"{NAMES[c]} {r['successes']}/{r['robot_runs']} robot-runs" for c, r in rows.items()))
    elif key == "collisions":
        outcome = _outcome(fis["collision_runs"], fixed["collision_runs"], higher_is_better=False)
        text = "contacts: " + ", ".join(
            f"{NAMES[c]} in {r['collision_runs']}/{r['runs']} runs" for c, r in rows.items())
    else:
        m = MEASURES[key]
        outcome = _outcome(fis[f"{key}_mean"], fixed[f"{key}_mean"], m.higher_is_better,
                           m.tolerance, RELATIVE)  # fmt: skip
        parts = []
        for c, r in rows.items():
            extra = f", stalls > {STALL:g} s in {r['stall_runs']}/{r['runs']} runs" \
                if key == "longest_stuck" else ""
            parts.append(f"{NAMES[c]} {_value(r[f'{key}_mean'], m)} "
                         f"(worst run {_value(r[f'{key}_worst'], m)}{extra})")
        text = f"{m.label} (mean over runs): " + ", ".join(parts)
    return outcome, f"{text} — {_SAYS[outcome]}."


def _overall(outcomes: list[str], fis_passes: bool, baseline_passes: bool) -> str:
    """Does the baseline fail where the FIS passes, and how do the measures compare."""
    n = len(outcomes)
    better, same, worse = (outcomes.count(k) for k in ("better", "same", "worse"))
    counts = f"the FIS is better on {better}, the same on {same} and worse on {worse} of {n} " \
             "measures"
    if baseline_passes:
        return (f"not shown: the fixed-gain baseline passes every run too; {counts}" if fis_passes
                else f"not supported: the fixed-gain baseline passes every run, the FIS does not; "
                f"{counts}")
    tail = "" if fis_passes else "; and the FIS itself does not pass every run"
    if better and not worse:
        return f"supported against this baseline: {counts}{tail}"
    if worse and not better:
        return f"not supported: {counts}{tail}"
    return (f"mixed: {counts}" if worse else f"not shown: {counts}") + tail


@dataclass(frozen=True)
class Verdict:
    """The verdict on one claim: the claim, the overall judgement and one sentence per measure."""

    claim: str
    overall: str
    details: list[str]

    def markdown(self) -> list[str]:
        return [f"**Claim: the FIS lets the robots {self.claim}.** Verdict: {self.overall}.", "",
                *(f"- {line}" for line in self.details), ""]


def verdict(table: pd.DataFrame, experiment: str) -> Verdict | None:
    """The verdict on the experiment's claim from a compare table (None without fis and fixed)."""
    rows = {c: r for c, r in table.set_index("controller").iterrows() if c in NAMES}
    claim = claim_of(experiment)
    if set(rows) != set(NAMES):
        return None
    rows = {c: rows[c] for c in NAMES}
    judged = [_aspect(key, rows) for key in claim.measures]
    details = [text for _, text in judged]
    for c, r in rows.items():
        if not r["holds"]:
            details.append(f"{NAMES[c]} fails the scenario: {r['robot_runs'] - r['successes']} of "
                           f"{r['robot_runs']} robot-runs did not arrive in time without "
                           f"contact and through the gates, {r['stall_runs']} of "
                           f"{r['runs']} runs stalled.")
    baseline_passes = bool(rows["fixed"]["holds"])
    if baseline_passes:
        details.append("The fixed-gain baseline passes every run without a stall: here the claim "
                       "that the traditional PFM fails is not borne out.")
    comparable = [o for o, _ in judged if o != "not comparable"]
    return Verdict(claim.text, _overall(comparable, bool(rows["fis"]["holds"]), baseline_passes),
                   details)


# --- compare.md, compare.csv, the figure ----------------------------------------------------


def _pair(row: pd.Series, statistic: str) -> str:
    """"mean / worst" of a statistic."""
    d = MEASURES[statistic].decimals
    return " / ".join("—" if math.isnan(v) else f"{v:.{d}f}"
                      for v in (row[f"{statistic}_mean"], row[f"{statistic}_worst"]))


_SHOWN = {
    "stuck_time": "stuck time [s]", "longest_stuck": "longest stuck [s]",
    "omega_reversals_per_s": "ω reversals [1/s]",
    "dheading_near_obstacles": "|Δθ| near obst. [rad]",
    "avg_E_t": "avg E_t [m]", "avg_E_f": "avg E_f [m]", "min_clearance": "min clearance [m]",
    "min_robot_distance": "min robot dist. [m]",
}


def display_table(table: pd.DataFrame, statistics: tuple[str, ...] = tuple(_SHOWN)) -> pd.DataFrame:
    """The compare table as strings for markdown: counts as k/n, statistics as "mean / worst"."""
    rows = [r for _, r in table.iterrows()]
    out = pd.DataFrame(index=[NAMES.get(r["controller"], r["controller"]) for r in rows])
    out["gains"] = [r["gains"] for r in rows]
    out["success (robot-runs)"] = [f"{r['successes']}/{r['robot_runs']}" for r in rows]
    out["contact runs"] = [f"{r['collision_runs']}/{r['runs']}" for r in rows]
    out[f"stall runs (> {STALL:g} s)"] = [f"{r['stall_runs']}/{r['runs']}" for r in rows]
    for statistic in statistics:
        out[_SHOWN[statistic]] = [_pair(r, statistic) for r in rows]
    return out


def _gains_note(summary: dict[str, Any]) -> str:
    g = summary["fixed_gains"]
    source = summary["settings"]["controller"]["gains"]
    why = ("the FIS's own output in formation in free space (on target, no obstacle seen, both "
           "neighbours at r_form): the gains the FIS applies most of a run") \
        if source == "fis_free_space" \
        else "set explicitly (`controller.gains` in the YAML, or `fpfm compare --fixed-gains`)"
    return f"The baseline's fixed gains are {gains_text('fixed', g)}, {why}."


def _markdown_text(summary: dict[str, Any], table: pd.DataFrame) -> str:
    name = summary["experiment"]
    runs = tables.controller_runs(summary, table["controller"].iloc[0])
    seed = runs[0]["seed"]
    metric = summary["settings"].get("metrics", {})
    lines = [f"# {name}: FIS against fixed gains", "", summary.get("description", ""), "",
             f"Source `{summary.get('source', '?')}`, fpfm {summary.get('fpfm_version', '?')}. "
             f"Every controller ran runs {runs[0]['run']}–{runs[-1]['run']} of base seed {seed}: "
             "run k draws the same start jitter, LiDAR and comms noise streams for each.", "",
             _gains_note(summary), "", f"Perception and contact: {model_text(summary)}.", "",
             "## Table", "",
             "A run's value is that of its worst robot (max of stuck, oscillation and error, min "
             "of clearance and distance); cells are mean over runs / worst run. Stuck: E_t > "
             f"{metric.get('stuck_e_t', '?')} m while |v| < {metric.get('stuck_speed', '?')} m/s "
             f"or the net displacement over the last {metric.get('stuck_window', '?')} s is "
             "below that speed; "
             f"a stall is a stuck episode over {STALL:g} s; success: within "
             f"{metric.get('success_tolerance', '?')} m of the final target at most "
             f"{metric.get('success_grace', '?')} s after the reference stopped, no contact "
             "(a body within 1 mm of an obstacle or another robot), through every "
             "`metrics.gates` segment; "
             f"ω reversals outside a {metric.get('omega_deadband', '?')} rad/s dead band. "
             f"{JITTER_NOTE}", "",
             markdown_table(display_table(table)), "## Verdict", ""]
    found = verdict(table, name)
    if found is None:
        lines += ["A verdict needs runs of both `fis` and `fixed`; this summary has "
                  + ", ".join(f"`{c}`" for c in table["controller"]) + ".", ""]
    else:
        lines += found.markdown()
        lines += [f"\"The same\" means the means differ by at most {RELATIVE:.0%} or a small "
                  "absolute tolerance (0.5 s, 0.05 /s, 0.001 rad, 5 mm); counts must be equal.",
                  ""]
    lines += ["Headlines: " + "; ".join(headline(summary, c) for c in table["controller"]) + ".",
              "", "## Figures", "", f"![Trajectories of run {runs[0]['run']} per controller]"
              f"({FIGURE})", "", f"*Run {runs[0]['run']} of each controller in full, the other "
              "runs thinly; same axes.*", ""]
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
    axes = list(fig.subplots(n, 1) if stacked else fig.subplots(1, n)) if n > 1 \
        else [fig.subplots()]
    for k, (ax, (controller, runs)) in enumerate(zip(axes, traces.items(), strict=True)):
        first = min(runs)
        overlay = {f"run {r}": runs[r] for r in sorted(runs, key=lambda r: r != first)}
        title = f"{NAMES.get(controller, controller)}, run {first}" if controller == "fis" \
            else f"{NAMES.get(controller, controller)} " \
                 f"({gains_text(controller, summary['fixed_gains'])}), run {first}"
        plots.draw_trajectories(ax, overlay, summary["geometry"], title,
                                legend=k == (0 if stacked else n - 1))
    limits = [ax.dataLim for ax in axes]
    corners = [(b.x0, b.y0) for b in limits] + [(b.x1, b.y1) for b in limits]
    for ax in axes:  # the same data limits and box: the same axes limits after equal aspect
        ax.update_datalim(corners)
        ax.autoscale_view()
    return fig


def write_compare(exp_dir: Path) -> list[Path]:
    """Write compare.csv, compare.md and the trajectory figure of ``exp_dir``; return them."""
    folder = Path(exp_dir)
    summary = load_summary(folder / "summary.json")
    table = compare_table(summary)
    traces = {c: {run["run"]: load_trace(folder / run["trace"])
                  for run in tables.controller_runs(summary, c)}
              for c in tables.controllers(summary)}  # fmt: skip
    return [
        atomic_write(folder / "compare.csv", lambda fh: table.to_csv(fh, index=False)),
        atomic_savefig(plot_comparison(traces, summary), folder / FIGURE, dpi=130),
        atomic_write_text(folder / "compare.md", _markdown_text(summary, table)),
    ]


# --- all experiments ------------------------------------------------------------------------

_OVERVIEW_STATISTICS = ("stuck_time", "longest_stuck", "omega_reversals_per_s",
                        "dheading_near_obstacles", "min_clearance", "avg_E_t")


def overview_text(root: Path) -> str:
    """Markdown: one compact row per experiment × controller of every ``root/*/compare.csv``,
    then each experiment's verdict."""
    found = {p.parent.name: pd.read_csv(p) for p in sorted(Path(root).glob("*/compare.csv"))}
    if not found:
        return "No comparisons yet (run `fpfm compare FILE`).\n"
    parts = []
    for name, table in found.items():
        shown = display_table(table, _OVERVIEW_STATISTICS).drop(columns="gains")
        shown.index = [f"{name} — {c}" for c in shown.index]
        parts.append(shown)
    lines = [markdown_table(pd.concat(parts)),
             "Cells: mean over runs / worst run of each run's worst robot. Fixed gains: "
             + "; ".join(f"{name} {t.loc[t['controller'] == 'fixed', 'gains'].iloc[0]}"
                         for name, t in found.items() if (t["controller"] == "fixed").any())
             + ".", ""]
    for name, table in found.items():
        v = verdict(table, name)
        if v is not None:
            lines.append(f"- **{name}** — the FIS lets the robots {v.claim}: {v.overall}.")
    return "\n".join(lines) + "\n"


def write_overview(root: Path) -> Path:
    """Write ``root/compare_overview.md`` from every ``root/*/compare.csv``."""
    return atomic_write_text(Path(root) / OVERVIEW, overview_text(root))
