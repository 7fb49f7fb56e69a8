"""The FIS against the fixed-gain baseline on the same seeds: measures with 95 % intervals, the
paired differences and the verdict on the paper's claim.

Definitions (``compare.csv``, ``compare_claims.csv``, ``compare.md``, and the sweep's cells):

- A run's value of a statistic is that of its worst robot: the max of ``stuck_time``,
  ``longest_stuck``, ``omega_reversals_per_s``, ``dheading_near_obstacles``, ``avg_E_t`` and
  ``avg_E_f``; the min of ``min_clearance`` and ``min_robot_distance``. Robots for which a
  statistic is undefined (never near an obstacle, no other robot) are skipped.
- Per run also: ``success`` = the fraction of its robots that arrived in time, through every
  gate, without a contact; ``collision`` = 1 if a robot was in contact; ``stall`` = 1 if the
  longest stuck episode exceeds :data:`STALL` seconds.
- ``compare.csv`` (tidy): one row per experiment × controller × measure with the mean over runs,
  its 95 % interval (bootstrap; Wilson for the run counts ``collision`` and ``stall``) and the
  worst run; rows of controller :data:`DIFFERENCE` hold the mean of the per-seed differences
  FIS − fixed with their bootstrap interval, the Wilcoxon p-value, the FIS's outcome and the
  claim's verdict (:mod:`fpfm_cli.analysis.stats`). ``compare_claims.csv``: one row per claim.
- For the sweep, :func:`controller_row` aggregates runs as mean / worst run, and a controller
  *holds* (passes the scenario) when every robot-run succeeded and no run stalled.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd
from matplotlib.figure import Figure

from fpfm_cli.analysis import plots, stats, tables
from fpfm_cli.analysis.report import (
    headline,
    load_summary,
    load_trace,
    markdown_table,
    model_text,
)
from fpfm_cli.io import atomic_savefig, atomic_write, atomic_write_text

STALL = 5.0  # s: a stuck episode longer than this is a stall
NAMES = {"fis": "FIS", "fixed": "fixed gains"}
DIFFERENCE = "fis-fixed"  # compare.csv's controller of the paired differences
FIGURE = "compare_trajectories.png"
CLAIMS_FILE = "compare_claims.csv"
JITTER_NOTE = ("A robot blocked at an entrance jitters in place; the net-displacement test "
               "counts that as stuck, but a robot that creeps forward between pushes can still "
               "split a block into shorter episodes: high stuck time with a failed arrival is a "
               "block, not a pass.")
OVERVIEW = "compare_overview.md"


@dataclass(frozen=True)
class Measure:
    """How a per-run measure is labelled, rounded, judged and aggregated."""

    label: str
    unit: str
    decimals: int
    margin: float  # practical equivalence margin of the paired difference (docs/statistics.md)
    higher_is_better: bool = False  # True: the worst run is the minimum

    @property
    def heading(self) -> str:
        return f"{self.label} [{self.unit}]" if self.unit else self.label


MEASURES = {  # per-robot statistics; a run's value is its worst robot's
    "stuck_time": Measure("stuck time", "s", 1, 1.0),
    "longest_stuck": Measure("longest stuck episode", "s", 1, 1.0),
    "omega_reversals_per_s": Measure("ω reversals", "1/s", 3, 0.25),
    "dheading_near_obstacles": Measure("mean |Δθ| per step near obstacles", "rad", 4, 0.01),
    "avg_E_t": Measure("avg E_t", "m", 4, 0.01),
    "avg_E_f": Measure("avg E_f", "m", 4, 0.01),
    "min_clearance": Measure("min clearance", "m", 3, 0.01, higher_is_better=True),
    "min_robot_distance": Measure("min robot–robot distance", "m", 3, 0.01, True),
}
RATES = {  # per-run rates: a fraction of the run's robots, or 0/1 per run
    "success": Measure("arrived (fraction of a run's robots)", "", 2, 0.05, True),
    "collision": Measure("runs with a contact", "", 2, 0.05),
    "stall": Measure(f"runs with a stall (> {STALL:g} s)", "", 2, 0.05),
}
ALL = RATES | MEASURES
COUNTS = ("collision", "stall")  # 0/1 per run: shown as k/n runs with a Wilson interval


@dataclass(frozen=True)
class Claim:
    """A claim of the paper and the measures (keys of :data:`ALL`) that decide it."""

    text: str
    measures: tuple[str, ...]


_PROGRESS = ("success", "stuck_time", "longest_stuck")
_MINIMA = Claim("escape local minima", _PROGRESS)
CLAIMS = {
    "narrow_passage": Claim("pass a narrow passage without oscillating",
                            (*_PROGRESS, "omega_reversals_per_s")),
    "close_obstacles": Claim("pass between two closely placed obstacles",
                             (*_PROGRESS, "collision")),
    "local_minimum_line": _MINIMA,
    "local_minimum_sine": _MINIMA,
}  # fmt: skip
GENERIC = Claim("reach the end of the path without stalling, oscillating or colliding",
                (*_PROGRESS, "omega_reversals_per_s", "collision"))


def claim_of(experiment: str) -> Claim:
    """The paper's claim tested by an experiment (a generic one for unknown experiments)."""
    return CLAIMS.get(experiment, GENERIC)


