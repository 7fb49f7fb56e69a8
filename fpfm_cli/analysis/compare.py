"""Controllers on the same seeds: measures with 95 % intervals, the paired differences and the
verdict on the paper's claim.

The claim is about the first controller of a summary (the first of ``fpfm compare
--controllers``, the FIS by default); every other controller is a baseline it is paired with.

Definitions (``compare.csv``, ``compare_claims.csv``, ``compare.md``):

- A run's value of a statistic is that of its worst robot (:func:`.metrics.worst_robot`): the
  max of ``stuck_time``, ``longest_stuck``, ``omega_reversals_per_s``,
  ``dheading_near_obstacles``, ``reversals_near_per_m``, ``turning_near_per_m``, ``avg_E_t`` and
  ``avg_E_f``; the min of ``min_clearance`` and
  ``min_robot_distance``. Robots for which a statistic is undefined (never near an obstacle, no
  other robot) are skipped. (Sweeps and report.md's store table combine a run's robots by
  each statistic's record in :mod:`.statistics` instead: the typical robot, not the worst.)
- Per run also: ``success`` = the fraction of its robots that arrived in time, through every
  gate, without a contact; ``collision`` = 1 if a robot was in contact; ``stall`` = 1 if the
  longest stuck episode exceeds :data:`STALL` seconds.
- ``compare.csv`` (tidy): one row per experiment × controller × measure with the mean over runs,
  its 95 % interval (bootstrap; Wilson for the run counts ``collision`` and ``stall``) and the
  worst run; rows of controller ``A-B`` (:func:`difference_name`: ``fis-fixed`` by default)
  hold the mean of the per-seed differences A − B with their bootstrap interval, the paired
  t-test's p, Holm's p, the level held to, A's outcome and the claim's verdict (:func:`decide`).
  ``compare_claims.csv``: one row per claim and baseline.
- For the console's table, :func:`controller_row` aggregates runs as mean / worst run, and a
  controller *holds* (passes the scenario) when every robot-run succeeded and no run stalled.
"""

from __future__ import annotations

import functools
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, replace
from importlib import resources
from typing import Any

import numpy as np
import pandas as pd
import yaml

from fpfm_cli.analysis import design as sequential
from fpfm_cli.analysis import stats, tables
from fpfm_cli.analysis.design import Design
from fpfm_cli.results.metrics import worst_robot
from fpfm_cli.results.statistics import STALL
from fpfm_cli.runtime.errors import FpfmError, problem

JITTER_NOTE = (
    "A robot blocked at an entrance jitters in place; the net-displacement test "
    "counts that as stuck, but a robot that creeps forward between pushes can still "
    "split a block into shorter episodes: high stuck time with a failed arrival is a "
    "block, not a pass."
)


@dataclass(frozen=True)
class Measure:
    """How a per-run measure is labelled, rounded, judged and aggregated (its margin: the data
    file's, :func:`margin_of`)."""

    label: str
    unit: str
    decimals: int
    higher_is_better: bool = False  # True: the worst run is the minimum

    @property
    def heading(self) -> str:
        return f"{self.label} [{self.unit}]" if self.unit else self.label


MEASURES = {  # per-robot statistics; a run's value is its worst robot's
    "stuck_time": Measure("stuck time", "s", 1),
    "longest_stuck": Measure("longest stuck episode", "s", 1),
    "omega_reversals_per_s": Measure("ω reversals", "1/s", 3),
    "dheading_near_obstacles": Measure("mean |Δθ| per step near obstacles", "rad", 4),
    "reversals_near_per_m": Measure("ω reversals near obstacles per metre", "1/m", 1),
    "turning_near_per_m": Measure("heading change near obstacles per metre", "rad/m", 1),
    "avg_E_t": Measure("avg E_t", "m", 4),
    "avg_E_f": Measure("avg E_f", "m", 4),
    "min_clearance": Measure("min clearance", "m", 3, higher_is_better=True),
    "min_robot_distance": Measure("min robot–robot distance", "m", 3, True),
}
RATES = {  # per-run rates: a fraction of the run's robots, or 0/1 per run
    "success": Measure("arrived (fraction of a run's robots)", "", 2, True),
    "collision": Measure("runs with a contact", "", 2),
    "stall": Measure(f"runs with a stall (> {STALL:g} s)", "", 2),
}
ALL = RATES | MEASURES
COUNTS = ("collision", "stall")  # 0/1 per run: shown as k/n runs with a Wilson interval
CLAIMS_DATA = "claims.yaml"  # in fpfm_cli/data: the margins with their reasons, the claims


