"""Per-robot statistics of a run: the paper's E_t, E_f and accuracy, and the facts it omits.

Definitions — the paper's (Section 5.1, Tables 1–2) where it gives one, ours where it is silent:

- Tracking error ``E_t(t) = |p_R(t) − p_T(t)|``: robot to its own moving target (Table 1).
- Formation error of robot i: ``E_f(t) = |d_ij(t) − d*_ij|`` on true positions for one formation
  neighbour j, ``d*_ij`` the pair's desired distance (``r_form`` for the paper's triangle). The
  paper does not say how it attributes E_f to a robot; ``formation_error`` picks j (or combines
  the neighbours): ``nearest`` (default) the nearest formation neighbour, the FIS's ``d_neb1``;
  ``assigned`` the next robot (R1→R2, R2→R3, …, RN→R1); ``mean``, ``sum``, ``max`` over all
  formation neighbours. Only ``nearest`` and ``assigned`` fit Table 2: under the three others
  robot k's E_f is bounded by its neighbours' (mean, sum: E_k ≤ Σ_{j≠k} E_j; max:
  E_k ≤ max_{j≠k} E_j), and R3's max E_f of 0.4 m exceeds both bounds in all five runs
  (docs/reconstruction.md, "E_f").
- Accuracy = ``100 · (1 − mean(E) / L)``, L the length of the reference path. The paper prints
  percentages only; this definition with L ≈ 5 m reproduces all six of Section 5.1
  (4.96 m ≤ L ≤ 5.01 m fits every one, see ``fpfm_cli/data/paper.yaml``).
- Per robot per run: ``max_E_t``, ``avg_E_t`` (mean over steps), ``accuracy_t``; ``min_E_f``,
  ``max_E_f``, ``avg_E_f``, ``accuracy_f``.
- Safety: ``min_clearance`` = min of the trace's body clearance (m, negative = overlap);
  ``min_robot_distance`` = min centre distance to any other robot; ``collision_steps`` = steps
  flagged ``collided``; ``collided`` = any such step.
- Stuck: a step is stuck when ``E_t > stuck_e_t`` and the robot barely moves: ``|v| <
  stuck_speed``, or its net displacement over the trailing ``stuck_window`` is below
  ``stuck_speed`` × window (a blocked robot that jitters back and forth at the entrance of a
  passage has |v| > 0 but goes nowhere); ``stuck_time`` = dt × stuck steps, ``longest_stuck`` =
  dt × the longest run of consecutive stuck steps.
- Oscillation: ``omega_reversals_per_s`` = sign changes of ω between consecutive samples with
  ``|ω| > omega_deadband`` (samples inside the deadband are skipped) per second of run, the run
  lasting dt × steps; ``dheading_near_obstacles`` = mean ``|wrap(θ_k − θ_{k−1})|`` [rad per step]
  over the steps that start with ``d_obs < r_obs`` (None for a controller that logs no ``d_obs``).
- Gates: ``passed_gates`` = the robot's path (its positions joined step by step) crosses every
  segment of ``gates`` (e.g. the gap between two posts), None without gates.
- Success: the final target is the robot's target at ``reference_end_time`` (no success if
  the trace ends earlier); ``arrival_time`` = first t ≤ reference_end_time + success_grace with
  ``|p_R − final target| ≤ success_tolerance``; ``success`` = arrived, never in contact
  (``collided``: within 1 mm of an obstacle or another body) and through every gate.

Statistics that are undefined (no formation neighbour, never near an obstacle, no obstacle at
all, a single robot, never arrived) are ``None``. Everything is vectorised over steps; the only
Python loops run over robots or pairs.

A run's value of a per-robot statistic (sweep_runs.csv, sweep.md, report.md's store table) is
:data:`RUN_VALUE`'s combination of its robots, those that leave it undefined skipped: the
mean of averages and of fractions, the max of maxima, the min of minima (:func:`run_value`).
compare.md asks instead whether a claim holds for every robot and takes the run's worst robot
(:func:`worst_robot`); the two agree on maxima and minima.

The thresholds are :class:`fpfm_cli.config.metrics.MetricSettings`, an experiment's
``metrics:`` section.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from fpfm_cli.config.metrics import FormationError, MetricSettings

if TYPE_CHECKING:
    import pandas as pd

STAT_KEYS = (
    "robot",
    "max_E_t",
    "avg_E_t",
    "accuracy_t",
    "min_E_f",
    "max_E_f",
    "avg_E_f",
    "accuracy_f",
    "min_clearance",
    "min_robot_distance",
    "collision_steps",
    "collided",
    "stuck_time",
    "longest_stuck",
    "omega_reversals_per_s",
    "dheading_near_obstacles",
    "passed_gates",
    "success",
    "arrival_time",
)


# How a run's robots combine into the run's value of each per-robot statistic (names of
# pandas' reductions where pandas has the rule, so a store's rows aggregate by the same table):
# "mean" for averages over the run and fractions of robots (True = 1), "max" of maxima, "min"
# of minima, "sum" of counts, "any" robot, "last_arrival" the last robot's arrival (undefined
# unless every robot arrived).
RUN_VALUE: dict[str, str] = {
    "max_E_t": "max",
    "avg_E_t": "mean",
    "accuracy_t": "mean",
    "min_E_f": "min",
    "max_E_f": "max",
    "avg_E_f": "mean",
    "accuracy_f": "mean",
    "min_clearance": "min",
    "min_robot_distance": "min",
    "collision_steps": "sum",
    "collided": "any",
    "stuck_time": "mean",
    "longest_stuck": "max",
    "omega_reversals_per_s": "mean",
    "dheading_near_obstacles": "mean",
    "passed_gates": "mean",
    "success": "mean",
    "arrival_time": "last_arrival",
}
_REDUCE: dict[str, Callable[[list[float]], float]] = {
    "mean": lambda v: sum(v) / len(v),
    "max": max,
    "min": min,
    "sum": sum,
    "any": lambda v: float(any(v)),
    "last_arrival": max,
}


def run_value(robots: Sequence[dict[str, Any]], statistic: str) -> float:
    """A run's value of a per-robot statistic: its robots combined by :data:`RUN_VALUE`
    (NaN when no robot defines it; ``last_arrival`` also when a robot never arrived)."""
    rule = RUN_VALUE[statistic]
    values = [float(r[statistic]) for r in robots if r[statistic] is not None]
    if not values or (rule == "last_arrival" and len(values) < len(robots)):
        return math.nan
    return float(_REDUCE[rule](values))


def worst_robot(
    robots: Sequence[dict[str, Any]], statistic: str, higher_is_better: bool
) -> float | None:
    """compare.md's view of a run: its worst robot for ``statistic``, the min where higher is
    better, else the max (None when no robot defines it). A claim about every robot is decided
    on this view; :func:`run_value` maps the typical robot."""
    values = [r[statistic] for r in robots if r[statistic] is not None]
    if not values:
        return None
    return min(values) if higher_is_better else max(values)


@dataclass(frozen=True)
class _Panel:
    """A trace as (steps, robots) arrays; column ``i`` is ``robots[i]``."""

    trace: pd.DataFrame | Mapping[str, np.ndarray]
    order: np.ndarray  # row order that makes the trace step-major, robot-minor
    robots: np.ndarray  # (N,) sorted robot ids

    @property
    def shape(self) -> tuple[int, int]:
        return len(self.order) // len(self.robots), len(self.robots)

    def __getitem__(self, column: str) -> np.ndarray:
        return np.asarray(self.trace[column], dtype=float)[self.order].reshape(self.shape)

    @property
    def t(self) -> np.ndarray:
        return self["t"][:, 0]


def _panel(trace: pd.DataFrame | Mapping[str, np.ndarray]) -> _Panel:
    """Check that ``trace`` holds one row per robot per step and view it as arrays."""
    ids = np.asarray(trace["robot"])  # a DataFrame, or a mapping of column arrays
    if len(ids) == 0:
        raise ValueError("the trace has no rows")
    robots = np.unique(ids)
    if len(ids) % len(robots):
        raise ValueError("the trace is not one row per robot per step")
    order = np.arange(len(ids))
    if not (ids.reshape(-1, len(robots)) == robots).all():
        order = np.lexsort((ids, np.asarray(trace["t"])))
    panel = _Panel(trace, order, robots)
    same_step = np.ptp(panel["t"], axis=1).max() <= 1e-9
    if not (same_step and (ids[order].reshape(panel.shape) == robots).all()):
        raise ValueError("the trace is not one row per robot per step")
    return panel


def accuracy(mean_error: float | np.ndarray, path_length: float) -> float | np.ndarray:
    """Accuracy [%] = 100 · (1 − mean(E) / L) (our reading of Section 5.1, L = path length)."""
    return 100.0 * (1.0 - np.asarray(mean_error, dtype=float) / path_length)


def formation_pairs(geometry: dict[str, Any]) -> list[tuple[int, int, float]]:
    """The formation neighbours ``(i, j, d*_ij)``, 1-based robot ids."""
    return [(int(i), int(j), float(d)) for i, j, d in geometry["formation_pairs"]]


def _columns(panel: _Panel, ids: list[int]) -> np.ndarray:
    """Column indices of robot ids in the panel."""
    cols = np.minimum(np.searchsorted(panel.robots, ids), len(panel.robots) - 1)
    if (panel.robots[cols] != ids).any():
        raise ValueError(f"formation_pairs name robots {sorted(set(ids))} not all in the trace")
    return cols


def _tracking_error(panel: _Panel) -> np.ndarray:
    """E_t (steps, robots)."""
    return np.hypot(panel["x"] - panel["target_x"], panel["y"] - panel["target_y"])


def _pair_deviation(panel: _Panel, geometry: dict[str, Any]) -> tuple[np.ndarray, np.ndarray]:
    """``d_ij − d*_ij`` (steps, pairs) of the formation pairs, and their (pairs, 2) columns."""
    pairs = formation_pairs(geometry)
    ends = _columns(panel, [p for i, j, _ in pairs for p in (i, j)]).reshape(-1, 2)
    x, y = panel["x"], panel["y"]
    d = np.hypot(x[:, ends[:, 0]] - x[:, ends[:, 1]], y[:, ends[:, 0]] - y[:, ends[:, 1]])
    return d - np.array([p[2] for p in pairs]), ends


def _formation_error(
    panel: _Panel, geometry: dict[str, Any], definition: FormationError
) -> np.ndarray:
    """E_f (steps, robots) of :data:`FormationError` ``definition`` (NaN: no neighbour)."""
    deviation, ends = _pair_deviation(panel, geometry)
    steps, n = panel.shape
    x, y = panel["x"], panel["y"]
    out = np.full((steps, n), np.nan)
    for i in range(n):  # a loop over robots; each pass is vectorised over steps
        dev = np.full((steps, n), np.nan)  # |d_ij − d*_ij| to each formation neighbour j
        for side, other in ((0, 1), (1, 0)):
            mine = ends[:, side] == i
            dev[:, ends[mine, other]] = np.abs(deviation[:, mine])
        has = ~np.isnan(dev[0])
        if not has.any():
            continue
        if definition == "nearest":
            d = np.where(has, np.hypot(x - x[:, [i]], y - y[:, [i]]), np.inf)
            out[:, i] = np.take_along_axis(dev, d.argmin(axis=1)[:, None], axis=1)[:, 0]
        elif definition == "assigned":
            out[:, i] = dev[:, (i + 1) % n]
        else:
            out[:, i] = getattr(np, definition)(  # np.mean, np.sum or np.max
                dev[:, has], axis=1
            )
    return out


def _nearest_robot(panel: _Panel) -> tuple[np.ndarray, np.ndarray]:
    """Centre distance to the nearest other robot and that robot's column, both (steps, robots)."""
    x, y = panel["x"], panel["y"]
    dist = np.full(x.shape, np.inf)
    nearest = np.zeros(x.shape, dtype=int)
    for i in range(x.shape[1]):  # a loop over robots; each pass is vectorised over steps
        d = np.hypot(x - x[:, [i]], y - y[:, [i]])
        d[:, i] = np.inf
        nearest[:, i] = d.argmin(axis=1)
        dist[:, i] = np.take_along_axis(d, nearest[:, [i]], axis=1)[:, 0]
    return dist, nearest


