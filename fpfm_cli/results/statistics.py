"""Every statistic of a run, one record each (:data:`STATISTICS`): what it is computed from,
how a run's robots reduce to one value, its label, unit, decimals, type and better side, and
where it is shown. summary.json's robot statistics and their checks, the store's columns and
types, ``fpfm run``'s table, the sweep's files and report.md's store table are derived from it,
and so are the tables of docs/results.md and docs/sweeps.md (:mod:`.statistics_doc`).

Adding a statistic is one record here and its function in :mod:`fpfm_cli.results.metrics`.
A summary.json, sweep cell or store written before it reads it as undefined (null, NaN).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Literal, NamedTuple

import numpy as np

from fpfm_cli.config.metrics import MetricSettings
from fpfm_cli.results import metrics

if TYPE_CHECKING:
    import pandas as pd

STALL = 5.0  # s: a stuck episode longer than this is a stall

Dtype = Literal["float", "integer", "boolean"]
# How a run's robots reduce to the run's value (names of pandas' reductions where pandas has
# the rule, so a store's rows aggregate by the same name): "mean" of averages and of fractions
# of robots (True = 1), "max" of maxima, "min" of minima, "sum" of counts, "any" robot,
# "last_arrival" the last robot's arrival (undefined unless every robot arrived).
Reduction = Literal["mean", "max", "min", "sum", "any", "last_arrival"]
_REDUCE: dict[str, Callable[[list[float]], float]] = {
    "mean": lambda v: sum(v) / len(v),
    "max": max,
    "min": min,
    "sum": sum,
    "any": lambda v: float(any(v)),
    "last_arrival": max,
}


class Console(NamedTuple):
    """A column of ``fpfm run``'s table: its place among the columns, heading and decimals."""

    at: int
    heading: str
    decimals: int


@dataclass(frozen=True)
class Statistic:
    """One statistic. A per-robot one has ``robots`` (its function in
    :mod:`~fpfm_cli.results.metrics`: one value per robot, NaN undefined) and reduces a run's
    robots by ``run`` (a :data:`Reduction`, robots that leave it undefined skipped); a run-level
    one has no ``robots`` and ``run`` computes it from the run's per-robot values."""

    name: str
    robots: Callable[[metrics.RunTrace], np.ndarray] | None
    run: Reduction | Callable[[Mapping[str, float]], float]
    label: str  # of a run's value (sweep.md, report.md)
    unit: str  # of a run's value
    decimals: int
    dtype: Dtype  # of a robot's value (a run-level one's: of the run's)
    description: str  # of a robot's value (docs/results.md); of the run's for a run-level one
    higher_is_better: bool = False
    nullable: bool = True  # a robot may leave it undefined (null)
    minimum: float | None = None  # summary.json refuses a robot's value below it
    required: bool = False  # summary.json must hold it (False for one added after fpfm 0.2)
    console: Console | None = None  # a column of fpfm run's table
    report_at: int | None = None  # its place in report.md's store table; None: not there
    sweep_at: float = math.inf  # its place in the sweep's files; ties: registry order

    @property
    def heading(self) -> str:
        return f"{self.label} [{self.unit}]" if self.unit else self.label

    @property
    def zero_one(self) -> bool:
        """A run's value is 0 or 1 (Wilson intervals)."""
        return self.run == "any" or (self.robots is None and self.dtype == "boolean")


def _stall(value: Mapping[str, float]) -> float:
    return float(value["longest_stuck"] > STALL)  # NaN (no robot defines it): 0