# --- per-run values -----------------------------------------------------------------------


def run_value(run: dict[str, Any], statistic: str) -> float | None:
    """The run's worst robot for ``statistic`` (None if no robot defines it)."""
    values = [s[statistic] for s in run["robots"] if s[statistic] is not None]
    if not values:
        return None
    return min(values) if MEASURES[statistic].higher_is_better else max(values)


_RATE_OF: dict[str, Callable[[dict[str, Any]], float]] = {
    "success": lambda run: sum(s["success"] for s in run["robots"]) / len(run["robots"]),
    "collision": lambda run: float(any(s["collided"] for s in run["robots"])),
    "stall": lambda run: float(run_value(run, "longest_stuck") > STALL),
}


def per_run(run: dict[str, Any], measure: str) -> float | None:
    """The run's value of a measure of :data:`ALL` (None if undefined)."""
    return _RATE_OF[measure](run) if measure in RATES else run_value(run, measure)


def run_values(runs: list[dict[str, Any]], measure: str) -> dict[int, float]:
    """Run number → value, for the runs that define the measure."""
    return {run["run"]: v for run in runs if (v := per_run(run, measure)) is not None}


def controller_row(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Counts, success rate, holds, and mean/worst over runs of every measure, of some runs."""
    robots = [s for run in runs for s in run["robots"]]
    successes = sum(s["success"] for s in robots)
    row: dict[str, Any] = {
        "runs": len(runs), "robot_runs": len(robots), "successes": successes,
        "success_rate": successes / len(robots),
        "collision_runs": int(sum(per_run(run, "collision") for run in runs)),
        "stall_runs": int(sum(per_run(run, "stall") for run in runs)),
    }  # fmt: skip
    row["holds"] = successes == len(robots) and row["stall_runs"] == 0
    for statistic, measure in MEASURES.items():
        values = list(run_values(runs, statistic).values())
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
    """One row per controller of the summary: :func:`controller_row` (the console's table)."""
    return pd.DataFrame([
        {"controller": c, "gains": gains_text(c, summary["fixed_gains"])}
        | controller_row(tables.controller_runs(summary, c))
        for c in tables.controllers(summary)
    ])  # fmt: skip


# --- measures with intervals, paired differences, the verdict ------------------------------

COLUMNS = ("experiment", "controller", "gains", "measure", "unit", "n", "mean", "ci_low",
           "ci_high", "worst", "margin", "p_value", "outcome", "decides", "verdict")


def _interval(measure: str, values: list[float]) -> stats.Interval:
    if measure in COUNTS:
        return stats.proportion_interval(round(sum(values)), len(values))
    return stats.mean_interval(values)


def _row(experiment: str, controller: str, measure: str, ci: stats.Interval,
         **extra: Any) -> dict[str, Any]:  # fmt: skip
    return dict.fromkeys(COLUMNS) | {
        "experiment": experiment, "controller": controller, "measure": measure,
        "unit": ALL[measure].unit, "n": ci.n, "mean": ci.mean, "ci_low": ci.low,
        "ci_high": ci.high} | extra  # fmt: skip


def _differences(experiment: str, values: dict[str, dict[str, dict[int, float]]]) -> list[dict]:
    """The difference rows FIS − fixed per measure, paired by run number, with the verdict."""
    claim, rows, deciding = claim_of(experiment), [], []
    for key, m in ALL.items():
        fis, fixed = values["fis"][key], values["fixed"][key]
        pairs = sorted(fis.keys() & fixed.keys())
        test = stats.paired([fis[k] for k in pairs], [fixed[k] for k in pairs])
        outcome = stats.outcome(test.difference, m.margin, m.higher_is_better, test.p_value)
        if key in claim.measures:
            deciding.append((outcome, stats.non_inferior(test.difference, m.margin,
                                                         m.higher_is_better)))  # fmt: skip
        rows.append(_row(experiment, DIFFERENCE, key, test.difference, margin=m.margin,
                         p_value=test.p_value, outcome=outcome,
                         decides=key in claim.measures))  # fmt: skip
    verdict = stats.verdict(*zip(*deciding, strict=True))
    return [row | {"verdict": verdict} for row in rows]


def compare_frame(summary: dict[str, Any]) -> pd.DataFrame:
    """``compare.csv``: per controller × measure the mean, its 95 % interval and the worst run;
    with runs of both ``fis`` and ``fixed`` also the paired-difference rows and the verdict."""
    experiment, present = summary["experiment"], tables.controllers(summary)
    values = {c: {key: run_values(tables.controller_runs(summary, c), key) for key in ALL}
              for c in present}  # fmt: skip
    rows = []
    for c in present:
        for key, m in ALL.items():
            found = list(values[c][key].values())
            worst = (min if m.higher_is_better else max)(found) if found else math.nan
            rows.append(_row(experiment, c, key, _interval(key, found),
                             gains=gains_text(c, summary["fixed_gains"]), worst=worst))
    if set(NAMES) <= set(present):
        rows += _differences(experiment, values)
    return pd.DataFrame(rows, columns=list(COLUMNS))


def claims_frame(frame: pd.DataFrame) -> pd.DataFrame:
    """``compare_claims.csv``: one row per experiment with a verdict (claim, verdict, pairs,
    the deciding measures with their outcomes)."""
    rows = []
    for experiment, part in frame[frame["controller"] == DIFFERENCE].groupby("experiment",
                                                                             sort=False):
        deciding = part[part["decides"].astype(bool)]
        rows.append({
            "experiment": experiment, "claim": claim_of(str(experiment)).text,
            "verdict": deciding["verdict"].iloc[0], "pairs": int(deciding["n"].min()),
            "decided_by": "; ".join(f"{m}={o}" for m, o in
                                    zip(deciding["measure"], deciding["outcome"], strict=True)),
        })  # fmt: skip
    return pd.DataFrame(rows, columns=["experiment", "claim", "verdict", "pairs", "decided_by"])


# --- compare.md -------------------------------------------------------------------------------

RULE = (f"How a verdict is reached: per measure, the per-seed differences FIS − fixed give a mean "
        f"with a {stats.PERCENT} BCa bootstrap interval ({stats.RESAMPLES:,} resamples, "
        f"generator seed {stats.SEED}). The FIS is *the same* when that interval lies inside "
        "± the measure's margin, else *better* or *worse* when it lies wholly on the FIS's "
        "favourable or unfavourable side of 0 and Wilcoxon's signed-rank test of the same "
        "differences agrees (p < 0.05), else *inconclusive*. The claim is **not "
        "supported** when the FIS is worse on a deciding measure or the same on all of them, "
        "**supported** when it is better on one and no interval reaches a disadvantage beyond "
        "the margin, and **inconclusive** otherwise, or with fewer than "
        f"{stats.MIN_PAIRS} paired runs. Counts of runs "
        "(collisions, stalls) carry a Wilson interval and decide only as paired 0/1 "
        "differences. See docs/statistics.md.")


def interval_text(measure: str, row: pd.Series, sign: bool = False) -> str:
    """"mean [low, high]" of a ``compare.csv`` row in the measure's decimals."""
    ci = stats.Interval(int(row["n"]), float(row["mean"]), float(row["ci_low"]),
                        float(row["ci_high"]))  # fmt: skip
    return ci.text(ALL[measure].decimals, sign)


def count_text(row: pd.Series) -> str:
    """"k/n" runs of a count measure's row."""
    return "—" if row["n"] == 0 else f"{round(row['mean'] * row['n'])}/{row['n']}"


def p_text(p: float) -> str:
    """Wilcoxon's p-value as "p = 0.012", "p < 0.001", or "p —" when every difference is 0."""
    if pd.isna(p):
        return "p —"
    return "p < 0.001" if p < 0.001 else f"p = {p:.3f}"


def _controllers(frame: pd.DataFrame) -> list[str]:
    return [c for c in dict.fromkeys(frame["controller"]) if c != DIFFERENCE]


def _by_measure(frame: pd.DataFrame, controller: str) -> pd.DataFrame:
    return frame[frame["controller"] == controller].set_index("measure")


def measures_table(frame: pd.DataFrame) -> pd.DataFrame:
    """compare.md's table: a row per measure, mean [95 % CI] per controller, then FIS − fixed,
    Wilcoxon's p, the margin and the FIS's outcome (when both controllers ran)."""
    out = pd.DataFrame(index=[m.heading for m in ALL.values()])
    for c in _controllers(frame):
        rows = _by_measure(frame, c)
        out[NAMES.get(c, c)] = [
            (f"{count_text(rows.loc[k])} · " if k in COUNTS else "") + interval_text(k, rows.loc[k])
            for k in ALL]  # fmt: skip
    diff = _by_measure(frame, DIFFERENCE)
    if not diff.empty:
        out["FIS − fixed"] = [interval_text(k, diff.loc[k], sign=True) for k in ALL]
        out["Wilcoxon"] = [p_text(diff.loc[k, "p_value"]) for k in ALL]
        out["margin"] = [f"±{m.margin:g}" for m in ALL.values()]
        out["FIS is"] = [diff.loc[k, "outcome"] + (" (decides)" if diff.loc[k, "decides"] else "")
                         for k in ALL]  # fmt: skip
    return out


def _stall_counts(frame: pd.DataFrame) -> str:
    return ", ".join(f"{NAMES.get(c, c)} {count_text(_by_measure(frame, c).loc['stall'])} runs"
                     for c in _controllers(frame))  # fmt: skip


def verdict_lines(frame: pd.DataFrame, experiment: str) -> list[str]:
    """compare.md's verdict: the claim, the verdict, the deciding differences, the rule."""
    diff = _by_measure(frame, DIFFERENCE)
    if diff.empty:
        return ["A verdict needs runs of both `fis` and `fixed`; this summary has "
                + ", ".join(f"`{c}`" for c in _controllers(frame)) + ".", ""]
    deciding = diff[diff["decides"].astype(bool)]
    pairs = int(deciding["n"].min())
    lines = [f"**Claim: the FIS lets the robots {claim_of(experiment).text}.** Verdict: "
             f"**{deciding['verdict'].iloc[0]}** (runs paired by seed: {pairs}).", ""]
    if pairs < stats.MIN_PAIRS:
        lines += [f"Fewer than {stats.MIN_PAIRS} pairs decide nothing (here {pairs}; "
                  "`fpfm compare` runs 20 by default).", ""]
    lines += [f"Deciding measures, FIS − fixed gains (mean over the pairs [{stats.PERCENT} "
              "interval]):", ""]
    for key, r in deciding.iterrows():
        m = ALL[key]
        unit = f" {m.unit}" if m.unit else ""
        lines.append(f"- {m.label}: {interval_text(key, r, sign=True)}{unit}, Wilcoxon "
                     f"{p_text(r['p_value'])}, margin ±{m.margin:g}{unit}: **{r['outcome']}**.")
    return [*lines, "", f"Stalls (stuck episodes over {STALL:g} s), a count shown beside the "
            f"stuck times and deciding nothing on its own: {_stall_counts(frame)}.", "", RULE, ""]


def _gains_note(summary: dict[str, Any]) -> str:
    g = summary["fixed_gains"]
    source = summary["settings"]["controller"]["gains"]
    why = ("the FIS's own output in formation in free space (on target, no obstacle seen, both "
           "neighbours at r_form): the gains the FIS applies most of a run") \
        if source == "fis_free_space" \
        else "set explicitly (`controller.gains` in the YAML, or `fpfm compare --fixed-gains`)"
    return f"The baseline's fixed gains are {gains_text('fixed', g)}, {why}."


def _markdown_text(summary: dict[str, Any], frame: pd.DataFrame) -> str:
    name = summary["experiment"]
    controllers = _controllers(frame)
    runs = tables.controller_runs(summary, controllers[0])
    metric = summary["settings"].get("metrics", {})
    lines = [f"# {name}: FIS against fixed gains", "", summary.get("description", ""), "",
             f"Source `{summary.get('source', '?')}`, fpfm {summary.get('fpfm_version', '?')}. "
             f"Every controller ran runs {runs[0]['run']}–{runs[-1]['run']} of base seed "
             f"{runs[0]['seed']}: run k draws the same start jitter, LiDAR and comms noise "
             "streams for each, so runs pair by seed.", "", _gains_note(summary), "",
             f"Perception and contact: {model_text(summary)}.", "", "## Measures", "",
             f"Mean over runs [{stats.PERCENT} interval] of each run's worst robot (max "
             "of stuck, oscillation and error, min of clearance and distance); intervals are "
             "BCa bootstrap over runs, Wilson for the counts of runs (k/n · fraction). FIS − "
             "fixed: the mean of the per-seed differences with its bootstrap interval; "
             "\"FIS is\" applies the margin (see the verdict's rule).", "",
             markdown_table(measures_table(frame)), "## Verdict", "",
             *verdict_lines(frame, name), "## Definitions", "",
             f"Stuck: E_t > {metric.get('stuck_e_t', '?')} m while |v| < "
             f"{metric.get('stuck_speed', '?')} m/s or the net displacement over the last "
             f"{metric.get('stuck_window', '?')} s is below that speed; a stall is a stuck "
             f"episode over {STALL:g} s; success: within {metric.get('success_tolerance', '?')} m "
             f"of the final target at most {metric.get('success_grace', '?')} s after the "
             "reference stopped, no contact (a body within 1 mm of an obstacle or another "
             "robot), through every `metrics.gates` segment; ω reversals outside a "
             f"{metric.get('omega_deadband', '?')} rad/s dead band. {JITTER_NOTE}", "",
             "Headlines: " + "; ".join(headline(summary, c) for c in controllers) + ".", "",
             "## Figures", "", f"![Trajectories of run {runs[0]['run']} per controller]"
             f"({FIGURE})", "", f"*Run {runs[0]['run']} of each controller in full, the other "
             "runs thinly; same axes.*", ""]  # fmt: skip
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
    """Write compare.csv, compare_claims.csv, compare.md and the trajectory figure of
    ``exp_dir``; return them."""
    folder = Path(exp_dir)
    summary = load_summary(folder / "summary.json")
    frame = compare_frame(summary)
    traces = {c: {run["run"]: load_trace(folder / run["trace"])
                  for run in tables.controller_runs(summary, c)}
              for c in tables.controllers(summary)}  # fmt: skip
    return [
        atomic_write(folder / "compare.csv", lambda fh: frame.to_csv(fh, index=False)),
        atomic_write(folder / CLAIMS_FILE,
                     lambda fh: claims_frame(frame).to_csv(fh, index=False)),
        atomic_savefig(plot_comparison(traces, summary), folder / FIGURE, dpi=130),
        atomic_write_text(folder / "compare.md", _markdown_text(summary, frame)),
    ]


# --- all experiments ------------------------------------------------------------------------

_OVERVIEW_MEASURES = ("success", "collision", "stall", "stuck_time", "longest_stuck",
                      "omega_reversals_per_s", "min_clearance", "avg_E_t")


def _overview_cell(key: str, row: pd.Series) -> str:
    return count_text(row) if key in COUNTS else interval_text(key, row)


def _overview_verdict(name: str, frame: pd.DataFrame) -> str | None:
    diff = _by_measure(frame, DIFFERENCE)
    if diff.empty:
        return None
    deciding = diff[diff["decides"].astype(bool)]
    parts = [f"{ALL[k].label} {interval_text(k, r, sign=True)} {ALL[k].unit} {r['outcome']}"
             .replace("  ", " ") for k, r in deciding.iterrows()]  # fmt: skip
    return (f"- **{name}** — the FIS lets the robots {claim_of(name).text}: "
            f"**{deciding['verdict'].iloc[0]}** ({int(deciding['n'].min())} pairs; FIS − fixed: "
            + "; ".join(parts) + ").")


def overview_text(root: Path) -> str:
    """Markdown: one row per experiment × controller of every ``root/*/compare.csv`` (mean
    [95 % CI], counts k/n runs), then each experiment's verdict with its deciding differences."""
    found, stale = {}, []
    for path in sorted(Path(root).glob("*/compare.csv")):
        frame = pd.read_csv(path)
        if "measure" in frame.columns:
            found[path.parent.name] = frame
        else:
            stale.append(path.parent.name)
    if not found and not stale:
        return "No comparisons yet (run `fpfm compare FILE`).\n"
    rows = {}
    for name, frame in found.items():
        for c in _controllers(frame):
            by = _by_measure(frame, c)
            rows[f"{name} — {NAMES.get(c, c)}"] = {
                ALL[k].heading: _overview_cell(k, by.loc[k]) for k in _OVERVIEW_MEASURES}
    lines = ["# FIS against fixed gains, every experiment", ""]
    if rows:
        lines += [markdown_table(pd.DataFrame.from_dict(rows, orient="index")),
                  f"Cells: mean over runs [{stats.PERCENT} interval] of each run's worst "
                  "robot; collisions and stalls as k/n runs. Fixed gains: "
                  + "; ".join(f"{name} {_by_measure(t, 'fixed')['gains'].iloc[0]}"
                              for name, t in found.items() if (t["controller"] == "fixed").any())
                  + ".", ""]  # fmt: skip
    lines += [v for name, frame in found.items() if (v := _overview_verdict(name, frame))]
    lines += [f"- **{name}**: compare.csv predates the intervals; rerun `fpfm compare {name}`."
              for name in stale]
    return "\n".join(lines) + "\n"


def write_overview(root: Path) -> Path:
    """Write ``root/compare_overview.md`` from every ``root/*/compare.csv``."""
    return atomic_write_text(Path(root) / OVERVIEW, overview_text(root))
