"""Unicycle kinematics against closed-form straight-line and circular motion."""

import math

import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from fpfm_cli.sim.unicycle import integrate, saturate, wrap_angle

finite = st.floats(-10, 10, allow_nan=False)


@given(x=finite, y=finite, th=st.floats(-math.pi, math.pi), v=st.floats(-0.3, 0.3))
def test_straight_line_is_closed_form(x, y, th, v):
    out = integrate(np.array([[x, y, th]]), np.array([v]), np.array([0.0]), 0.5)[0]
    assert np.allclose(
        out[:2], [x + v * 0.5 * math.cos(th), y + v * 0.5 * math.sin(th)], atol=1e-12
    )
    assert math.isclose(out[2], wrap_angle(th), abs_tol=1e-12)


@given(v=st.floats(0.01, 0.22), omega=st.floats(0.05, 2.84), steps=st.integers(1, 200))
def test_constant_command_stays_on_its_circle(v, omega, steps):
    """Any number of exact steps keeps the robot on the circle of radius v / omega."""
    pose = np.array([[1.0, -2.0, 0.3]])
    centre = pose[0, :2] + v / omega * np.array([-math.sin(0.3), math.cos(0.3)])
    for _ in range(steps):
        pose = integrate(pose, np.array([v]), np.array([omega]), 0.1)
    assert math.isclose(np.hypot(*(pose[0, :2] - centre)), v / omega, rel_tol=1e-9)
    expected = wrap_angle(0.3 + omega * 0.1 * steps)
    assert math.isclose(math.cos(pose[0, 2]), math.cos(expected), abs_tol=1e-9)
    assert math.isclose(math.sin(pose[0, 2]), math.sin(expected), abs_tol=1e-9)


def test_quarter_circle():
    """v = 0.1, omega = pi/2 for 1 s from the origin facing +x ends at (r, r) facing +y."""
    r = 0.1 / (math.pi / 2)
    out = integrate(np.zeros((1, 3)), np.array([0.1]), np.array([math.pi / 2]), 1.0)[0]
    assert np.allclose(out, [r, r, math.pi / 2], atol=1e-12)


def test_saturation_to_burger_limits():
    v, w = saturate(np.array([0.5, -0.5, 0.1]), np.array([5.0, -5.0, 1.0]), 0.22, 2.84)
    assert v.tolist() == [0.22, -0.22, 0.1]
    assert w.tolist() == [2.84, -2.84, 1.0]


def test_batched_rows_are_independent():
    poses = np.array([[0.0, 0.0, 0.0], [1.0, 1.0, 1.0]])
    both = integrate(poses, np.array([0.1, 0.2]), np.array([0.0, 1.0]), 0.1)
    second = integrate(poses[1:], np.array([0.2]), np.array([1.0]), 0.1)
    assert np.array_equal(both[1:], second)


@given(v=st.floats(0, 0.22), omega=st.floats(-2.84, 2.84))
def test_wheel_limits_keep_the_curvature(v, omega):
    """Both wheels of a TurtleBot3 (L = 0.16 m) stay within 0.22 m/s; v/omega is unchanged."""
    sv, so = saturate(np.array([v]), np.array([omega]), 0.22, 2.84, 0.160)
    assert abs(sv[0]) + abs(so[0]) * 0.08 <= 0.22 + 1e-12
    assert math.isclose(sv[0] * omega, so[0] * v, abs_tol=1e-12)
    if v + abs(omega) * 0.08 <= 0.22:
        assert (sv[0], so[0]) == (v, omega)