_UNDEFINED_E_F = "; null without a formation neighbour"
STATISTICS: tuple[Statistic, ...] = (
    Statistic("max_E_t", metrics.max_tracking_error, "max", "max E_t", "m", 4, "float",
              "largest tracking error E_t = |p_R − p_T| (Table 1)", nullable=False,
              minimum=0, required=True, console=Console(0, "max E_t", 3), sweep_at=4),
    Statistic("avg_E_t", metrics.mean_tracking_error, "mean", "avg E_t", "m", 4, "float",
              "mean tracking error E_t (Table 1)", nullable=False, minimum=0, required=True,
              console=Console(1, "avg E_t", 3), report_at=0, sweep_at=3),
    Statistic("accuracy_t", metrics.tracking_accuracy, "mean", "tracking accuracy", "%", 2,
              "float", "tracking accuracy 100 · (1 − avg_E_t / L), L the reference path's "
              "length", True, nullable=False, required=True, console=Console(3, "acc_t %", 2),
              report_at=2, sweep_at=5),
    Statistic("min_E_f", metrics.min_formation_error, "min", "min E_f", "m", 4, "float",
              "smallest formation error E_f = |d_ij − d*_ij| (Table 2)" + _UNDEFINED_E_F,
              required=True, sweep_at=7),
    Statistic("max_E_f", metrics.max_formation_error, "max", "max E_f", "m", 4, "float",
              "largest formation error E_f (Table 2)" + _UNDEFINED_E_F, required=True,
              sweep_at=8),
    Statistic("avg_E_f", metrics.mean_formation_error, "mean", "avg E_f", "m", 4, "float",
              "mean formation error E_f (Table 2)" + _UNDEFINED_E_F, required=True,
              console=Console(2, "avg E_f", 3), report_at=1, sweep_at=6),
    Statistic("accuracy_f", metrics.formation_accuracy, "mean", "formation accuracy", "%", 2,
              "float", "formation accuracy 100 · (1 − avg_E_f / L)" + _UNDEFINED_E_F, True,
              required=True, report_at=3, sweep_at=9),
    Statistic("min_clearance", metrics.min_clearance, "min", "min clearance", "m", 3, "float",
              "smallest body clearance to an obstacle or another robot (negative: overlap)",
              True, required=True, console=Console(4, "clr", 3), report_at=4, sweep_at=10),
    Statistic("min_robot_distance", metrics.min_robot_distance, "min",
              "min robot–robot distance", "m", 3, "float",
              "smallest centre distance to another robot; null for one robot", True,
              required=True, sweep_at=11),
    Statistic("collision_steps", metrics.collision_steps, "sum", "steps in contact",
              "robot-steps", 0, "integer", "steps in contact (a body within 1 mm of an "
              "obstacle or another body)", nullable=False, minimum=0, required=True,
              console=Console(6, "contact", 0), sweep_at=12),
    Statistic("collided", metrics.collided, "any", "runs with a contact", "fraction of runs", 2,
              "boolean", "any step in contact", nullable=False, required=True, sweep_at=1),
    Statistic("stuck_time", metrics.stuck_time, "mean", "stuck time", "s", 1, "float",
              "time stuck (E_t > `metrics.stuck_e_t` while barely moving)", nullable=False,
              minimum=0, required=True, console=Console(5, "stuck s", 1), report_at=5,
              sweep_at=13),
    Statistic("longest_stuck", metrics.longest_stuck, "max", "longest stuck episode", "s", 1,
              "float", "the longest stuck episode", nullable=False, minimum=0, required=True,
              sweep_at=14),
    Statistic("stall", None, _stall, f"runs with a stall > {STALL:g} s", "fraction of runs", 2,
              "boolean", f"1 if the longest stuck episode exceeds {STALL:g} s", sweep_at=2),
    Statistic("omega_reversals_per_s", metrics.omega_reversals, "mean", "ω reversals", "1/s", 3,
              "float", "sign changes of ω outside the dead band, per second", nullable=False,
              minimum=0, required=True, sweep_at=15),
    Statistic("dheading_near_obstacles", metrics.heading_change_near_obstacles, "mean",
              "|Δθ| per step near obstacles", "rad", 4, "float",
              "mean |Δθ| per step while d_obs < r_obs; null if never near one",
              required=True, sweep_at=16),
    Statistic("reversals_near_per_m", metrics.reversals_near_obstacles, "mean",
              "ω reversals near obstacles", "1/m", 2, "float",
              "sign changes of ω outside the dead band while near obstacles (d_obs < r_obs, or "
              "inside `metrics.near_region`) per metre travelled there (at least "
              "`metrics.near_floor`); null if never near one", minimum=0, sweep_at=16),
    Statistic("turning_near_per_m", metrics.turning_near_obstacles, "mean",
              "heading change near obstacles", "rad/m", 3, "float",
              "Σ |Δθ| while near obstacles per metre travelled there (at least "
              "`metrics.near_floor`); null if never near one", minimum=0, sweep_at=16),
    Statistic("passed_gates", metrics.passed_gates, "mean", "through every gate",
              "fraction of robots", 2, "boolean",
              "the path crosses every `metrics.gates` segment; null without gates", True,
              sweep_at=17),
    Statistic("success", metrics.success, "mean", "success", "fraction of robots", 2, "boolean",
              "arrived within `success_tolerance` in time, no contact, through every gate",
              True, nullable=False, required=True, sweep_at=0),
    Statistic("arrival_time", metrics.arrival_time, "last_arrival",
              "arrival of the last robot", "s", 1, "float",
              "first arrival at the final target; null if never", required=True, sweep_at=18),
)  # fmt: skip


