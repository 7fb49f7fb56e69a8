"""Time one LDS-01 scan (360 beams per robot) in a room of ~20 obstacles.

Run: python bench/lidar.py [--repeats N]. Prints the median time per scan call, in µs, and per
beam, for 3 robots and for 100 robots, with and without noise.
"""

from __future__ import annotations

import argparse
import functools
import statistics
import time
from collections.abc import Callable

import numpy as np

from fpfm_cli.config.outline import box_polygon, wall_polygon
from fpfm_cli.sim.geometry import Shapes, distance_to_shapes
from fpfm_cli.sim.lidar import LidarModel

RADIUS = 0.105  # TurtleBot3 Burger body [m]
HALF = 3.0  # the room is 6 m × 6 m


def world(rng: np.random.Generator) -> Shapes:
    """4 outer walls, 2 inner walls, 8 posts, 5 boxes and 1 polygon: 20 obstacles."""
    corners = [(-HALF, -HALF), (HALF, -HALF), (HALF, HALF), (-HALF, HALF)]
    walls = [wall_polygon(corners[k], corners[(k + 1) % 4], 0.05) for k in range(4)]
    walls += [
        wall_polygon((-1.5, 0.5), (0.5, 0.5), 0.05),
        wall_polygon((1.5, -2.0), (1.5, -0.5), 0.05),
    ]
    posts = [[*rng.uniform(-2.5, 2.5, 2), rng.uniform(0.05, 0.2)] for _ in range(8)]
    boxes = [
        box_polygon(rng.uniform(-2.5, 2.5, 2), rng.uniform(0.2, 0.6, 2), rng.uniform(0, np.pi))
        for _ in range(5)
    ]
    pentagon = np.add([[0, 0], [0.4, 0], [0.5, 0.3], [0.2, 0.5], [-0.1, 0.3]], (1.8, 1.6))
    return Shapes.build(posts, (), [*walls, *boxes, pentagon])


def free_poses(shapes: Shapes, n: int, rng: np.random.Generator) -> np.ndarray:
    """n poses whose bodies touch neither an obstacle nor each other."""
    poses: list[np.ndarray] = []
    while len(poses) < n:
        xy = rng.uniform(-HALF + 0.2, HALF - 0.2, 2)
        clear = distance_to_shapes(xy[None], shapes)[0] > RADIUS
        if clear and all(np.hypot(*(xy - p[:2])) > 2.2 * RADIUS for p in poses):
            poses.append(np.array([*xy, rng.uniform(-np.pi, np.pi)]))
    return np.array(poses)


def median_us(call: Callable[[], object], repeats: int) -> float:
    """Median wall time of ``call`` in µs, each sample averaging a short batch."""
    batch = max(1, int(2e-3 / _once(call)))
    samples = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(batch):
            call()
        samples.append((time.perf_counter() - start) / batch * 1e6)
    return statistics.median(samples)


def _once(call: Callable[[], object]) -> float:
    call()
    start = time.perf_counter()
    call()
    return max(time.perf_counter() - start, 1e-7)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=31)
    args = parser.parse_args()
    rng = np.random.default_rng(0)
    shapes = world(rng)
    print(
        f"world: {len(shapes.circles)} circles, {len(shapes.polygons)} polygons, "
        f"{len(shapes.segments)} edges"
    )
    for robots in (3, 100):
        poses = free_poses(shapes, robots, rng)
        for noise in ("none", "gaussian"):
            model = LidarModel(noise=noise)
            call = functools.partial(model.scan, poses, shapes, RADIUS, np.random.default_rng(1))
            us = median_us(call, args.repeats)
            beams = robots * model.beams
            print(
                f"{robots:4d} robots × {model.beams} beams, noise {noise:8s}: "
                f"{us:9.1f} µs per scan, {1e3 * us / beams:6.1f} ns per beam"
            )


if __name__ == "__main__":
    main()