def _longest_runs(mask: np.ndarray) -> np.ndarray:
    """Length of the longest run of consecutive True per column of a (steps, robots) mask."""
    edges = np.diff(np.pad(mask.T.astype(np.int8), ((0, 0), (1, 1))), axis=1)
    row, start = np.nonzero(edges == 1)
    _, stop = np.nonzero(edges == -1)
    longest = np.zeros(mask.shape[1], dtype=int)
    np.maximum.at(longest, row, stop - start)
    return longest


def _sign_changes(omega: np.ndarray, deadband: float) -> np.ndarray:
    """Sign changes per column between consecutive samples with |ω| > deadband."""
    row, col = np.nonzero(np.abs(omega.T) > deadband)
    sign = np.sign(omega.T[row, col])
    change = (row[1:] == row[:-1]) & (sign[1:] != sign[:-1])
    return np.bincount(row[1:][change], minlength=omega.shape[1])


def _wrap(angle: np.ndarray) -> np.ndarray:
    """Wrap angles to (−π, π]."""
    return np.pi - np.mod(np.pi - angle, 2 * np.pi)


def _heading_change_near_obstacles(panel: _Panel, r_obs: float) -> np.ndarray:
    """Mean |Δθ| per step over the steps that start with d_obs < r_obs, per robot (NaN if none,
    or if the controller does not log ``d_obs``)."""
    if "d_obs" not in panel.trace:
        return np.full(panel.shape[1], np.nan)
    step = np.abs(_wrap(np.diff(panel["theta"], axis=0)))
    near = panel["d_obs"][:-1] < r_obs
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(near, step, 0.0).sum(axis=0) / near.sum(axis=0)


