"""The computations of the per-robot statistics: the paper's E_t, E_f and accuracy, and the
facts it omits. Each statistic is one function of a :class:`RunTrace`, named after the
quantity; its record (label, unit, how a run's robots reduce, …) is in
:mod:`fpfm_cli.results.statistics`, which calls it.

Definitions — the paper's (Section 5.1, Tables 1–2) where it gives one, ours where it is silent:

- Tracking error ``E_t(t) = |p_R(t) − p_T(t)|``: robot to its own moving target (Table 1).
  ``p_R`` is the true position, or with ``metrics.pose: estimate`` the robot's odometry (as the
  paper's robots measured it); so are the positions of E_f. Everything else uses the truth.
- Formation error of robot i: ``E_f(t) = |d_ij(t) − d*_ij|`` on those positions for one formation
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

- Oscillation near obstacles (claim (1), "the robots do not oscillate around the obstacles"):
  ω reversals and heading change |Δθ| on the moves that start near obstacles (d_obs < r_obs,
  or inside ``metrics.near_region``), per metre those moves travel. Per metre, not per second,
  so that a robot that stalls in front of an obstacle while its ω chatters is not calm; the
  distance is floored at ``metrics.near_floor`` (0.1 m) so that a robot that travels ~0 m
  there has its reversals counted over 0.1 m, not divided by ~0 (a finite, large rate rather
  than NaN, which would leave it out of a run's mean).
- Tables 1–2's statistics are taken over ``metrics.window``: the whole run, or the steps up
  to the reference's arrival at the end of its path (docs/reconstruction.md, "Averaging
  window").

Every function returns one value per robot, NaN where the statistic is undefined (no formation
neighbour, never near an obstacle, a single robot, never arrived). Everything is vectorised
over steps; the only Python loops run over robots or pairs. The thresholds are
:class:`fpfm_cli.config.metrics.MetricSettings`, an experiment's ``metrics:`` section.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import TYPE_CHECKING, Any

import numpy as np

from fpfm_cli.config.metrics import FormationError, MetricSettings

if TYPE_CHECKING:
    import pandas as pd


def worst_robot(
    robots: Sequence[dict[str, Any]], statistic: str, higher_is_better: bool
) -> float | None:
    """compare.md's view of a run: its worst robot for ``statistic``, the min where higher is
    better, else the max (None when no robot defines it). A claim about every robot is decided
    on this view; a run's value of :mod:`fpfm_cli.results.statistics` maps the typical robot."""
    values = [r[statistic] for r in robots if r.get(statistic) is not None]
    if not values:
        return None
    return min(values) if higher_is_better else max(values)


@dataclass(frozen=True)
class _Panel:
    """A trace as (steps, robots) arrays; column ``i`` is ``robots[i]``."""

    trace: pd.DataFrame | Mapping[str, np.ndarray]
    order: np.ndarray  # row order that makes the trace step-major, robot-minor
    robots: np.ndarray  # (N,) sorted robot ids
    pose: tuple[str, str] = ("x", "y")  # the columns read as x and y

    @property
    def shape(self) -> tuple[int, int]:
        return len(self.order) // len(self.robots), len(self.robots)

    def __getitem__(self, column: str) -> np.ndarray:
        column = {"x": self.pose[0], "y": self.pose[1]}.get(column, column)
        return np.asarray(self.trace[column], dtype=float)[self.order].reshape(self.shape)

    def estimated(self) -> _Panel:
        """The panel whose x and y are the odometry's estimate (``x_hat``, ``y_hat``)."""
        return _Panel(self.trace, self.order, self.robots, ("x_hat", "y_hat"))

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


def _reversals(omega: np.ndarray, deadband: float) -> np.ndarray:
    """(steps, robots): sample k has |ω| > deadband and the sign opposite to the last earlier
    sample with |ω| > deadband (samples inside the deadband skipped)."""
    kept = np.abs(omega) > deadband
    k = np.arange(len(omega))[:, None]
    last = np.maximum.accumulate(np.where(kept, k, -1), axis=0)  # last kept sample ≤ k
    before = np.vstack([np.full((1, omega.shape[1]), -1), last[:-1]])  # … < k
    earlier = np.take_along_axis(np.sign(omega), np.maximum(before, 0), axis=0)
    return kept & (before >= 0) & (np.sign(omega) != earlier)


def _inside(x: np.ndarray, y: np.ndarray, polygon: Sequence[tuple[float, float]]) -> np.ndarray:
    """Points (x, y) inside ``polygon`` (even-odd rule: a horizontal ray crosses its edges an
    odd number of times)."""
    inside = np.zeros(np.shape(x), dtype=bool)
    for (ax, ay), (bx, by) in zip(polygon, [*polygon[1:], polygon[0]], strict=True):
        straddles = (ay > y) != (by > y)
        with np.errstate(invalid="ignore", divide="ignore"):
            x_cross = ax + (y - ay) * (bx - ax) / (by - ay)
        inside ^= straddles & (x < x_cross)
    return inside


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


