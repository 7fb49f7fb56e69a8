"""The bundled scenarios' geometry says what the paper's text says (docs/reconstruction.md)."""

from __future__ import annotations

import numpy as np
import pytest

from fpfm_cli.experiment import controllers
from fpfm_cli.experiment.loading import load_experiment
from fpfm_cli.experiment.scene import build_scene
from fpfm_cli.sim.geometry import distance_to_shapes


def _slot_paths(name: str) -> tuple[np.ndarray, object, float]:
    """Every robot's target over the run (T, N, 2), the scene and the body radius."""
    exp = load_experiment(name)
    scene = build_scene(exp)
    return scene.targets(np.arange(0, scene.reference_end_time, 0.5)), scene, exp.robot.radius


def test_line_post_blocks_only_the_leading_robots_path() -> None:
    # Section 5.3: "the robot in the middle avoids the obstacle ... slightly affects the paths
    # of the other two": a body following its slot touches the post only for the leader
    targets, scene, radius = _slot_paths("local_minimum_line")
    clearance = np.array([distance_to_shapes(targets[:, i], scene.shapes).min()
                          for i in range(targets.shape[1])]) - radius  # fmt: skip
    leader = int(np.argmax(scene.offsets[:, 0]))
    assert clearance[leader] < 0
    assert (np.delete(clearance, leader) > 0).all()


def test_close_posts_leave_a_gap_for_one_body_and_gate_it() -> None:
    # Section 5.2: "the robots break the formation, follow each other, pass the obstacles"
    exp = load_experiment("close_obstacles")
    (x1, y1), (x2, y2) = (post.center for post in exp.world.obstacles)
    r1, r2 = (post.radius for post in exp.world.obstacles)
    gap = abs(y1 - y2) - r1 - r2
    body = 2 * exp.robot.radius
    assert x1 == x2 and body < gap < 2 * body
    assert controllers.pfm(exp).r_obs < gap / 2  # on the centre line the posts are out of range
    (gx1, gy1), (gx2, gy2) = exp.metrics.gates[0]
    assert gx1 == gx2 == x1 and sorted([gy1, gy2]) == pytest.approx([-gap / 2, gap / 2])