def _arrival(
    panel: _Panel, geometry: dict[str, Any], settings: MetricSettings
) -> tuple[np.ndarray, np.ndarray]:
    """Whether and when (first t) each robot came within tolerance of its final target in time."""
    t, dt = panel.t, float(geometry["dt"])
    end = float(geometry["reference_end_time"])
    if t[-1] < end - dt / 2:  # the run stopped before the reference reached the end
        n = panel.shape[1]
        return np.zeros(n, dtype=bool), np.full(n, np.nan)
    k_end = int(np.searchsorted(t, end - dt / 2))
    gap = np.hypot(panel["x"] - panel["target_x"][k_end], panel["y"] - panel["target_y"][k_end])
    deadline = end + settings.success_grace + 1e-6 * dt
    close = (gap <= settings.success_tolerance) & (t <= deadline)[:, None]
    return close.any(axis=0), t[close.argmax(axis=0)]


def _crosses(panel: _Panel, gate: tuple[tuple[float, float], tuple[float, float]]) -> np.ndarray:
    """(robots,) bool: some step's move p_k → p_{k+1} intersects the gate segment a-b."""
    (ax, ay), (bx, by) = gate
    x, y = panel["x"], panel["y"]
    px, py, qx, qy = x[:-1], y[:-1], x[1:], y[1:]

    def side(ux: Any, uy: Any, vx: Any, vy: Any, wx: Any, wy: Any) -> np.ndarray:
        return np.sign((vx - ux) * (wy - uy) - (vy - uy) * (wx - ux))

    across_gate = side(ax, ay, bx, by, px, py) * side(ax, ay, bx, by, qx, qy) <= 0
    across_move = side(px, py, qx, qy, ax, ay) * side(px, py, qx, qy, bx, by) <= 0
    moved = (px != qx) | (py != qy)
    return (across_gate & across_move & moved).any(axis=0)