@dataclass(frozen=True)
class Claim:
    """A claim of the paper and the measures (keys of :data:`ALL`) that decide it."""

    text: str
    measures: tuple[str, ...]


@dataclass(frozen=True)
class Claims:
    """``fpfm_cli/data/claims.yaml``: each measure's practical equivalence margin δ and its
    reason, the claim of each paper experiment, and the generic claim of any other."""

    margins: dict[str, float]
    reasons: dict[str, str]
    claims: dict[str, Claim]
    generic: Claim


def _claim(data: Any, where: str) -> Claim:
    source = f"fpfm_cli/data/{CLAIMS_DATA}"
    if not isinstance(data, dict) or not isinstance(data.get("text"), str):
        raise FpfmError(problem(source, where, "a mapping with text and measures", data))
    measures = data.get("measures")
    if not (isinstance(measures, list) and measures and set(measures) <= set(ALL)):
        raise FpfmError(problem(source, f"{where}.measures", f"a list of {', '.join(ALL)}"))
    return Claim(data["text"], tuple(measures))


@functools.cache
def load_claims() -> Claims:
    """Read and check the claims data file once (:class:`FpfmError` naming the field)."""
    source = f"fpfm_cli/data/{CLAIMS_DATA}"
    data = yaml.safe_load(resources.files("fpfm_cli.data").joinpath(CLAIMS_DATA).read_text("utf-8"))
    margins = data.get("margins") if isinstance(data, dict) else None
    if not isinstance(margins, dict) or set(margins) != set(ALL):
        raise FpfmError(problem(source, "margins", f"one entry per measure: {', '.join(ALL)}"))
    for key, entry in margins.items():
        margin = entry.get("margin") if isinstance(entry, dict) else None
        if not (isinstance(margin, int | float) and math.isfinite(margin) and margin > 0):
            raise FpfmError(problem(source, f"margins.{key}.margin", "a number > 0", margin))
        if not (isinstance(entry.get("reason"), str) and entry["reason"].strip()):
            raise FpfmError(problem(source, f"margins.{key}.reason", "the margin's reason"))
    claims = data.get("claims")
    if not isinstance(claims, dict):
        raise FpfmError(problem(source, "claims", "a mapping experiment -> claim"))
    return Claims(
        {k: float(e["margin"]) for k, e in margins.items()},
        {k: e["reason"] for k, e in margins.items()},
        {name: _claim(c, f"claims.{name}") for name, c in claims.items()},
        _claim(data.get("generic"), "generic"),
    )


def margin_of(measure: str) -> float:
    """The practical equivalence margin δ of a measure of :data:`ALL` (the data file's)."""
    return load_claims().margins[measure]


def claim_of(experiment: str) -> Claim:
    """The paper's claim tested by an experiment (a generic one for unknown experiments)."""
    claims = load_claims()
    return claims.claims.get(experiment, claims.generic)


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


# --- the verdict from the design ----------------------------------------------------------


@dataclass(frozen=True)
class Tested:
    """One measure at a look: the paired differences first − second of the look's pairs (run
    order), the two-sided paired t-test's ``p_value`` (NaN with fewer than two pairs), Holm's
    adjusted ``p_holm`` over the claim's measures (:func:`.design.holm`; NaN for a measure
    that does not decide), the ``level`` ``p_value`` is held to (its Holm step's level at
    this look, :func:`.design.holm_levels`; the look's level for a measure that does not
    decide), the outcome and whether the mean is significantly non-inferior."""

    measure: str
    differences: tuple[float, ...]
    p_value: float
    p_holm: float
    level: float
    outcome: str
    non_inferior: bool
    decides: bool

    @property
    def pairs(self) -> int:
        return len(self.differences)


@dataclass(frozen=True)
class ClaimLook:
    """A claim at look ``k`` of its design (``pairs`` runs paired by number, 1..pairs):
    the look's boundary on |Z|, every measure's test and the claim's verdict."""

    k: int
    pairs: int
    boundary: float
    tests: dict[str, Tested]
    verdict: str


@dataclass(frozen=True)
class Decision:
    """A claim decided by a design: the looks taken (up to the first decision, or the last one
    the pairs allow) and the verdict of the last; ``complete`` is False when fewer pairs than
    the first look's were there (then the "look" is over those few, and inconclusive)."""

    claim: Claim
    design: Design
    looks: tuple[ClaimLook, ...]
    complete: bool

    @property
    def final(self) -> ClaimLook:
        return self.looks[-1]

    @property
    def verdict(self) -> str:
        return self.final.verdict


