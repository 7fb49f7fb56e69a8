"""Perception computes a beam's direction and distance only where they can matter: checked
against a direct implementation that computes every beam's (the definition in
:func:`fpfm_cli.control.perception._perceive`'s docstring), on random scans near the bounds."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fpfm_cli.control.perception import group_minima, perceive

ANGLES = np.arange(360) * (2 * np.pi / 360)
REACH, R_OBS, JUMP = 0.155, 0.3, 0.15


def direct(pose, scan_pose, scan, view, per_beam: bool):
    """Every beam's direction and distance; then the neighbour drop, selection and minimum."""
    n, n_beams = scan.shape
    ranges = np.where(scan == -np.inf, 0.12, scan)
    dirs = np.array([[[math.cos(p[2] + a), math.sin(p[2] + a)] for a in ANGLES] for p in scan_pose])
    for i in range(n):
        others = [j for j in range(n) if j != i]
        for b in range(n_beams):
            r = ranges[i, b]
            for j in others:
                q = view[i, j] - scan_pose[i, :2]
                along = dirs[i, b, 0] * q[0] + dirs[i, b, 1] * q[1]
                if np.isfinite(r) and r * r - 2 * r * along + (q[0] ** 2 + q[1] ** 2) <= REACH**2:
                    ranges[i, b] = np.inf
                    break
    d = (pose[:, :2] - scan_pose[:, :2])[:, None, :]
    away = d - np.where(np.isfinite(ranges), ranges, 0.0)[..., None] * dirs
    distance = np.where(np.isfinite(ranges), np.hypot(away[..., 0], away[..., 1]), np.inf)
    if per_beam:
        robot, beam = np.nonzero(distance < R_OBS)
    else:
        moved = np.hypot(d[:, 0, 0], d[:, 0, 1])
        robot, beam = group_minima(ranges, JUMP, R_OBS + moved)
    near = distance[robot, beam]
    unit = away[robot, beam] / np.maximum(near, 1e-12)[:, None]
    return robot, near, unit, distance.min(axis=1)


def random_case(rng: np.random.Generator):
    """Three robots within a body or two of each other, a scan with walls near r_obs, some
    beams on the neighbours, no-hit and too-close beams, and a pose moved since the scan."""
    scan_pose = np.column_stack([rng.uniform(-0.4, 0.4, (3, 2)), rng.uniform(-np.pi, np.pi, 3)])
    pose = scan_pose + np.column_stack([rng.uniform(-0.03, 0.03, (3, 2)), np.zeros(3)])
    scan = rng.uniform(0.1, 0.5, (3, 360))
    scan[rng.random((3, 360)) < 0.1] = np.inf
    scan[rng.random((3, 360)) < 0.02] = -np.inf
    view = np.broadcast_to(pose[:, :2] + rng.normal(0, 0.01, (3, 2)), (3, 3, 2)).copy()
    for i in range(3):  # beams that end right at a neighbour's broadcast position
        for j in range(3):
            if i != j:
                q = view[i, j] - scan_pose[i, :2]
                b = round((math.atan2(q[1], q[0]) - scan_pose[i, 2]) / (2 * np.pi / 360)) % 360
                # a LiDAR reading is never negative (ROS and the simulated LDS-01 give -inf
                # below range_min; the kernel's bounds assume r >= 0)
                scan[i, b] = max(0.12, math.hypot(*q) + rng.uniform(-REACH, REACH))
    b = int(rng.integers(360))  # and one beam surely on a neighbour 0.2 m away (< r_obs)
    a = scan_pose[0, 2] + ANGLES[b]
    view[0, 1] = scan_pose[0, :2] + 0.2 * np.array([math.cos(a), math.sin(a)])
    scan[0, b] = 0.2
    return pose, scan_pose, scan, view


@pytest.mark.parametrize("model", ["per_beam", "grouped"])
@pytest.mark.parametrize("seed", range(8))
def test_bounded_perception_equals_the_direct_computation(model, seed):
    pose, scan_pose, scan, view = random_case(np.random.default_rng(seed))
    got = perceive(
        pose, scan_pose, scan, ANGLES, 0.12, view, model=model, jump=JUMP, reach=REACH, r_obs=R_OBS
    )
    robot, near, unit, d_obs = direct(pose, scan_pose, scan, view, model == "per_beam")
    assert len(got.robot) > 0
    if model == "per_beam":  # every beam within r_obs is an obstacle, unless it is dropped
        far = direct(pose, scan_pose, scan, view + 100.0, per_beam=True)[0]
        assert len(far) > len(robot)  # beams on the neighbours were dropped
    np.testing.assert_array_equal(got.robot, robot)
    for a, b in ((got.distance, near), (got.away, unit), (got.d_obs, d_obs)):
        assert a.tobytes() == b.tobytes()  # the same libm functions on the same numbers