def _num(value: Any) -> float | None:
    """A JSON-ready float, None when undefined (NaN) or unbounded (inf)."""
    value = float(value)
    return value if np.isfinite(value) else None


def _net_speed(panel: _Panel, window: int, dt: float) -> np.ndarray:
    """(steps, robots) net displacement rate over the trailing ``window`` steps (fewer at the
    start; the first step has no history and gets +inf: only |v| can make it stuck)."""
    x, y = panel["x"], panel["y"]
    k = np.arange(len(x))
    back = np.maximum(k - window, 0)
    span = ((k - back) * dt)[:, None]
    moved = np.hypot(x - x[back], y - y[back])
    return np.divide(moved, span, out=np.full_like(moved, np.inf), where=span > 0)


def robot_statistics(
    trace: pd.DataFrame | Mapping[str, np.ndarray],
    geometry: dict[str, Any],
    settings: MetricSettings,
) -> list[dict[str, Any]]:
    """One dict per robot with the keys of :data:`STAT_KEYS` (Tables 1–2 and ours), JSON-ready."""
    panel = _panel(trace)
    dt, length = float(geometry["dt"]), float(geometry["path_length"])
    e_t, e_f = (
        _tracking_error(panel),
        _formation_error(panel, geometry, settings.formation_error),
    )  # E_f: NaN column = none
    slow = (np.abs(panel["v"]) < settings.stuck_speed) | (
        _net_speed(panel, max(1, round(settings.stuck_window / dt)), dt) < settings.stuck_speed
    )
    stuck = (e_t > settings.stuck_e_t) & slow
    collisions = (panel["collided"] > 0).sum(axis=0)
    arrived, arrival_t = _arrival(panel, geometry, settings)
    reversals = _sign_changes(panel["omega"], settings.omega_deadband) / (panel.shape[0] * dt)
    columns = {
        "max_E_t": e_t.max(axis=0),
        "avg_E_t": e_t.mean(axis=0),
        "accuracy_t": accuracy(e_t.mean(axis=0), length),
        "min_E_f": e_f.min(axis=0),
        "max_E_f": e_f.max(axis=0),
        "avg_E_f": e_f.mean(axis=0),
        "accuracy_f": accuracy(e_f.mean(axis=0), length),
        "min_clearance": panel["clearance"].min(axis=0),
        "min_robot_distance": _nearest_robot(panel)[0].min(axis=0),
        "stuck_time": stuck.sum(axis=0) * dt,
        "longest_stuck": _longest_runs(stuck) * dt,
        "omega_reversals_per_s": reversals,
        "dheading_near_obstacles": _heading_change_near_obstacles(panel, float(geometry["r_obs"])),
    }
    gated = [_crosses(panel, gate) for gate in settings.gates]
    passed = np.logical_and.reduce(gated) if gated else np.ones(panel.shape[1], dtype=bool)
    rows = []
    for i, robot in enumerate(panel.robots):
        row = {key: _num(values[i]) for key, values in columns.items()} | {
            "robot": int(robot),
            "collision_steps": int(collisions[i]),
            "collided": bool(collisions[i] > 0),
            "passed_gates": bool(passed[i]) if gated else None,
            "success": bool(arrived[i] and collisions[i] == 0 and passed[i]),
            "arrival_time": float(arrival_t[i]) if arrived[i] else None,
        }
        rows.append({key: row[key] for key in STAT_KEYS})
    return rows


