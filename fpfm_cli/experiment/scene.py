"""From a validated experiment to the concrete scene: shapes, path, slots and start poses."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np

from fpfm_cli.config import Experiment, Obstacle, PotentialField
from fpfm_cli.runtime.kernels import interpreted
from fpfm_cli.sim.contact import CONTACT_GAP
from fpfm_cli.sim.formation import formation_offsets, formation_pairs
from fpfm_cli.sim.geometry import Shapes, distance_to_shapes, polygon_is_simple
from fpfm_cli.sim.lidar import LidarModel
from fpfm_cli.sim.target_path import ReferencePath, slot_positions


def obstacle_shapes(obstacle: Obstacle) -> Shapes:
    """The shapes of one obstacle entry (its outline)."""
    return Shapes.build(*obstacle.outline())


def world_shapes(exp: Experiment) -> Shapes:
    """All obstacles of the world, then the map's rectangles, plus the arena bounds as four
    walls."""
    circles: list[np.ndarray] = []
    segments: list[Any] = []
    polygons: list[np.ndarray] = []
    for ob in exp.world.obstacles:
        sh = obstacle_shapes(ob)
        circles.extend(sh.circles)
        segments.extend(sh.plain_segments)
        polygons.extend(sh.polygons)
    if exp.occupancy is not None:
        polygons.extend(exp.occupancy.outline().polygons)
    if exp.world.bounds is not None:
        x0, y0, x1, y1 = exp.world.bounds
        corners = [(x0, y0), (x1, y0), (x1, y1), (x0, y1)]
        segments.extend((*corners[k], *corners[(k + 1) % 4]) for k in range(4))
    return Shapes.build(circles=circles, segments=segments, polygons=polygons)


@dataclass(frozen=True)
class Scene:
    """Everything the simulation needs that follows from the experiment's geometry."""

    shapes: Shapes
    path: ReferencePath
    offsets: np.ndarray  # (N, 2) slots in the path frame
    pairs: np.ndarray  # (P, 3) formation neighbours [i, j, d*_ij], robot numbers 1..N
    starts: np.ndarray  # (N, 3) nominal start poses
    jitter: np.ndarray  # (N, 2) per-robot jitter bounds [xy, theta]
    speed: float

    @property
    def reference_end_time(self) -> float:
        """When the reference point reaches the end of the path [s]."""
        return self.path.length / self.speed

    def targets(self, t: np.ndarray | float) -> np.ndarray:
        """Every robot's target (..., N, 2) at times ``t`` (...): its slot around the reference
        point."""
        t = np.asarray(t, dtype=float)
        centre, _, tangent = self.path.at(self.speed * t)
        return slot_positions(centre, tangent, self.offsets)


def lidar_model(exp: Experiment) -> LidarModel:
    """The LDS-01 model of the experiment's ``lidar:`` section."""
    lid = exp.lidar
    return LidarModel(lid.beams, lid.range_min, lid.range_max, lid.noise, lid.sigma)


def build_scene(exp: Experiment) -> Scene:
    """Derive shapes, formation slots, neighbour pairs and nominal start poses."""
    n = exp.n_robots
    path = ReferencePath.from_spec(exp.reference.path)
    f = exp.formation
    offsets = formation_offsets(f.shape, n, f.r_form, f.offsets)
    pairs = formation_pairs(offsets, f.r_form, f.neighbours)
    pairs[:, :2] += 1  # robot numbers, as in the trace and summary.json
    default = np.array([exp.robots.jitter.xy, exp.robots.jitter.theta])
    if exp.robots.starts is not None:
        starts = np.array([s.pose for s in exp.robots.starts], dtype=float)
        jitter = np.array(
            [
                default if s.jitter is None else (s.jitter.xy, s.jitter.theta)
                for s in exp.robots.starts
            ]
        )
    else:
        centre, heading, tangent = path.at(0.0)
        slots = slot_positions(centre, tangent, offsets)
        back = exp.robots.start_behind * tangent
        starts = np.column_stack([slots - back, np.full(n, float(heading))])
        jitter = np.tile(default, (n, 1))
    return Scene(world_shapes(exp), path, offsets, pairs, starts, jitter, exp.reference.speed)


def check_scene(exp: Experiment) -> list[str]:
    """Problems that need the whole experiment: formation, polygons, start poses."""
    problems: list[str] = _timing_problems(exp)
    n = exp.n_robots
    f = exp.formation
    if exp.robots.count is not None and f.count is not None and f.count != exp.robots.count:
        problems.append(
            f"formation.count: expected {exp.robots.count} (robots.count), found {f.count}"
        )
    if f.offsets is not None and len(f.offsets) != n:
        problems.append(
            f"formation.offsets: expected {n} offsets (one per robot), found {len(f.offsets)}"
        )
    for k, ob in enumerate(exp.world.obstacles):
        if ob.type == "polygon" and not polygon_is_simple(np.array(ob.points, dtype=float)):
            problems.append(
                f"world.obstacles[{k}].points: expected a simple polygon (no self-intersection,"
                " nonzero area)"
            )
    if problems:
        return problems
    try:
        scene = build_scene(exp)
    except ValueError as exc:
        return [f"formation.shape: {exc}"]
    if n > 1:
        has_neighbour = np.zeros(n, dtype=bool)
        has_neighbour[scene.pairs[:, :2].astype(int).ravel() - 1] = True
        for i in np.flatnonzero(~has_neighbour):
            problems.append(
                f"formation: robot {i + 1} has no formation neighbour r_form = {f.r_form} m away"
                " (use neighbours: all, or adjust offsets)"
            )
    problems += _start_problems(exp, scene)
    return problems