def by_name() -> dict[str, Statistic]:
    """:data:`STATISTICS` by name."""
    return {s.name: s for s in STATISTICS}


def per_robot() -> tuple[Statistic, ...]:
    """The per-robot statistics in registry order: summary.json's keys after ``robot``, the
    store's statistic columns."""
    return tuple(s for s in STATISTICS if s.robots is not None)


def robot_keys() -> tuple[str, ...]:
    """A robot's keys in summary.json: ``robot``, then every per-robot statistic."""
    return ("robot", *(s.name for s in per_robot()))


def swept() -> tuple[Statistic, ...]:
    """Every statistic in the order of the sweep's files (sweep_runs.csv, sweep.csv)."""
    return tuple(sorted(STATISTICS, key=lambda s: s.sweep_at))


def console_columns() -> tuple[tuple[str, str, int], ...]:
    """``fpfm run``'s columns: (heading, statistic, decimals) in their order."""
    shown = sorted((s.console, s.name) for s in STATISTICS if s.console is not None)
    return tuple((c.heading, name, c.decimals) for c, name in shown)


def reported() -> tuple[Statistic, ...]:
    """report.md's store-table statistics in their order."""
    shown = sorted((s.report_at, i) for i, s in enumerate(STATISTICS) if s.report_at is not None)
    return tuple(STATISTICS[i] for _, i in shown)


def _json(value: Any, dtype: Dtype) -> Any:
    """A robot's value as summary.json holds it: None when undefined (NaN) or unbounded (inf)."""
    number = float(value)
    if not math.isfinite(number):
        return None
    return number if dtype == "float" else bool(value) if dtype == "boolean" else int(value)


def robot_statistics(
    trace: pd.DataFrame | Mapping[str, np.ndarray],
    geometry: dict[str, Any],
    settings: MetricSettings,
) -> list[dict[str, Any]]:
    """One dict per robot with the keys of :func:`robot_keys`, JSON-ready."""
    run = metrics.RunTrace(trace, geometry, settings)
    columns = [(s, s.robots(run)) for s in per_robot() if s.robots is not None]
    return [
        {"robot": int(robot)} | {s.name: _json(values[i], s.dtype) for s, values in columns}
        for i, robot in enumerate(run.robots)
    ]


def run_value(robots: Sequence[dict[str, Any]], statistic: Statistic) -> float:
    """A run's value of a per-robot statistic: its robots reduced by ``statistic.run`` (NaN
    when no robot defines it; ``last_arrival`` also when a robot never arrived). A robot of a
    summary written before the statistic existed leaves it undefined."""
    rule = statistic.run
    assert isinstance(rule, str)  # a per-robot statistic
    values = [float(r[statistic.name]) for r in robots if r.get(statistic.name) is not None]
    if not values or (rule == "last_arrival" and len(values) < len(robots)):
        return math.nan
    return float(_REDUCE[rule](values))


def run_statistics(run: dict[str, Any]) -> dict[str, float]:
    """A run's value of every statistic, in :func:`swept` order (NaN where undefined)."""
    value = {s.name: run_value(run["robots"], s) for s in per_robot()}
    for s in STATISTICS:
        if not isinstance(s.run, str):
            value[s.name] = s.run(value)
    return {s.name: value[s.name] for s in swept()}
