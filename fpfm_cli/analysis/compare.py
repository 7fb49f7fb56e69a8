"""Controllers on the same seeds: measures with 95 % intervals, the paired differences and the
verdict on the paper's claim.

The claim is about the first controller of a summary (the first of ``fpfm compare
--controllers``, the FIS by default); every other controller is a baseline it is paired with.

Definitions (``compare.csv``, ``compare_claims.csv``, ``compare.md``):

- A run's value of a statistic is that of its worst robot (:func:`.metrics.worst_robot`): the
  max of ``stuck_time``, ``longest_stuck``, ``omega_reversals_per_s``,
  ``dheading_near_obstacles``, ``avg_E_t`` and ``avg_E_f``; the min of ``min_clearance`` and
  ``min_robot_distance``. Robots for which a statistic is undefined (never near an obstacle, no
  other robot) are skipped. (Sweeps and report.md's store table combine a run's robots by
  each statistic's record in :mod:`.statistics` instead: the typical robot, not the worst.)
- Per run also: ``success`` = the fraction of its robots that arrived in time, through every
  gate, without a contact; ``collision`` = 1 if a robot was in contact; ``stall`` = 1 if the
  longest stuck episode exceeds :data:`STALL` seconds.
- ``compare.csv`` (tidy): one row per experiment × controller × measure with the mean over runs,
  its 95 % interval (bootstrap; Wilson for the run counts ``collision`` and ``stall``) and the
  worst run; rows of controller ``A-B`` (:func:`difference_name`: ``fis-fixed`` by default)
  hold the mean of the per-seed differences A − B with their bootstrap interval, the Wilcoxon
  p-value, A's outcome and the claim's verdict (:mod:`fpfm_cli.analysis.stats`).
  ``compare_claims.csv``: one row per claim and baseline.
- For the console's table, :func:`controller_row` aggregates runs as mean / worst run, and a
  controller *holds* (passes the scenario) when every robot-run succeeded and no run stalled.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import pandas as pd

from fpfm_cli.analysis import stats, tables
from fpfm_cli.results.metrics import worst_robot
from fpfm_cli.results.statistics import STALL

JITTER_NOTE = (
    "A robot blocked at an entrance jitters in place; the net-displacement test "
    "counts that as stuck, but a robot that creeps forward between pushes can still "
    "split a block into shorter episodes: high stuck time with a failed arrival is a "
    "block, not a pass."
)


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
GENERIC = Claim(
    "reach the end of the path without stalling, oscillating or colliding",
    (*_PROGRESS, "omega_reversals_per_s", "collision"),
)


def claim_of(experiment: str) -> Claim:
    """The paper's claim tested by an experiment (a generic one for unknown experiments)."""
    return CLAIMS.get(experiment, GENERIC)


# --- per-run values -----------------------------------------------------------------------


def worst_run_value(run: dict[str, Any], statistic: str) -> float | None:
    """The run's worst robot for ``statistic`` (:func:`.metrics.worst_robot`; None if no robot
    defines it)."""
    return worst_robot(run["robots"], statistic, MEASURES[statistic].higher_is_better)


_RATE_OF: dict[str, Callable[[dict[str, Any]], float]] = {
    "success": lambda run: sum(s["success"] for s in run["robots"]) / len(run["robots"]),
    "collision": lambda run: float(any(s["collided"] for s in run["robots"])),
    "stall": lambda run: float((worst_run_value(run, "longest_stuck") or 0.0) > STALL),
}


def per_run(run: dict[str, Any], measure: str) -> float | None:
    """The run's value of a measure of :data:`ALL` (None if undefined)."""
    return _RATE_OF[measure](run) if measure in RATES else worst_run_value(run, measure)


def run_values(runs: list[dict[str, Any]], measure: str) -> dict[int, float]:
    """Run number → value, for the runs that define the measure."""
    return {run["run"]: v for run in runs if (v := per_run(run, measure)) is not None}


def controller_row(runs: list[dict[str, Any]]) -> dict[str, Any]:
    """Counts, success rate, holds, and mean/worst over runs of every measure, of some runs."""
    robots = [s for run in runs for s in run["robots"]]
    successes = sum(s["success"] for s in robots)
    row: dict[str, Any] = {
        "runs": len(runs),
        "robot_runs": len(robots),
        "successes": successes,
        "success_rate": successes / len(robots),
        "collision_runs": int(sum(_RATE_OF["collision"](run) for run in runs)),
        "stall_runs": int(sum(_RATE_OF["stall"](run) for run in runs)),
    }
    row["holds"] = successes == len(robots) and row["stall_runs"] == 0
    for statistic, measure in MEASURES.items():
        values = list(run_values(runs, statistic).values())
        worst = min if measure.higher_is_better else max
        row[f"{statistic}_mean"] = sum(values) / len(values) if values else math.nan
        row[f"{statistic}_worst"] = worst(values) if values else math.nan
    return row


