"""How hard a world is, from its geometry alone (docs/worlds.md, "Difficulty").

The descriptors of :func:`descriptors`, on a grid of :data:`CELL` over the reference path's
:data:`CORRIDOR` (the obstacles' signed distance by the simulator's own
:func:`~fpfm_cli.sim.geometry.distance_to_shapes`, so they see the shapes the robots see):

- ``narrowest_gap`` [m]: the widest disk that can travel from the path's start to its end
  without leaving the corridor, as a diameter — the bottleneck (maximin) route's width, where
  the corridor's edge counts as a wall; and no wider than any ``metrics.gates`` segment a
  robot must cross. ``gap_ratio``: it over the body diameter (< 1: no robot passes).
- ``obstacles_on_path``: obstacle entries a body centred on the reference path would touch.
- ``slot_conflicts``: (robot, obstacle) pairs where a body on its formation slot's track
  touches the obstacle: the robots that have to leave their slots.
- ``free_fraction``: the share of the area within :data:`NEAR` of the path where a body fits
  (its centre farther than a body radius from every obstacle).
- ``path_clearance`` [m]: the least signed distance from the path to an obstacle's surface
  (negative: an obstacle covers the path).
"""

from __future__ import annotations

import math

import numpy as np

from fpfm_cli.config import Experiment
from fpfm_cli.experiment.scene import build_scene, obstacle_shapes
from fpfm_cli.sim.geometry import Shapes, distance_to_shapes
from fpfm_cli.sim.target_path import ReferencePath

VERSION = 1  # of the descriptors' definitions: stored descriptors of another are computed again
CORRIDOR = 1.0  # m: the routes counted stay this close to the reference path
NEAR = 0.5  # m: "near the path" of the free-space fraction (r_form of the paper's triangle)
CELL = 0.01  # m: the grid's spacing; the narrowest gap is exact to about one cell
TRACK_STEP = 0.05  # m: the path is measured from points this far apart (and CELL near obstacles)
NAMES = (
    "narrowest_gap",
    "gap_ratio",
    "obstacles_on_path",
    "slot_conflicts",
    "free_fraction",
    "path_clearance",
    "obstacles",
)
LABELS = {
    "narrowest_gap": "narrowest gap [m]",
    "gap_ratio": "narrowest gap / body diameter",
    "obstacles_on_path": "obstacles on the path",
    "slot_conflicts": "slot tracks blocked",
    "free_fraction": f"free-space fraction within {NEAR:g} m of the path",
    "path_clearance": "path clearance [m]",
    "obstacles": "obstacles",
}


def path_track(path: ReferencePath, step: float = CELL) -> np.ndarray:
    """(P, 2) points along ``path`` at most ``step`` apart, both ends included."""
    s = np.linspace(0.0, path.length, max(2, math.ceil(path.length / step) + 1))
    return path.at(s)[0]


def polyline(points: np.ndarray) -> Shapes:
    """``points`` as plain segments (an unsigned distance to the polyline)."""
    return Shapes.build(segments=np.hstack([points[:-1], points[1:]]))


def bottleneck(clear: np.ndarray, start: tuple[int, int], end: tuple[int, int]) -> float:
    """The largest r for which the cells with ``clear`` > r connect ``start`` and ``end`` (4-
    neighbours): the maximin route's clearance (0 if they never connect)."""
    from scipy import ndimage

    low, high = 0.0, float(min(clear[start], clear[end]))
    if high <= 0:
        return 0.0
    labels, _ = ndimage.label(clear > low)
    if labels[start] == 0 or labels[start] != labels[end]:
        return 0.0
    while high - low > CELL / 16:
        mid = 0.5 * (low + high)
        labels, _ = ndimage.label(clear > mid)
        if labels[start] != 0 and labels[start] == labels[end]:
            low = mid
        else:
            high = mid
    return low


def descriptors(exp: Experiment) -> dict[str, float]:
    """The world's descriptors (module docstring), by name (:data:`NAMES`)."""
    scene = build_scene(exp)
    radius = exp.robot.radius
    path = scene.path
    coarse = polyline(path_track(path, TRACK_STEP))
    lo = path.points.min(axis=0) - CORRIDOR - CELL
    hi = path.points.max(axis=0) + CORRIDOR + CELL
    xs = np.arange(lo[0], hi[0], CELL)
    ys = np.arange(lo[1], hi[1], CELL)
    grid = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)
    from_path = distance_to_shapes(grid, coarse).reshape(len(xs), len(ys))
    from_obstacles = distance_to_shapes(grid, scene.shapes).reshape(len(xs), len(ys))
    clear = np.minimum(from_obstacles, CORRIDOR - from_path)

    def cell(p: np.ndarray) -> tuple[int, int]:
        return round(float(p[0] - xs[0]) / CELL), round(float(p[1] - ys[0]) / CELL)

    gap = 2.0 * bottleneck(clear, cell(path.points[0]), cell(path.points[-1]))
    for (x1, y1), (x2, y2) in exp.metrics.gates:
        gap = min(gap, math.hypot(x2 - x1, y2 - y1))
    near = from_path <= NEAR
    track = path_track(path)
    on_path = 0
    for ob in exp.world.obstacles:
        on_path += int(distance_to_shapes(track, obstacle_shapes(ob)).min() < radius)
    times = np.linspace(0.0, scene.reference_end_time, max(2, math.ceil(path.length / CELL) + 1))
    slots = scene.targets(times)  # (T, N, 2)
    conflicts = 0
    for i in range(slots.shape[1]):
        for ob in exp.world.obstacles:
            conflicts += int(distance_to_shapes(slots[:, i], obstacle_shapes(ob)).min() < radius)
    return {
        "narrowest_gap": round(gap, 4),
        "gap_ratio": round(gap / (2 * radius), 4),
        "obstacles_on_path": float(on_path),
        "slot_conflicts": float(conflicts),
        "free_fraction": round(float((from_obstacles[near] > radius).mean()), 4),
        "path_clearance": round(float(distance_to_shapes(track, scene.shapes).min()), 4),
        "obstacles": float(len(exp.world.obstacles)),
    }