def _whole_steps(seconds: float, dt: float) -> bool:
    return abs(seconds / dt - round(seconds / dt)) < 1e-6 and round(seconds / dt) >= 1


def _timing_problems(exp: Experiment) -> list[str]:
    """The scan period, the comms delay and the duration must be whole steps of dt."""
    problems = []
    if exp.lidar.rate * exp.dt < 1 and not _whole_steps(1 / exp.lidar.rate, exp.dt):
        problems.append(
            f"lidar.rate: expected a scan period that is a whole number of dt = {exp.dt} s "
            f"(e.g. {1 / (2 * exp.dt):g} or {1 / exp.dt:g} Hz), found {exp.lidar.rate:g} Hz"
        )
    if exp.comms.delay > 0 and not _whole_steps(exp.comms.delay, exp.dt):
        problems.append(
            f"comms.delay: expected a whole number of dt = {exp.dt} s (or use delay_steps), "
            f"found {exp.comms.delay:g} s"
        )
    if exp.duration is not None and exp.duration < exp.dt:
        problems.append(
            f"duration: expected at least one step of dt = {exp.dt} s, found {exp.duration:g} s"
        )
    return problems


def _start_field(exp: Experiment, i: int) -> str:
    return (
        f"robots.starts[{i}].pose" if exp.robots.starts is not None else f"robots (robot {i + 1})"
    )


def _start_problems(exp: Experiment, scene: Scene) -> list[str]:
    """Start poses must be clear of every obstacle and of each other, jitter included."""
    problems = []
    radius = exp.robot.radius
    reach = scene.jitter[:, 0] * math.sqrt(2)
    for k, ob in enumerate(exp.world.obstacles):
        with interpreted():  # a few points: not worth importing numba (fpfm validate)
            clear = distance_to_shapes(scene.starts[:, :2], obstacle_shapes(ob)) - radius - reach
        for i in np.flatnonzero(clear < 0):
            problems.append(
                f"{_start_field(exp, int(i))}: expected a start clear of obstacles, found robot "
                f"{i + 1} at {_fmt(scene.starts[i, :2])} overlapping "
                f"world.obstacles[{k}] ({ob.type})"
            )
    if exp.occupancy is not None:
        with interpreted():
            grid = Shapes.build(*exp.occupancy.outline())
            clear = distance_to_shapes(scene.starts[:, :2], grid) - radius - reach
        for i in np.flatnonzero(clear < 0):
            problems.append(
                f"{_start_field(exp, int(i))}: expected a start on free cells of world.map, "
                f"found robot {i + 1} at {_fmt(scene.starts[i, :2])} overlapping a cell that is"
                f" occupied or unknown in {exp.occupancy.source}"
            )
    if exp.world.bounds is not None:
        x0, y0, x1, y1 = exp.world.bounds
        p = scene.starts[:, :2]
        margin = radius + reach
        inside = (p[:, 0] - margin >= x0) & (p[:, 0] + margin <= x1)
        inside &= (p[:, 1] - margin >= y0) & (p[:, 1] + margin <= y1)
        for i in np.flatnonzero(~inside):
            problems.append(
                f"{_start_field(exp, int(i))}: expected a start inside world.bounds, found robot "
                f"{i + 1} at {_fmt(p[i])}"
            )
    first, second = np.triu_indices(exp.n_robots, k=1)
    apart = np.hypot(*(scene.starts[first, :2] - scene.starts[second, :2]).T)
    gap = apart - 2 * radius - reach[first] - reach[second]
    for a, b in zip(first[gap < 0], second[gap < 0], strict=True):
        problems.append(
            f"{_start_field(exp, int(b))}: expected robots to start apart, found robot {b + 1} "
            f"overlapping robot {a + 1} (body radius {radius} m)"
        )
    return problems


def _fmt(p: np.ndarray) -> str:
    return "(" + ", ".join(f"{v:.3f}" for v in p) + ")"


def geometry_record(exp: Experiment, scene: Scene) -> dict[str, Any]:
    """The scene in plain numbers, for summary.json and the report's figures (``r_obs`` and
    ``r_tar`` the potential-field controllers' ranges, which the figures draw)."""
    pfm = exp.controller.settings(PotentialField)
    return {
        "dt": exp.dt,
        "duration": exp.duration,
        "robot_radius": exp.robot.radius,
        "contact_gap": CONTACT_GAP,
        "n_robots": exp.n_robots,
        "path_length": scene.path.length,
        "reference_end_time": scene.reference_end_time,
        "r_form": exp.formation.r_form,
        "r_obs": pfm.r_obs,
        "r_tar": pfm.r_tar,
        "formation_pairs": [[int(i), int(j), float(d)] for i, j, d in scene.pairs],
        "reference_polyline": scene.path.points.tolist(),
        "obstacles": {
            "circles": scene.shapes.circles.tolist(),
            "polygons": [p.tolist() for p in scene.shapes.polygons],
            "segments": scene.shapes.plain_segments.tolist(),
        },
    }