def about(runs: list[dict[str, Any]]) -> str:
    """What the controller's registry entry says of its settings (e.g. its fixed gains), as
    stored with its runs ("" if nothing)."""
    return str(runs[0].get("about") or "")


def difference_name(subject: str, baseline: str) -> str:
    """compare.csv's controller of the paired differences subject − baseline: ``fis-fixed``."""
    return f"{subject}-{baseline}"


def is_difference(frame: pd.DataFrame) -> pd.Series:
    """Which rows of a compare.csv frame are paired differences (they carry a margin)."""
    return frame["margin"].notna()


def compare_table(summary: dict[str, Any]) -> pd.DataFrame:
    """One row per controller of the summary: :func:`controller_row` (the console's table)."""
    rows = []
    for c in tables.controllers(summary):
        runs = tables.controller_runs(summary, c)
        rows.append(
            {"controller": c, "label": tables.label(summary, c), "gains": about(runs)}
            | controller_row(runs)
        )
    return pd.DataFrame(rows)


# --- measures with intervals, paired differences, the verdict ------------------------------

COLUMNS = (
    "experiment",
    "controller",
    "label",
    "gains",
    "measure",
    "unit",
    "n",
    "mean",
    "ci_low",
    "ci_high",
    "worst",
    "margin",
    "p_value",
    "outcome",
    "decides",
    "verdict",
)


def _row(
    experiment: str, controller: str, measure: str, ci: stats.Interval, **extra: Any
) -> dict[str, Any]:
    return (
        dict.fromkeys(COLUMNS)
        | {
            "experiment": experiment,
            "controller": controller,
            "measure": measure,
            "unit": ALL[measure].unit,
            "n": ci.n,
            "mean": ci.mean,
            "ci_low": ci.low,
            "ci_high": ci.high,
        }
        | extra
    )


def _differences(
    experiment: str,
    values: dict[str, dict[int, float]],
    other: dict[str, dict[int, float]],
    name: str,
) -> list[dict]:
    """The difference rows ``name`` (subject − baseline) per measure, paired by run number,
    with the verdict."""
    claim, rows, deciding = claim_of(experiment), [], []
    for key, m in ALL.items():
        a, b = values[key], other[key]
        pairs = sorted(a.keys() & b.keys())
        test = stats.paired([a[k] for k in pairs], [b[k] for k in pairs])
        outcome = stats.outcome(test.difference, m.margin, m.higher_is_better, test.p_value)
        if key in claim.measures:
            deciding.append(
                (outcome, stats.non_inferior(test.difference, m.margin, m.higher_is_better))
            )
        rows.append(
            _row(
                experiment,
                name,
                key,
                test.difference,
                margin=m.margin,
                p_value=test.p_value,
                outcome=outcome,
                decides=key in claim.measures,
            )
        )
    verdict = stats.verdict(*zip(*deciding, strict=True))
    return [row | {"verdict": verdict} for row in rows]


def compare_frame(summary: dict[str, Any]) -> pd.DataFrame:
    """``compare.csv``: per controller × measure the mean, its 95 % interval and the worst run;
    then the paired-difference rows first controller − each other one, and the verdicts."""
    experiment, present = summary["experiment"], tables.controllers(summary)
    values = {
        c: {key: run_values(tables.controller_runs(summary, c), key) for key in ALL}
        for c in present
    }
    rows = []
    for c in present:
        for key, m in ALL.items():
            found = list(values[c][key].values())
            worst = (min if m.higher_is_better else max)(found) if found else math.nan
            rows.append(
                _row(
                    experiment,
                    c,
                    key,
                    stats.run_interval(found, zero_one=key in COUNTS),
                    label=tables.label(summary, c),
                    gains=about(tables.controller_runs(summary, c)),
                    worst=worst,
                )
            )
    subject = present[0]
    for baseline in present[1:]:
        name = difference_name(subject, baseline)
        label = f"{tables.label(summary, subject)} − {tables.label(summary, baseline)}"
        rows += [
            row | {"label": label}
            for row in _differences(experiment, values[subject], values[baseline], name)
        ]
    return pd.DataFrame(rows, columns=list(COLUMNS))


def claims_frame(frame: pd.DataFrame) -> pd.DataFrame:
    """``compare_claims.csv``: one row per experiment and baseline with a verdict (claim, the
    difference, verdict, pairs, the deciding measures with their outcomes)."""
    rows = []
    for (experiment, versus), part in frame[is_difference(frame)].groupby(
        ["experiment", "controller"], sort=False
    ):
        deciding = part[part["decides"].astype(bool)]
        rows.append(
            {
                "experiment": experiment,
                "difference": versus,
                "claim": claim_of(str(experiment)).text,
                "verdict": deciding["verdict"].iloc[0],
                "pairs": int(deciding["n"].min()),
                "decided_by": "; ".join(
                    f"{m}={o}"
                    for m, o in zip(deciding["measure"], deciding["outcome"], strict=True)
                ),
            }
        )
    columns = ["experiment", "difference", "claim", "verdict", "pairs", "decided_by"]
    return pd.DataFrame(rows, columns=columns)