def _net_speed(panel: _Panel, window: int, dt: float) -> np.ndarray:
    """(steps, robots) net displacement rate over the trailing ``window`` steps (fewer at the
    start; the first step has no history and gets +inf: only |v| can make it stuck)."""
    x, y = panel["x"], panel["y"]
    k = np.arange(len(x))
    back = np.maximum(k - window, 0)
    span = ((k - back) * dt)[:, None]
    moved = np.hypot(x - x[back], y - y[back])
    return np.divide(moved, span, out=np.full_like(moved, np.inf), where=span > 0)


class RunTrace:
    """A run's trace as (steps, robots) arrays with its geometry and metric settings, and the
    quantities several statistics share (each computed once)."""

    def __init__(
        self,
        trace: pd.DataFrame | Mapping[str, np.ndarray],
        geometry: dict[str, Any],
        settings: MetricSettings,
    ) -> None:
        self.panel = _panel(trace)
        # the positions E_t and E_f are measured from (MetricSettings.pose)
        self.measured = self.panel.estimated() if settings.pose == "estimate" else self.panel
        self.geometry = geometry
        self.settings = settings
        self.dt = float(geometry["dt"])
        self.path_length = float(geometry["path_length"])

    @property
    def robots(self) -> np.ndarray:
        """(N,) the robot ids, in the order of every statistic's values."""
        return self.panel.robots

    @cached_property
    def E_t(self) -> np.ndarray:
        """(steps, robots) tracking error, from the pose of ``metrics.pose``."""
        return _tracking_error(self.measured)

    @cached_property
    def E_f(self) -> np.ndarray:
        """(steps, robots) formation error from the pose of ``metrics.pose`` (NaN column: no
        formation neighbour)."""
        return _formation_error(self.measured, self.geometry, self.settings.formation_error)

    @cached_property
    def stuck(self) -> np.ndarray:
        """(steps, robots) stuck steps: the true E_t > stuck_e_t while |v| or the net
        displacement over the trailing stuck_window is below stuck_speed."""
        s = self.settings
        window = max(1, round(s.stuck_window / self.dt))
        slow = (np.abs(self.panel["v"]) < s.stuck_speed) | (
            _net_speed(self.panel, window, self.dt) < s.stuck_speed
        )
        far = self.E_t if self.measured is self.panel else _tracking_error(self.panel)
        return (far > s.stuck_e_t) & slow

    @cached_property
    def contact_steps(self) -> np.ndarray:
        """(robots,) steps flagged ``collided``."""
        return (self.panel["collided"] > 0).sum(axis=0)

    @cached_property
    def gates(self) -> np.ndarray | None:
        """(robots,) the path crosses every gate segment; None without gates."""
        gated = [_crosses(self.panel, gate) for gate in self.settings.gates]
        return np.logical_and.reduce(gated) if gated else None

    @cached_property
    def window(self) -> slice:
        """The steps E_t and E_f are summarised over (``metrics.window``): all, or those up
        to the one at which the reference reaches the end of its path."""
        if self.settings.window == "whole_run":
            return slice(None)
        end = float(self.geometry["reference_end_time"])
        return slice(0, int(np.searchsorted(self.panel.t, end + self.dt / 2)))

    @cached_property
    def near(self) -> np.ndarray | None:
        """(steps, robots) near obstacles: inside ``metrics.near_region``, else d_obs < r_obs;
        None without a region for a controller that logs no ``d_obs``."""
        region = self.settings.near_region
        if region is not None:
            return _inside(self.panel["x"], self.panel["y"], region)
        if "d_obs" not in self.panel.trace:
            return None
        return self.panel["d_obs"] < float(self.geometry["r_obs"])

    def per_metre_near(self, amount: np.ndarray) -> np.ndarray:
        """(robots,) Σ ``amount`` (steps − 1, robots) over the moves k → k+1 that start near
        obstacles, divided by the distance those moves travel or ``metrics.near_floor``,
        whichever is larger (NaN: never near)."""
        if self.near is None:
            return np.full(len(self.robots), np.nan)
        near = self.near[:-1]
        moved = np.hypot(np.diff(self.panel["x"], axis=0), np.diff(self.panel["y"], axis=0))
        travelled = np.where(near, moved, 0.0).sum(axis=0)
        total = np.where(near, amount, 0.0).sum(axis=0)
        ratio = total / np.maximum(travelled, self.settings.near_floor)
        return np.where(near.any(axis=0), ratio, np.nan)

    @cached_property
    def arrival(self) -> tuple[np.ndarray, np.ndarray]:
        """(robots,) arrived in time, and when (first t; meaningless where not arrived)."""
        return _arrival(self.panel, self.geometry, self.settings)


