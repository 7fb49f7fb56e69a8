"""Perception's angular cull of the neighbour test and its skip of +inf beams change no bit:
checked against the direct computation of tests/control/test_perception_bounds.py (every beam's
direction and distance), where the cull decides: beams at a neighbour's range all round it,
headings far from [-π, π], scans that see nothing but the neighbours."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from fpfm_cli.control.perception import perceive
from tests.control.test_perception_bounds import ANGLES, JUMP, R_OBS, REACH, direct, random_case


def check(pose, scan_pose, scan, view, model):  # type: ignore[no-untyped-def]
    got = perceive(
        pose, scan_pose, scan, ANGLES, 0.12, view, model=model, jump=JUMP, reach=REACH, r_obs=R_OBS
    )
    robot, near, unit, d_obs = direct(pose, scan_pose, scan, view, model == "per_beam")
    np.testing.assert_array_equal(got.robot, robot)
    for a, b in ((got.distance, near), (got.away, unit), (got.d_obs, d_obs)):
        assert a.tobytes() == b.tobytes()


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    turns=st.sampled_from([0.0, 1.0, -7.0, 1000.0]),
    model=st.sampled_from(["per_beam", "grouped"]),
    blind=st.booleans(),
)
def test_the_cull_gives_the_direct_computations_bits(
    seed: int, turns: float, model: str, blind: bool
) -> None:
    rng = np.random.default_rng(seed)
    pose, scan_pose, scan, view = random_case(rng)
    scan_pose[:, 2] += turns * 2 * np.pi
    pose[:, 2] = scan_pose[:, 2]
    near_q = np.abs(scan - 0.3) < 0.2  # beams at about a neighbour's range, all round it
    q_norm = np.hypot(*(view[0, 1] - scan_pose[0, :2]))
    scan[0, near_q[0]] = q_norm + rng.uniform(-REACH, REACH, near_q[0].sum())
    if blind:  # robot 1 sees nothing but (maybe) its neighbours: its nearest beam is +inf
        scan[1] = np.inf
    check(pose, scan_pose, scan, view, model)
