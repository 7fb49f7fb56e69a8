"""The forces of Eqs. (1)-(3) against hand-computed values, both branches each."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fpfm_cli.control.controller import to_velocity
from fpfm_cli.control.forces import formation_force, obstacle_force, repulsion, target_force


def test_eq1_inside_tracking_range_is_linear():
    f = target_force(np.array([[0.1, 0.0]]), np.array([[0.0, 0.0]]), r_tar=0.3, eps=1e-3)
    assert np.allclose(f, [[-0.1 / 0.3, 0.0]])


def test_eq1_outside_tracking_range_is_unit():
    f = target_force(np.array([[3.0, 4.0]]), np.array([[0.0, 0.0]]), r_tar=0.3, eps=1e-3)
    assert np.allclose(f, [[-0.6, -0.8]])


def test_eq2_hand_computed():
    """d = 0.1, r_O = 0.3: (1/0.01)(10 - 10/3) - (0.1 - 0.3) = 666.67 + 0.2."""
    assert math.isclose(repulsion(0.1, 0.3, 1e-3), 100 * (10 - 10 / 3) + 0.2)
    f = obstacle_force(
        1, np.array([0]), np.array([0.2]), np.array([[0.0, 1.0]]), r_obs=0.3, eps=1e-3, clip=1e9
    )
    assert np.allclose(f, [[0.0, 25 * (5 - 10 / 3) + 0.1]])


def test_eq2_zero_beyond_detecting_range_and_summed_per_robot():
    f = obstacle_force(
        2, np.array([0, 0, 1]), np.array([0.35, 0.2, 0.2]),
        np.array([[1.0, 0.0], [1.0, 0.0], [0.0, -1.0]]), r_obs=0.3, eps=1e-3, clip=1e9,
    )  # fmt: skip
    m = 25 * (5 - 10 / 3) + 0.1
    assert np.allclose(f, [[m, 0.0], [0.0, -m]])


def _pair_force(d, r_form, blend=0.0):
    pos = np.array([[0.0, 0.0], [d, 0.0]])
    view = np.broadcast_to(pos, (2, 2, 2))
    return formation_force(pos, view, np.array([[0, 1, r_form]]), 1e-3, 1e9, blend)


def test_eq3_repulsive_inside_formation_range():
    """d = 0.25 < r_F = 0.5: robot 0 is pushed away from robot 1 (towards -x)."""
    f = _pair_force(0.25, 0.5)
    m = (1 / 0.25**2) * (1 / 0.25 - 2.0) - (0.25 - 0.5)
    assert np.allclose(f, [[-m, 0.0], [m, 0.0]])


def test_eq3_unit_attraction_outside_formation_range():
    f = _pair_force(0.8, 0.5)
    assert np.allclose(f, [[1.0, 0.0], [-1.0, 0.0]])


def test_eq3_blend_is_continuous_at_formation_range():
    assert np.allclose(_pair_force(0.5 + 1e-9, 0.5, blend=0.1), 0.0, atol=1e-6)
    assert np.allclose(_pair_force(0.55, 0.5, blend=0.1), [[0.5, 0.0], [-0.5, 0.0]])
    assert np.allclose(_pair_force(0.7, 0.5, blend=0.1), [[1.0, 0.0], [-1.0, 0.0]])


def test_each_robot_uses_its_own_view():
    """Robot 0 received an old position of robot 1; robot 1 sees robot 0 where it is."""
    pos = np.array([[0.0, 0.0], [1.0, 0.0]])
    view = np.array([[[0.0, 0.0], [0.0, 2.0]], [[0.0, 0.0], [1.0, 0.0]]])
    f = formation_force(pos, view, np.array([[0, 1, 0.5]]), 1e-3, 1e9)
    assert np.allclose(f, [[0.0, 1.0], [-1.0, 0.0]])


@given(d=st.floats(0.0, 10.0), r=st.floats(0.05, 2.0))
def test_forces_are_finite_and_clipped(d, r):
    f = obstacle_force(1, np.array([0]), np.array([d]), np.array([[1.0, 0.0]]), r, 1e-3, 50.0)
    assert np.all(np.isfinite(f)) and np.hypot(*f[0]) <= 50.0 + 1e-9
    assert np.all(np.isfinite(_pair_force(d, r)))


def test_pairs_must_name_robots_of_the_team():
    """1-based pairs (as in geometry_record) are an error, not a write past the array."""
    pos = np.zeros((3, 2))
    view = np.broadcast_to(pos, (3, 3, 2)).copy()
    with pytest.raises(ValueError, match="0-based"):
        formation_force(pos, view, np.array([[1.0, 3.0, 0.5]]), 1e-3, 50.0)
    with pytest.raises(ValueError, match="out of range"):
        obstacle_force(2, np.array([2]), np.array([0.2]), np.array([[1.0, 0.0]]), 0.3, 1e-3, 50.0)


def test_u_to_velocity_closed_form_and_nan_stays_nan():
    """u at 30 deg off the heading: omega = k_omega e, v = min(k_v |u|, v_max) cos e; a NaN u
    gives a NaN speed (it shows in the trace), not full speed."""
    e = math.radians(30)
    u = np.array([[0.05 * math.cos(e), 0.05 * math.sin(e)], [np.nan, 0.1]])
    v, omega = to_velocity(u, np.zeros(2), 2.0, 3.0, 0.22, 2.84)
    assert math.isclose(omega[0], 3.0 * e) and math.isclose(v[0], 0.1 * math.cos(e))
    assert np.isnan(v[1])


def test_velocity_of_a_row_does_not_depend_on_the_batch():
    rng = np.random.default_rng(4)
    u, theta = rng.normal(size=(500, 2)), rng.uniform(-4, 4, 500)
    v, omega = to_velocity(u, theta, 2.0, 3.0, 0.22, 2.84)
    for i in (0, 7, 499):
        vi, oi = to_velocity(u[i : i + 1].copy(), theta[i : i + 1].copy(), 2.0, 3.0, 0.22, 2.84)
        assert vi[0] == v[i] and oi[0] == omega[i]
