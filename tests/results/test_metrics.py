"""Metrics on synthetic traces with known answers (Section 5.1 definitions, fpfm_cli.analysis)."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from pydantic import ValidationError

from fpfm_cli.analysis import tables
from fpfm_cli.analysis.paper_values import load_paper_reference
from fpfm_cli.results.metrics import (
    MetricSettings,
    accuracy,
    error_series,
    formation_timeline,
    pairwise_distances,
)
from fpfm_cli.results.statistics import robot_keys, robot_statistics
from fpfm_cli.results.trace import COLUMNS as TRACE_COLUMNS

DT = 0.1
TRIANGLE = [[1, 2, 0.5], [1, 3, 0.5], [2, 3, 0.5]]


def geometry(**changes: object) -> dict:
    """A summary.json ``geometry`` section for synthetic traces."""
    base = {
        "dt": DT,
        "duration": 20.0,
        "robot_radius": 0.105,
        "n_robots": 3,
        "path_length": 5.0,
        "reference_end_time": 10.0,
        "r_form": 0.5,
        "r_obs": 0.3,
        "r_tar": 0.3,
        "formation_pairs": TRIANGLE,
        "reference_polyline": [[0.0, 0.0], [5.0, 0.0]],
        "obstacles": {"circles": [], "polygons": [], "segments": []},
    }
    return base | changes


def make_trace(x: np.ndarray, y: np.ndarray, **columns: np.ndarray | float) -> pd.DataFrame:
    """A trace from (steps, robots) arrays; unspecified columns get harmless defaults
    (target on the robot, moving at 0.1 m/s, nothing seen, no collision)."""
    x, y = np.atleast_2d(np.asarray(x, dtype=float)), np.atleast_2d(np.asarray(y, dtype=float))
    steps, n = x.shape
    defaults = {
        "t": np.arange(steps)[:, None] * DT,
        "robot": np.arange(1, n + 1),
        "x": x,
        "y": y,
        "theta": 0.0,
        "v": 0.1,
        "omega": 0.0,
        "target_x": x,
        "target_y": y,
        "d_tar": 0.0,
        "d_obs": np.inf,
        "d_neb1": 0.5,
        "d_neb2": 0.5,
        "k_tar": 0.45,
        "k_obs": 0.11,
        "k_form": 0.11,
        "clearance": 1.0,
        "collided": 0,
    }
    data = {
        name: np.broadcast_to(columns.get(name, value), (steps, n)).ravel()
        for name, value in defaults.items()
    }
    return pd.DataFrame(data)[list(TRACE_COLUMNS)]


def column(values: list[float]) -> np.ndarray:
    """One robot's series as a (steps, 1) array."""
    return np.asarray(values, dtype=float)[:, None]


def stats_of(trace: pd.DataFrame, geo: dict | None = None, **settings_: float) -> list[dict]:
    return robot_statistics(trace, geo or geometry(), MetricSettings(**settings_))


def single(steps: int, **columns: np.ndarray | float) -> dict:
    """Statistics of one robot at the origin (no formation neighbours)."""
    trace = make_trace(np.zeros((steps, 1)), np.zeros((steps, 1)), **columns)
    return stats_of(trace, geometry(formation_pairs=[], n_robots=1))[0]