def max_tracking_error(run: RunTrace) -> np.ndarray:
    """max of E_t over the window's steps [m] (Table 1; :attr:`RunTrace.window`)."""
    return run.E_t[run.window].max(axis=0)


def mean_tracking_error(run: RunTrace) -> np.ndarray:
    """mean of E_t over the window's steps [m] (Table 1)."""
    return run.E_t[run.window].mean(axis=0)


def tracking_accuracy(run: RunTrace) -> np.ndarray:
    """Tracking accuracy [%] = 100 · (1 − mean(E_t) / L) (Section 5.1)."""
    return np.asarray(accuracy(mean_tracking_error(run), run.path_length))


def min_formation_error(run: RunTrace) -> np.ndarray:
    """min of E_f over the window's steps [m] (Table 2)."""
    return run.E_f[run.window].min(axis=0)


def max_formation_error(run: RunTrace) -> np.ndarray:
    """max of E_f over the window's steps [m] (Table 2)."""
    return run.E_f[run.window].max(axis=0)


def mean_formation_error(run: RunTrace) -> np.ndarray:
    """mean of E_f over the window's steps [m] (Table 2)."""
    return run.E_f[run.window].mean(axis=0)


def formation_accuracy(run: RunTrace) -> np.ndarray:
    """Formation accuracy [%] = 100 · (1 − mean(E_f) / L) (Section 5.1)."""
    return np.asarray(accuracy(mean_formation_error(run), run.path_length))


def min_clearance(run: RunTrace) -> np.ndarray:
    """min of the trace's body clearance [m] (negative: overlap)."""
    return run.panel["clearance"].min(axis=0)


def min_robot_distance(run: RunTrace) -> np.ndarray:
    """min centre distance to any other robot [m] (inf, undefined, for a single robot)."""
    return _nearest_robot(run.panel)[0].min(axis=0)


def collision_steps(run: RunTrace) -> np.ndarray:
    """Steps flagged ``collided`` (a body within 1 mm of an obstacle or another body)."""
    return run.contact_steps


def collided(run: RunTrace) -> np.ndarray:
    """Any step flagged ``collided``."""
    return run.contact_steps > 0


def stuck_time(run: RunTrace) -> np.ndarray:
    """dt × stuck steps [s] (:attr:`RunTrace.stuck`)."""
    return run.stuck.sum(axis=0) * run.dt


def longest_stuck(run: RunTrace) -> np.ndarray:
    """dt × the longest run of consecutive stuck steps [s]."""
    return _longest_runs(run.stuck) * run.dt


def omega_reversals(run: RunTrace) -> np.ndarray:
    """Sign changes of ω between consecutive samples with |ω| > omega_deadband (samples inside
    the deadband skipped) per second of run, the run lasting dt × steps [1/s]."""
    changes = _reversals(run.panel["omega"], run.settings.omega_deadband).sum(axis=0)
    return changes / (run.panel.shape[0] * run.dt)


def reversals_near_obstacles(run: RunTrace) -> np.ndarray:
    """ω reversals (:func:`omega_reversals`' sign changes, each at the sample that reverses)
    on the moves that start near obstacles, per metre those moves travel, the distance floored
    at ``near_floor`` [1/m] (:meth:`RunTrace.per_metre_near`; NaN if never near)."""
    reversed_at = _reversals(run.panel["omega"], run.settings.omega_deadband)
    return run.per_metre_near(reversed_at[1:])


def turning_near_obstacles(run: RunTrace) -> np.ndarray:
    """Σ |wrap(θ_{k+1} − θ_k)| over the moves that start near obstacles, per metre they travel,
    the distance floored at ``near_floor`` [rad/m] (NaN if never near)."""
    return run.per_metre_near(np.abs(_wrap(np.diff(run.panel["theta"], axis=0))))


def heading_change_near_obstacles(run: RunTrace) -> np.ndarray:
    """mean |wrap(θ_k − θ_{k−1})| [rad per step] over the steps that start with d_obs < r_obs
    (NaN for a controller that logs no ``d_obs``)."""
    return _heading_change_near_obstacles(run.panel, float(run.geometry["r_obs"]))


def passed_gates(run: RunTrace) -> np.ndarray:
    """The robot's path (its positions joined step by step) crosses every segment of
    ``gates`` (e.g. the gap between two posts); NaN without gates."""
    return np.full(len(run.robots), np.nan) if run.gates is None else run.gates


def success(run: RunTrace) -> np.ndarray:
    """Arrived (:func:`arrival_time`), never in contact and through every gate."""
    arrived, _ = run.arrival
    through = True if run.gates is None else run.gates
    return arrived & (run.contact_steps == 0) & through


def arrival_time(run: RunTrace) -> np.ndarray:
    """First t ≤ reference_end_time + success_grace with |p_R − final target| ≤
    success_tolerance [s], the final target the robot's target at reference_end_time (NaN if
    never, or if the trace ends earlier)."""
    arrived, when = run.arrival
    return np.where(arrived, when, np.nan)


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
