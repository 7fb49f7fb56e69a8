"""The contact model (fpfm_cli.sim.contact): bodies stop at contact and slide along it."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fpfm_cli.config.outline import box_polygon
from fpfm_cli.sim.contact import CONTACT_GAP, in_contact, resolve_contacts
from fpfm_cli.sim.geometry import Shapes, distance_to_shapes
from fpfm_cli.sim.unicycle import integrate

R = 0.105
TOLERANCE = 1e-4  # m


def step(shapes: Shapes, pose: np.ndarray, v: float, omega: float = 0.0) -> np.ndarray:
    """One 0.1 s step of every robot at (v, omega), contacts resolved."""
    n = len(pose)
    moved = integrate(pose, np.full(n, v), np.full(n, omega), 0.1)
    return resolve_contacts(pose, moved, R, shapes.circles, shapes.segments)


def test_a_robot_driving_into_a_post_stops_at_contact() -> None:
    shapes = Shapes.build(circles=[(1.0, 0.0, 0.15)])
    pose = np.array([[0.0, 0.0, 0.0]])
    for _ in range(100):
        pose = step(shapes, pose, 0.22)
    assert pose[0, 0] == pytest.approx(1.0 - 0.15 - R, abs=1e-12)  # touching, head-on
    clear = distance_to_shapes(pose[:, :2], shapes) - R
    assert in_contact(pose, clear, R)[0]


def test_a_slanted_approach_keeps_the_tangential_component() -> None:
    # a wall y = 0 (box below it); heading 30 deg down into it: x keeps moving at v cos 30
    shapes = Shapes.build(polygons=[box_polygon((0.0, -0.5), (10.0, 1.0))])
    start = np.array([[0.0, R, -math.pi / 6]])
    pose = step(shapes, start, 0.2)
    assert pose[0, 1] == pytest.approx(R, abs=1e-12)  # no motion into the wall
    assert pose[0, 0] == pytest.approx(0.02 * math.cos(math.pi / 6), abs=1e-12)
    assert pose[0, 2] == pytest.approx(start[0, 2], abs=1e-15)  # the heading is free


def test_two_robots_head_on_stop_one_body_apart() -> None:
    pose = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, math.pi]])
    for _ in range(60):
        pose = step(Shapes.build(), pose, 0.22)
    assert math.dist(pose[0, :2], pose[1, :2]) == pytest.approx(2 * R, abs=1e-12)
    assert in_contact(pose, np.full(2, np.inf), R).all()


def test_a_robot_moving_away_from_contact_is_free() -> None:
    shapes = Shapes.build(circles=[(1.0, 0.0, 0.15)])
    pose = np.array([[1.0 - 0.15 - R, 0.0, math.pi]])
    assert step(shapes, pose, 0.2)[0, 0] == pytest.approx(pose[0, 0] - 0.02, abs=1e-12)


def test_without_contact_nothing_is_flagged_far_away() -> None:
    pose = np.array([[0.0, 0.0, 0.0], [2 * R + 2 * CONTACT_GAP, 0.0, 0.0]])
    assert not in_contact(pose, np.full(2, 1.0), R).any()


@settings(max_examples=100, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    omega=st.floats(-2.0, 2.0),
)
def test_no_body_ever_overlaps_another(seed: int, omega: float) -> None:
    # five robots driving and turning among posts and a box: after every step every body is
    # clear of every other and of the obstacles (distance_to_shapes, an independent distance),
    # up to 0.1 mm where a body is jammed between an obstacle and another body
    rng = np.random.default_rng(seed)
    shapes = Shapes.build(
        circles=[(0.6, 0.1, 0.15), (-0.4, -0.5, 0.1)],
        polygons=[box_polygon((0.0, 0.9), (1.2, 0.3), 0.3)],
    )
    pose = np.array(
        [[-0.9, 0.0, 0.0], [-0.6, 0.3, 0.5], [-0.6, -0.3, -0.5], [0.0, -0.1, 2.0], [0.3, 0.4, -2.5]]
    )
    for _ in range(80):
        pose = step(shapes, pose, 0.22, omega + rng.uniform(-1, 1))
        clear = distance_to_shapes(pose[:, :2], shapes) - R
        assert clear.min() >= -TOLERANCE
        d = np.hypot(*(pose[:, None, :2] - pose[None, :, :2]).transpose(2, 0, 1))
        assert (d[np.triu_indices(5, 1)] >= 2 * R - TOLERANCE).all()


def test_free_moves_are_the_unicycles_bit_for_bit() -> None:
    pose = np.array([[0.0, 0.0, 0.3], [1.0, 0.5, 2.0]])
    moved = integrate(pose, np.array([0.2, 0.1]), np.array([0.7, -1.3]), 0.1)
    shapes = Shapes.build(circles=[(3.0, 3.0, 0.2)])
    out = resolve_contacts(pose, moved, R, shapes.circles, shapes.segments)
    assert np.array_equal(out, moved)