def _outcome(result: sequential.Look, rejected: bool) -> str:
    """better / same / worse / inconclusive of a look: the same when TOST shows the mean
    inside ±δ, else better or worse when the (Holm-)test rejects mean = 0."""
    if result.pairs < stats.MIN_PAIRS:
        return "inconclusive"
    if result.equivalent:
        return "same"
    if rejected:
        return "better" if result.mean > 0 else "worse"
    return "inconclusive"


def _claim_look(
    claim: Claim,
    subject: Mapping[str, Mapping[int, float]],
    baseline: Mapping[str, Mapping[int, float]],
    design: Design,
    k: int,
    last_run: int,
) -> ClaimLook:
    boundary = float(design.boundaries()[k - 1])
    found = {}
    for key in subject.keys() & baseline.keys():
        runs = sorted(r for r in subject[key].keys() & baseline[key].keys() if r <= last_run)
        d = np.array([subject[key][r] - baseline[key][r] for r in runs], dtype=float)
        hib = ALL[key].higher_is_better
        found[key] = (
            d,
            sequential.look(d.tolist(), margin_of(key), boundary, hib) if len(d) > 1 else None,
        )
    deciding = [key for key in claim.measures if key in found]
    p = {key: math.nan if r is None else r.p_value for key, (_, r) in found.items()}
    p_deciding = [p[key] for key in deciding]
    levels = dict(zip(deciding, sequential.holm_levels(p_deciding, design, k), strict=True))
    rejected = dict(
        zip(deciding, sequential.holm_rejected(p_deciding, list(levels.values())), strict=True)
    )
    holm = dict(zip(deciding, sequential.holm(p_deciding), strict=True))
    tests = {}
    for key in ALL:
        if key not in found:
            continue
        d, result = found[key]
        decides = key in levels
        level = levels[key] if decides else design.level(k)
        tests[key] = Tested(
            key,
            tuple(d.tolist()),
            p[key],
            float(holm[key]) if decides else math.nan,
            float(level),
            "inconclusive"
            if result is None
            else _outcome(result, bool(rejected[key]) if decides else p[key] <= level),
            result is not None and result.pairs >= stats.MIN_PAIRS and result.non_inferior,
            decides,
        )
    chosen = [tests[key] for key in deciding]
    verdict = stats.verdict([t.outcome for t in chosen], [t.non_inferior for t in chosen])
    return ClaimLook(k, last_run, boundary, tests, verdict)


def _paired_runs(
    subject: Mapping[str, Mapping[int, float]], baseline: Mapping[str, Mapping[int, float]]
) -> int:
    """The n such that runs 1..n of both controllers are present (in some measure)."""
    present = set().union(*(v.keys() for v in subject.values())) & set().union(
        *(v.keys() for v in baseline.values())
    )
    n = 0
    while n + 1 in present:
        n += 1
    return n


def decide(
    claim: Claim,
    subject: Mapping[str, Mapping[int, float]],
    baseline: Mapping[str, Mapping[int, float]],
    design: Design,
) -> Decision:
    """A claim's verdict from paired per-run values: ``subject[measure][run]`` and
    ``baseline[measure][run]`` (:func:`run_values`; the first controller and a baseline, paired
    by run number), for at least the claim's measures (keys of :data:`ALL`; others are tested
    at each look's level and decide nothing).

    Look k takes runs 1..k·block; each measure is a paired t-test of mean difference = 0 and
    TOST of ±δ (:func:`.design.look`); over the claim's measures the step-down Holm procedure
    with each step's boundary spent at α / r (:func:`.design.holm_levels`); the verdict is
    :func:`.stats.verdict`'s rule on the outcomes. The looks stop at the first verdict other
    than inconclusive, or at the last look the pairs allow."""
    missing = [key for key in claim.measures if key not in subject or key not in baseline]
    if missing:
        raise ValueError(f"no values of the claim's measures {missing}")
    n = _paired_runs(subject, baseline)
    looks: list[ClaimLook] = []
    for k in range(1, design.looks + 1):
        if design.pairs(k) > n:
            break
        looks.append(_claim_look(claim, subject, baseline, design, k, design.pairs(k)))
        if looks[-1].verdict != "inconclusive":
            break
    if looks:
        return Decision(claim, design, tuple(looks), True)
    partial = _claim_look(claim, subject, baseline, design, 1, n)
    return Decision(claim, design, (replace(partial, verdict="inconclusive"),), False)


# --- compare.csv: measures with intervals, paired differences, the verdict -----------------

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
    "look",
    "boundary",
    "p_value",
    "p_holm",
    "level",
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