def formation_timeline(
    trace: pd.DataFrame, geometry: dict[str, Any], settings: MetricSettings
) -> dict[str, Any]:
    """Group facts of one run for the scenario verdict (Figures 9 and 11).

    - ``min_pair_distance`` [m] over all robot pairs, ``min_pair_t`` [s] and ``min_pair``
      ("R1-R2") when and where it happened (None with a single robot);
    - ``regained_t``: the first t ≥ ``min_pair_t`` from which max over robots of E_f stays below
      ``regain_tolerance`` to the end of the trace (None if never, or without formation pairs);
    - ``fraction_in_formation``: the fraction of steps with max over robots of E_f below it;
    - ``r_form_crossings``: sign changes of ``d_ij − d*_ij`` over all formation pairs (each one
      sends a pair's |d_ij − d*_ij| through 0, hence min E_f ≈ 0; docs/reconstruction.md,
      "min E_f").
    """
    panel = _panel(trace)
    t = panel.t
    facts: dict[str, Any] = dict.fromkeys(
        ("min_pair_distance", "min_pair_t", "min_pair", "regained_t", "fraction_in_formation")
    ) | {"r_form_crossings": 0}
    if panel.shape[1] < 2:
        return facts
    nearest_d, nearest = _nearest_robot(panel)
    k = int(nearest_d.min(axis=1).argmin())
    i = int(nearest_d[k].argmin())
    facts |= {
        "min_pair_distance": float(nearest_d[k, i]),
        "min_pair_t": float(t[k]),
        "min_pair": "-".join(f"R{r}" for r in sorted(panel.robots[[i, nearest[k, i]]])),
    }
    deviation, _ = _pair_deviation(panel, geometry)
    if deviation.shape[1] == 0:
        return facts
    worst_e_f = np.fmax.reduce(_formation_error(panel, geometry, settings.formation_error), axis=1)
    in_formation = worst_e_f < settings.regain_tolerance
    out_after = np.nonzero(~in_formation[k:])[0]
    regained = k if len(out_after) == 0 else k + int(out_after[-1]) + 1
    side = np.sign(deviation)
    facts |= {
        "regained_t": float(t[regained]) if regained < len(t) else None,
        "fraction_in_formation": float(in_formation.mean()),
        "r_form_crossings": int((side[1:] * side[:-1] < 0).sum()),
    }
    return facts


def error_series(
    trace: pd.DataFrame, geometry: dict[str, Any], formation_error: FormationError = "nearest"
) -> pd.DataFrame:
    """Long table ``t, robot, E_t, E_f`` in step-then-robot order (Figure 8)."""
    import pandas as pd

    panel = _panel(trace)
    steps, n = panel.shape
    return pd.DataFrame(
        {
            "t": np.repeat(panel.t, n),
            "robot": np.tile(panel.robots, steps),
            "E_t": _tracking_error(panel).ravel(),
            "E_f": _formation_error(panel, geometry, formation_error).ravel(),
        }
    )


def pairwise_distances(trace: pd.DataFrame) -> pd.DataFrame:
    """Long table ``t, pair, distance`` of all robot pairs ("R1-R2"), step then pair (Figure 9)."""
    import pandas as pd

    panel = _panel(trace)
    a, b = np.triu_indices(panel.shape[1], k=1)
    x, y = panel["x"], panel["y"]
    labels = [f"R{panel.robots[i]}-R{panel.robots[j]}" for i, j in zip(a, b, strict=True)]
    return pd.DataFrame(
        {
            "t": np.repeat(panel.t, len(a)),
            "pair": np.tile(np.array(labels, dtype=object), panel.shape[0]),
            "distance": np.hypot(x[:, a] - x[:, b], y[:, a] - y[:, b]).ravel(),
        }
    )
