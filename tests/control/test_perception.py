"""Scan -> obstacles: grouping, per-beam model, REP 117 -inf beams, neighbour filtering."""

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from fpfm_cli.control.perception import group_minima, perceive

ANGLES = np.radians(np.arange(360.0))


def _perceive(scan, pose=(0.0, 0.0, 0.0), view=None, model="grouped", r_obs=0.3):
    pose = np.array([pose])
    view = pose[:, None, :2] if view is None else view
    return perceive(pose, pose, np.array([scan]), ANGLES, 0.12, view, model=model, jump=0.15,
                    reach=0.155, r_obs=r_obs)  # fmt: skip


def _wall_scan(distance=0.2):
    """A straight wall y = distance seen by beams 30..150 deg; nothing elsewhere."""
    scan = np.full(360, np.inf)
    a = ANGLES[30:151]
    scan[30:151] = distance / np.sin(a)
    return scan


def test_a_wall_is_one_obstacle_at_its_nearest_point():
    obs = _perceive(_wall_scan())
    assert len(obs.distance) == 1
    assert math.isclose(obs.distance[0], 0.2)
    assert np.allclose(obs.away[0], [0.0, -1.0])
    assert math.isclose(obs.d_obs[0], 0.2)


def test_a_held_scan_is_placed_where_it_was_taken():
    """The scan was taken 5 cm further from the wall and facing +x; the robot has since
    turned to face +y and moved: the wall is 5 cm nearer, still straight ahead in y."""
    scan_pose = np.array([[0.0, -0.05, 0.0]])
    pose = np.array([[0.0, 0.0, np.pi / 2]])
    scan = np.array([_wall_scan(0.25)])
    obs = perceive(pose, scan_pose, scan, ANGLES, 0.12, pose[:, None, :2], model="grouped",
                   jump=0.15, reach=0.155, r_obs=0.3)  # fmt: skip
    assert math.isclose(obs.d_obs[0], 0.2)
    assert math.isclose(obs.distance[0], 0.2) and np.allclose(obs.away[0], [0.0, -1.0])


def test_a_robot_that_moved_far_since_the_scan_still_sees_the_wall():
    """1 Hz scans: the robot drove 0.15 m towards a wall first seen 0.4 m away (> r_obs)."""
    scan_pose = np.array([[0.0, -0.15, np.pi / 2]])
    pose = np.array([[0.0, 0.0, np.pi / 2]])
    scan = np.array([np.roll(_wall_scan(0.4), -90)])  # the wall straight ahead of the robot
    obs = perceive(pose, scan_pose, scan, ANGLES, 0.12, pose[:, None, :2], model="grouped",
                   jump=0.15, reach=0.155, r_obs=0.3)  # fmt: skip
    assert len(obs.distance) == 1 and math.isclose(obs.distance[0], 0.25)
    assert np.allclose(obs.away[0], [0.0, -1.0])


def test_per_beam_counts_every_beam_inside_r_obs():
    scan = _wall_scan()
    obs = _perceive(scan, model="per_beam")
    assert len(obs.distance) == int((scan < 0.3).sum()) > 50


def test_group_wraps_around_beam_zero():
    scan = np.full(360, np.inf)
    scan[350:] = 0.25
    scan[:10] = 0.25
    scan[0] = 0.2
    robot, beam = group_minima(np.array([scan]), 0.15, np.array([np.inf]))
    assert robot.tolist() == [0] and beam.tolist() == [0]


def test_range_jump_splits_groups():
    scan = np.full(360, np.inf)
    scan[10:20] = 0.2
    scan[20:30] = 0.28  # 8 cm jump < 0.15: same object
    scan[40:50] = 0.25
    scan[50:60] = 0.9  # 65 cm jump: another object
    _, beam = group_minima(np.array([scan]), 0.15, np.array([np.inf]))
    assert sorted(beam.tolist()) == [10, 40, 50]


def test_ring_of_hits_is_one_obstacle():
    scan = np.full(360, 0.29)
    scan[123] = 0.28
    _, beam = group_minima(np.array([scan]), 0.15, np.array([np.inf]))
    assert beam.tolist() == [123]


def test_minus_inf_is_an_obstacle_at_range_min():
    scan = np.full(360, np.inf)
    scan[90] = -np.inf
    obs = _perceive(scan)
    assert obs.distance.tolist() == [0.12] and obs.d_obs[0] == 0.12


def test_nothing_seen_gives_inf_and_no_obstacles():
    obs = _perceive(np.full(360, np.inf))
    assert len(obs.distance) == 0 and obs.d_obs[0] == np.inf


def test_beams_on_a_known_neighbour_are_dropped():
    """Robot 1 broadcast at (0.5, 0) explains robot 0's hits around beam 0."""
    scan = np.full((2, 360), np.inf)
    scan[0, [358, 359, 0, 1, 2]] = 0.395
    pose = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0]])

    def d_obs(neighbour_at):
        view = np.array([[[0.0, 0.0], neighbour_at], [[0.0, 0.0], [0.5, 0.0]]])
        obs = perceive(pose, pose, scan, ANGLES, 0.12, view, model="grouped", jump=0.15,
                       reach=0.155, r_obs=0.5)  # fmt: skip
        return obs.d_obs[0]

    assert d_obs([0.5, 0.0]) == np.inf
    assert math.isclose(d_obs([0.5, 1.0]), 0.395)  # robot 1 is believed elsewhere: an obstacle


def test_rows_are_independent():
    """Robot 0's obstacles do not depend on robot 1's scan."""
    pose = np.array([[0.0, 0.0, 0.0], [5.0, 5.0, 0.0]])
    view = np.broadcast_to(pose[:, :2], (2, 2, 2)).copy()
    scans = np.stack([_wall_scan(), np.full(360, np.inf)])
    a = perceive(pose, pose, scans, ANGLES, 0.12, view, model="grouped", jump=0.15, reach=0.15,
                 r_obs=0.3)  # fmt: skip
    scans[1, :] = 0.15
    b = perceive(pose, pose, scans, ANGLES, 0.12, view, model="grouped", jump=0.15, reach=0.15,
                 r_obs=0.3)  # fmt: skip
    assert a.d_obs[0] == b.d_obs[0]
    assert np.array_equal(a.distance[a.robot == 0], b.distance[b.robot == 0])


@given(st.lists(st.one_of(st.just(np.inf), st.just(-np.inf), st.floats(0.12, 3.5)),
                min_size=360, max_size=360))  # fmt: skip
def test_group_minima_are_the_minimum_of_the_scan(values):
    scan = np.array(values)
    obs = _perceive(scan, r_obs=10.0)
    finite = np.where(scan == -np.inf, 0.12, scan)
    assert obs.d_obs[0] == pytest.approx(finite.min(), rel=1e-12)
    if np.isfinite(finite.min()):
        assert obs.distance.min() == pytest.approx(finite.min(), rel=1e-12)
    assert np.all(np.isfinite(obs.distance)) and np.all(np.isfinite(obs.away))


def test_a_scan_that_does_not_match_its_angles_is_an_error():
    pose = np.zeros((1, 3))
    with pytest.raises(ValueError, match="angles"):
        perceive(pose, pose, np.full((1, 360), np.inf), ANGLES[:90], 0.12, pose[:, None, :2],
                 model="grouped", jump=0.15, reach=0.155, r_obs=0.3)  # fmt: skip