def _difference_rows(experiment: str, decision: Decision, name: str) -> list[dict]:
    """The difference rows ``name`` (subject − baseline) per measure at the decision's look."""
    final = decision.final
    return [
        _row(
            experiment,
            name,
            key,
            stats.mean_interval(t.differences),
            margin=margin_of(key),
            look=final.k,
            boundary=final.boundary,
            p_value=t.p_value,
            p_holm=t.p_holm,
            level=t.level,
            outcome=t.outcome,
            decides=t.decides,
            verdict=decision.verdict,
        )
        for key, t in final.tests.items()
    ]


def default_design(summary: dict[str, Any]) -> Design:
    """The design of a summary compared without a stored one: the fixed-n design over the
    pairs of its first two controllers (at least 1)."""
    present = tables.controllers(summary)
    values = [
        {key: run_values(tables.controller_runs(summary, c), key) for key in ALL}
        for c in present[:2]
    ]
    return Design.fixed(max(1, _paired_runs(*values) if len(values) == 2 else 1))


def decisions(summary: dict[str, Any], design: Design | None = None) -> dict[str, Decision]:
    """Baseline → the claim's :class:`Decision`, first controller against each other one
    (``design`` default :func:`default_design`)."""
    present = tables.controllers(summary)
    chosen = design or default_design(summary)
    claim = claim_of(summary["experiment"])
    values = {
        c: {key: run_values(tables.controller_runs(summary, c), key) for key in ALL}
        for c in present
    }
    return {b: decide(claim, values[present[0]], values[b], chosen) for b in present[1:]}


def compare_frame(summary: dict[str, Any], design: Design | None = None) -> pd.DataFrame:
    """``compare.csv``: per controller × measure the mean, its 95 % interval and the worst run;
    then the paired-difference rows first controller − each other one at the look that
    decided (:func:`decisions`), and the verdicts."""
    experiment, present = summary["experiment"], tables.controllers(summary)
    rows = []
    for c in present:
        runs = tables.controller_runs(summary, c)
        for key, m in ALL.items():
            found = list(run_values(runs, key).values())
            worst = (min if m.higher_is_better else max)(found) if found else math.nan
            rows.append(
                _row(
                    experiment,
                    c,
                    key,
                    stats.run_interval(found, zero_one=key in COUNTS),
                    label=tables.label(summary, c),
                    gains=about(runs),
                    worst=worst,
                )
            )
    rows += _paired_rows(summary, design)
    return pd.DataFrame(rows, columns=list(COLUMNS))


def difference_frame(summary: dict[str, Any], design: Design | None = None) -> pd.DataFrame:
    """compare.csv's paired-difference rows alone (first controller − each other one, at the
    look that decided, with the verdicts): what a claim's verdict needs, without every
    controller's own intervals."""
    return pd.DataFrame(_paired_rows(summary, design), columns=list(COLUMNS))


def _paired_rows(summary: dict[str, Any], design: Design | None) -> list[dict[str, Any]]:
    experiment, present = summary["experiment"], tables.controllers(summary)
    rows = []
    for baseline, decision in decisions(summary, design).items():
        name = difference_name(present[0], baseline)
        label = f"{tables.label(summary, present[0])} − {tables.label(summary, baseline)}"
        rows += [row | {"label": label} for row in _difference_rows(experiment, decision, name)]
    return rows


def _tests_text(part: pd.DataFrame) -> str:
    return "; ".join(
        f"{r['measure']}: p={r['p_value']:.4g}, Holm p={r['p_holm']:.4g}, "
        f"level {r['level']:.4g}, {r['outcome']}"
        for _, r in part.iterrows()
    )


def claims_frame(frame: pd.DataFrame) -> pd.DataFrame:
    """``compare_claims.csv``: one row per experiment and baseline with a verdict (claim, the
    difference, verdict, pairs, the look and its boundary, the deciding measures with their
    outcomes, and their raw and Holm-adjusted p with the level each was held to)."""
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
                "look": int(deciding["look"].iloc[0]),
                "boundary": float(deciding["boundary"].iloc[0]),
                "decided_by": "; ".join(
                    f"{m}={o}"
                    for m, o in zip(deciding["measure"], deciding["outcome"], strict=True)
                ),
                "tests": _tests_text(deciding),
            }
        )
    columns = ["experiment", "difference", "claim", "verdict", "pairs", "look", "boundary",
               "decided_by", "tests"]  # fmt: skip
    return pd.DataFrame(rows, columns=columns)