def triangle(side: np.ndarray | float, steps: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """Equilateral triangle of the given side(s) per step, R1 at the origin."""
    s = np.broadcast_to(np.asarray(side, dtype=float), (steps,))[:, None]
    unit_x, unit_y = np.array([0.0, 1.0, 0.5]), np.array([0.0, 0.0, math.sqrt(3) / 2])
    return s * unit_x, s * unit_y


# --- tracking error, accuracy, keys ---------------------------------------------------------


def test_keys_types_and_tracking_error() -> None:
    x = np.linspace(0.0, 1.0, 50)[:, None]
    offset = np.linspace(0.7, 0.1, 50)[:, None]  # E_t from 0.7 m down to 0.1 m
    row = stats_of(make_trace(x, 0 * x, target_x=x + offset), geometry(formation_pairs=[]))[0]
    assert tuple(row) == robot_keys()
    assert row["max_E_t"] == pytest.approx(0.7)
    assert row["avg_E_t"] == pytest.approx(0.4)
    assert row["accuracy_t"] == pytest.approx(100 * (1 - 0.4 / 5.0))
    assert row["min_E_f"] is None and row["accuracy_f"] is None
    assert row["min_robot_distance"] is None and row["dheading_near_obstacles"] is None
    assert all(isinstance(v, float) for k, v in row.items() if k in ("max_E_t", "stuck_time"))
    assert isinstance(row["collided"], bool) and isinstance(row["collision_steps"], int)


def test_accuracy_reproduces_paper_percentages() -> None:
    paper = load_paper_reference()["experiments"]["narrow_passage"]
    length = paper["path_length"]
    acc_t = tables.accuracy_over_runs(paper["table1"], length)
    acc_f = tables.accuracy_over_runs(paper["table2"], length)
    assert acc_t["accuracy_t"].round(1).tolist() == [97.9, 98.3, 97.8]
    assert acc_f["accuracy_f"].round(1).tolist() == [99.5, 99.4, 99.2]
    assert acc_t["accuracy_t"].round(1).tolist() == paper["accuracy"]["accuracy_t"].tolist()
    assert acc_f["accuracy_f"].round(1).tolist() == paper["accuracy"]["accuracy_f"].tolist()
    assert round(acc_t["accuracy_t"].mean()) == paper["overall"]["accuracy_t"]
    assert round(acc_f["accuracy_f"].mean(), 1) == paper["overall"]["accuracy_f"]


@given(st.floats(0, 10), st.floats(0, 10), st.floats(0.5, 50))
def test_accuracy_decreases_as_error_grows(e1: float, e2: float, length: float) -> None:
    low, high = sorted((e1, e2))
    assert accuracy(low, length) >= accuracy(high, length)
    assert accuracy(0.0, length) == 100.0


# --- formation error ------------------------------------------------------------------------


def test_formation_error_of_perfect_and_scaled_triangle() -> None:
    for side, expected in ((0.5, 0.0), (0.6, 0.1), (0.35, 0.15)):
        for row in stats_of(make_trace(*triangle(side))):
            assert row["min_E_f"] == pytest.approx(expected)
            assert row["avg_E_f"] == pytest.approx(expected)
            assert row["accuracy_f"] == pytest.approx(100 * (1 - expected / 5.0))
            assert row["min_robot_distance"] == pytest.approx(side)


@pytest.mark.parametrize(
    ("definition", "expected"),
    [  # d12 = 0.6, d13 = d23 = 0.5: deviations e12 = 0.1, e13 = e23 = 0
        ("mean", [0.05, 0.05, 0.0]),
        ("sum", [0.1, 0.1, 0.0]),
        ("max", [0.1, 0.1, 0.0]),
        ("nearest", [0.0, 0.0, 0.0]),  # R1's and R2's nearest is R3 (0.5 < 0.6)
        ("assigned", [0.1, 0.0, 0.0]),  # R1->R2, R2->R3, R3->R1
    ],
)
def test_formation_error_definitions(definition: str, expected: list[float]) -> None:
    x, y = np.tile([0.0, 0.6, 0.3], (5, 1)), np.tile([0.0, 0.0, 0.4], (5, 1))
    trace = make_trace(x, y)
    e_f = [row["avg_E_f"] for row in stats_of(trace, formation_error=definition)]
    assert e_f == pytest.approx(expected)
    series = error_series(trace, geometry(), definition)
    assert list(series.columns) == ["t", "robot", "E_t", "E_f"]
    assert series["E_f"].to_numpy()[:3] == pytest.approx(expected)
    pairs = pairwise_distances(trace)
    assert pairs["pair"].tolist()[:3] == ["R1-R2", "R1-R3", "R2-R3"]
    assert pairs["distance"].to_numpy()[:3] == pytest.approx([0.6, 0.5, 0.5])


def test_nearest_formation_error_follows_the_nearest_neighbour() -> None:
    # R3 moves from R1's side (d13 = 0.3) to far away (d13 = 1.2): R1's nearest switches to R2
    x = np.array([[0.0, 0.55, 0.0], [0.0, 0.55, 0.0]])
    y = np.array([[0.0, 0.0, 0.3], [0.0, 0.0, 1.2]])
    series = error_series(make_trace(x, y), geometry(), "nearest")["E_f"].to_numpy()
    d23 = [math.hypot(0.55, 0.3), math.hypot(0.55, 1.2)]
    assert series[:3] == pytest.approx([0.2, 0.05, 0.2])
    assert series[3:] == pytest.approx([0.05, 0.05, abs(min(1.2, d23[1]) - 0.5)])


def test_shuffled_rows_give_the_same_statistics() -> None:
    trace = make_trace(*triangle(np.linspace(0.4, 0.6, 30), steps=30))
    shuffled = trace.sample(frac=1.0, random_state=3)
    assert stats_of(shuffled) == stats_of(trace)


def test_malformed_trace_is_rejected() -> None:
    trace = make_trace(*triangle(0.5))
    with pytest.raises(ValueError, match="one row per robot per step"):
        stats_of(trace.drop(index=4))
    with pytest.raises(ValueError, match="no rows"):
        stats_of(trace.iloc[:0])


# --- safety ---------------------------------------------------------------------------------


def test_clearance_collisions_and_robot_distance() -> None:
    x = np.column_stack([np.zeros(20), np.linspace(1.0, 0.15, 20)])
    clearance = np.column_stack([np.linspace(0.5, -0.01, 20), np.full(20, 0.3)])
    collided = np.zeros((20, 2), dtype=int)
    collided[-3:, 0] = 1
    rows = stats_of(
        make_trace(x, 0 * x, clearance=clearance, collided=collided),
        geometry(formation_pairs=[[1, 2, 0.5]]),
    )
    assert [r["min_clearance"] for r in rows] == pytest.approx([-0.01, 0.3])
    assert [r["collision_steps"] for r in rows] == [3, 0]
    assert [r["collided"] for r in rows] == [True, False]
    assert [r["min_robot_distance"] for r in rows] == pytest.approx([0.15, 0.15])


def test_unbounded_clearance_is_none() -> None:
    assert single(5, clearance=np.inf)["min_clearance"] is None


# --- stuck ----------------------------------------------------------------------------------


def test_standing_still_far_from_target_is_stuck() -> None:
    row = single(100, target_x=1.0, v=0.0)  # 100 steps of 0.1 s = 10 s
    assert row["stuck_time"] == pytest.approx(10.0)
    assert row["longest_stuck"] == pytest.approx(10.0)


def moving(v: list[float] | np.ndarray, target_x: float = 10.0) -> dict:
    """One robot driving along x at speeds ``v`` (positions integrate v), far from its target."""
    v = np.asarray(v, dtype=float)
    x = np.concatenate([[0.0], np.cumsum(v[:-1]) * DT])[:, None]
    trace = make_trace(x, np.zeros_like(x), v=v[:, None], target_x=target_x)
    return stats_of(trace, geometry(formation_pairs=[], n_robots=1))[0]


# After a stop, the net-displacement test releases a robot once it has moved stuck_speed x
# stuck_window (0.02 m/s x 2 s = 4 cm) within the window: at 0.1 m/s that is 0.4 s of
# driving, plus one step because a trace's position lags its v by one step. So an episode
# of T s standing still is counted as between T and T + 0.5 s.
EXIT_LAG = 0.04 / 0.1 + DT


def test_two_stuck_episodes() -> None:
    v = np.full(200, 0.1)
    v[0:20] = 0.0  # 2 s
    v[100:130] = 0.0  # 3 s
    row = moving(v)
    assert 3.0 <= row["longest_stuck"] <= 3.0 + EXIT_LAG + 1e-9
    assert 5.0 <= row["stuck_time"] <= 5.0 + 2 * EXIT_LAG + 1e-9


def test_jittering_in_place_is_stuck() -> None:
    """|v| = 0.1 m/s back and forth over 1 cm for 10 s: it goes nowhere."""
    x = (0.01 * (np.arange(100) % 2))[:, None]
    trace = make_trace(x, np.zeros_like(x), v=0.1, target_x=10.0)
    row = stats_of(trace, geometry(formation_pairs=[], n_robots=1))[0]
    # Only the first 0.5 s can escape: 1 cm over k < 5 steps of history is >= 0.02 m/s.
    assert 10.0 - 0.5 - 1e-9 <= row["stuck_time"] <= 10.0


def test_near_target_or_moving_is_not_stuck() -> None:
    assert single(50, target_x=0.2, v=0.0)["stuck_time"] == 0.0  # E_t below stuck_e_t
    assert moving(np.full(100, 0.05))["stuck_time"] == 0.0  # slow but steady


@settings(max_examples=60, deadline=None)
@given(st.lists(st.booleans(), min_size=1, max_size=80))
def test_stuck_time_bounds(stuck: list[bool]) -> None:
    row = moving(np.where(stuck, 0.0, 0.1))
    assert row["longest_stuck"] <= row["stuck_time"] + 1e-12 <= len(stuck) * DT + 1e-9
    assert row["stuck_time"] >= sum(stuck) * DT - 1e-9  # every standing step is stuck


# --- oscillation ----------------------------------------------------------------------------


def test_omega_reversals_skip_the_deadband() -> None:
    # out of the 0.05 deadband: 0.3, -0.4, -0.2, 0.5, 0.5, -0.1 -> 3 sign changes in 1 s;
    # counting the in-deadband 0.01 -> -0.02 and -0.1 -> 0.04 would give more.
    w1 = [0.3, 0.01, -0.02, -0.4, 0.04, -0.2, 0.5, 0.5, 0.0, -0.1]
    w2 = [0.3] * 10  # robot 2 never reverses; its first sample follows robot 1's last
    x = np.zeros((10, 2))
    rows = stats_of(make_trace(x, x, omega=np.column_stack([w1, w2])), geometry(formation_pairs=[]))
    assert [r["omega_reversals_per_s"] for r in rows] == pytest.approx([3.0, 0.0])


def _reference_reversals(omega: list[float], deadband: float) -> int:
    signs = [math.copysign(1, w) for w in omega if abs(w) > deadband]
    return sum(a != b for a, b in itertools.pairwise(signs))


@settings(max_examples=60, deadline=None)
@given(st.lists(st.floats(-1, 1), min_size=1, max_size=60))
def test_omega_reversals_match_a_plain_loop(omega: list[float]) -> None:
    row = single(len(omega), omega=column(omega))
    expected = _reference_reversals(omega, 0.05) / (len(omega) * DT)
    assert row["omega_reversals_per_s"] == pytest.approx(expected)


def test_heading_change_near_obstacles_is_wrapped() -> None:
    theta = np.concatenate(
        [
            np.tile([math.pi - 0.05, -math.pi + 0.05], 6)[:11],
            -math.pi + 0.05 + 0.3 * np.arange(1, 10),
        ]
    )
    d_obs = np.where(np.arange(20) < 10, 0.2, np.inf)  # steps 1..10 start near an obstacle
    row = single(20, theta=column(theta), d_obs=column(d_obs))
    assert row["dheading_near_obstacles"] == pytest.approx(0.1)
    assert single(20, theta=column(theta))["dheading_near_obstacles"] is None


# --- oscillation near obstacles, per metre ------------------------------------------------


def _weave(steps: int, flip: int, speed: float, near_steps: int) -> dict[str, np.ndarray]:
    """One robot along x at ``speed`` whose ω = ±0.5 rad/s flips sign every ``flip`` steps, θ
    its integral, near an obstacle (d_obs = 0.2 m < r_obs) for the first ``near_steps``."""
    k = np.arange(steps)
    omega = np.where((k // flip) % 2 == 0, 0.5, -0.5)
    theta = np.concatenate([[0.0], np.cumsum(omega[:-1] * DT)])
    d_obs = np.where(k < near_steps, 0.2, np.inf)
    return {"x": speed * DT * k, "omega": omega, "theta": theta, "d_obs": d_obs}


def _robot_rates(series: dict[str, np.ndarray], **settings_: object) -> dict:
    x = column(series["x"])
    trace = make_trace(
        x, 0 * x, **{k: column(v) for k, v in series.items() if k != "x"}, target_x=x
    )
    return stats_of(trace, geometry(formation_pairs=[], n_robots=1), **settings_)[0]


def test_a_weaving_robot_reverses_per_metre_as_counted() -> None:
    # the moves 0..49 start near: 0.5 m travelled, the reversals at samples 5, 10, ..., 50
    # (10) and Σ|Δθ| = 50 × 0.5 rad/s × 0.1 s = 2.5 rad
    row = _robot_rates(_weave(100, 5, 0.1, near_steps=50))
    assert row["reversals_near_per_m"] == pytest.approx(10 / 0.5)
    assert row["turning_near_per_m"] == pytest.approx(2.5 / 0.5)
    everywhere = _robot_rates(_weave(100, 5, 0.1, near_steps=100))  # 19 over 0.99 m
    assert everywhere["reversals_near_per_m"] == pytest.approx(19 / 0.99)
    assert everywhere["turning_near_per_m"] == pytest.approx(99 * 0.05 / 0.99)


def test_a_stalled_robot_is_not_calm_near_obstacles() -> None:
    # ω chatters (flips every 2 steps: 49 reversals) while it does not move: its reversals
    # count over the 0.1 m floor, not over 0 m, and it scores far worse than a robot that
    # weaves the same way while passing at 0.1 m/s (49 over 0.99 m)
    stalled = _robot_rates(_weave(100, 2, 0.0, near_steps=100))
    passing = _robot_rates(_weave(100, 2, 0.1, near_steps=100))
    assert stalled["reversals_near_per_m"] == pytest.approx(49 / 0.1)
    assert stalled["turning_near_per_m"] == pytest.approx(99 * 0.05 / 0.1)
    assert passing["reversals_near_per_m"] == pytest.approx(49 / 0.99)
    floored = _robot_rates(_weave(100, 2, 0.0, near_steps=100), near_floor=0.5)
    assert floored["reversals_near_per_m"] == pytest.approx(49 / 0.5)
    # per second the two are the same: the whole-run rate cannot tell them apart
    assert stalled["omega_reversals_per_s"] == passing["omega_reversals_per_s"]


def test_never_near_leaves_the_rates_undefined() -> None:
    row = _robot_rates(_weave(100, 5, 0.1, near_steps=0))
    assert row["reversals_near_per_m"] is None and row["turning_near_per_m"] is None


def test_a_near_region_replaces_d_obs() -> None:
    # no obstacle seen; the region x < 0.495 holds the moves 0..49 (x_49 = 0.49 m)
    series = _weave(100, 5, 0.1, near_steps=0)
    region = [(-1.0, -1.0), (0.495, -1.0), (0.495, 1.0), (-1.0, 1.0)]
    row = _robot_rates(series, near_region=region)
    assert row["reversals_near_per_m"] == pytest.approx(10 / 0.5)
    assert row["turning_near_per_m"] == pytest.approx(2.5 / 0.5)


def test_inside_a_region_agrees_with_shapely() -> None:
    shapely = pytest.importorskip("shapely")
    from fpfm_cli.results.metrics import _inside

    region = [(0.0, 0.0), (2.0, 0.0), (2.0, 2.0), (1.0, 0.7), (0.0, 2.0)]  # not convex
    points = np.random.default_rng(23).uniform(-0.5, 2.5, (2000, 2))
    polygon = shapely.Polygon(region)
    expected = shapely.contains_xy(polygon, points[:, 0], points[:, 1])
    assert (_inside(points[:, 0], points[:, 1], region) == expected).all()


@pytest.mark.parametrize("points", [[(0, 0), (1, 1)], [(0, 0)]])
def test_a_near_region_needs_three_points(points: list) -> None:
    with pytest.raises(ValidationError):
        MetricSettings(near_region=points)


# --- the averaging window -------------------------------------------------------------------


def test_the_window_path_end_stops_at_the_reference_end_time() -> None:
    # E_t = 0.1 m until the reference reaches its end at t = 10 s (steps 0..100), 0 after
    # (steps 101..199); the triangle's sides are 0.6 m (E_f 0.1 m) then 0.5 m
    steps = 200
    t = np.arange(steps) * DT
    e = np.where(t <= 10.0 + 1e-9, 0.1, 0.0)
    x, y = triangle(0.5 + e, steps)
    trace = make_trace(x, y, target_x=x + e[:, None])
    whole = stats_of(trace)[0]
    to_end = stats_of(trace, window="path_end")[0]
    assert whole["avg_E_t"] == pytest.approx(0.1 * 101 / 200)
    assert to_end["avg_E_t"] == pytest.approx(0.1)
    assert to_end["min_E_f"] == pytest.approx(0.1) and whole["min_E_f"] == pytest.approx(0.0)
    assert to_end["accuracy_t"] == pytest.approx(100 * (1 - 0.1 / 5.0))
    assert to_end["max_E_t"] == whole["max_E_t"]
    # a trace that stops before the reference's end: every step
    short = stats_of(trace.iloc[: 3 * 50], window="path_end")[0]
    assert short["avg_E_t"] == pytest.approx(0.1)


# --- success --------------------------------------------------------------------------------


def _approach(speed: float, steps: int = 200) -> pd.DataFrame:
    """The target moves at 0.05 m/s for ever; the robot heads for where it is at t = 10 s."""
    t = np.arange(steps) * DT
    x = np.minimum(speed * t + 0.002, 0.5)[:, None]
    return make_trace(x, 0 * x, target_x=(0.05 * t)[:, None])


def test_arrival_at_the_target_of_reference_end_time() -> None:
    geo = geometry(formation_pairs=[], n_robots=1, reference_end_time=10.0)
    row = robot_statistics(_approach(0.04), geo, MetricSettings(success_grace=5.0))[0]
    assert row["success"] is True
    assert row["arrival_time"] == pytest.approx(7.5)  # 0.5 - (0.04 t + 0.002) <= 0.2


def test_late_or_colliding_robot_does_not_succeed() -> None:
    geo = geometry(formation_pairs=[], n_robots=1, reference_end_time=10.0)
    late = robot_statistics(_approach(0.01), geo, MetricSettings(success_grace=5.0))[0]
    assert late["success"] is False and late["arrival_time"] is None
    trace = _approach(0.04)
    trace.loc[50, "collided"] = 1
    hit = robot_statistics(trace, geo, MetricSettings(success_grace=5.0))[0]
    assert hit["success"] is False and hit["arrival_time"] == pytest.approx(7.5)


# --- group facts ----------------------------------------------------------------------------


def test_formation_timeline_squeeze_and_regain() -> None:
    t = np.arange(60) * DT
    side = np.interp(t, [0, 2, 3, 4, 6], [0.5, 0.5, 0.3, 0.5, 0.5])
    facts = formation_timeline(make_trace(*triangle(side, 60)), geometry(), MetricSettings())
    assert facts["min_pair_distance"] == pytest.approx(0.3)
    assert facts["min_pair_t"] == pytest.approx(3.0)
    assert facts["min_pair"] == "R1-R2"
    assert facts["regained_t"] == pytest.approx(3.8)  # first side > 0.45 on the way back
    in_formation = np.abs(side - 0.5) < 0.05
    assert facts["fraction_in_formation"] == pytest.approx(in_formation.mean())
    assert facts["r_form_crossings"] == 0


def test_formation_timeline_not_regained_and_crossings() -> None:
    t = np.arange(40) * DT
    squeezed = formation_timeline(
        make_trace(*triangle(np.interp(t, [0, 2], [0.5, 0.3]), 40)), geometry(), MetricSettings()
    )
    assert squeezed["regained_t"] is None
    wobble = 0.5 + 0.1 * np.sin(2 * np.pi * 0.5 * t + 0.1)  # crosses r_form at t = 0.9, 1.9, 2.9
    facts = formation_timeline(make_trace(*triangle(wobble, 40)), geometry(), MetricSettings())
    assert facts["r_form_crossings"] == 3 * 3  # three crossings of each of three pairs


def test_formation_timeline_single_robot() -> None:
    trace = make_trace(np.zeros((5, 1)), np.zeros((5, 1)))
    facts = formation_timeline(trace, geometry(formation_pairs=[]), MetricSettings())
    assert facts["min_pair_distance"] is None and facts["regained_t"] is None


# --- settings and scale ---------------------------------------------------------------------


def test_metric_settings_are_documented_positive_and_closed() -> None:
    assert all(field.description for field in MetricSettings.model_fields.values())
    with pytest.raises(ValidationError):
        MetricSettings(stuck_speed=0.0)
    with pytest.raises(ValidationError):
        MetricSettings(unknown=1.0)


def test_hundred_robots() -> None:
    rng = np.random.default_rng(0)
    x = rng.uniform(0, 20, (400, 100))
    rows = stats_of(make_trace(x, rng.uniform(0, 20, x.shape)), geometry(formation_pairs=[]))
    assert len(rows) == 100 and all(r["min_robot_distance"] > 0 for r in rows)


def test_gates_count_only_paths_that_cross_the_segment() -> None:
    # R1 drives through y = 0 at x = 1 (inside the gate |y| <= 0.15), R2 at y = 0.4 (around it),
    # R3 stops short of x = 1
    x = np.column_stack([np.linspace(0, 2, 21), np.linspace(0, 2, 21), np.linspace(0, 0.9, 21)])
    y = np.tile([0.0, 0.4, 0.0], (21, 1))
    gate = [[[1.0, -0.15], [1.0, 0.15]]]
    rows = stats_of(make_trace(x, y), gates=gate)
    assert [row["passed_gates"] for row in rows] == [True, False, False]
    assert [row["passed_gates"] for row in stats_of(make_trace(x, y))] == [None] * 3
    ungated = [row["success"] for row in stats_of(make_trace(x, y))]
    gated = [row["success"] for row in rows]
    through = [True, False, False]
    assert gated == [ok and passed for ok, passed in zip(ungated, through, strict=True)]
