"""fpfm against IR-SIM on the same world: equal-work scan check, then steps/s side by side.

Run from the repository root (IR-SIM comes with the ``bench`` extra, ``pip install '.[bench]'``)::

    python bench/vs_irsim.py            # 7 alternating repeats
    python bench/vs_irsim.py --quick    # 5 short repeats

The world: the narrow-passage experiment's two walls (1.0 m × 0.5 m boxes leaving a 0.60 m
gap) plus 9 posts (5 round, 4 boxes), 11 obstacles, and 3 TurtleBot3 Burgers (circle bodies of
radius 0.105 m) at the experiment's nominal start poses, each with a 360-beam LDS-01 LiDAR
(0.12-3.5 m, noise off). It is built once in IR-SIM (a generated YAML file: ``diff`` robots with
a ``lidar2d`` sensor, ``circle`` and ``polygon`` obstacles, ``irsim.make(..., headless=True)``)
and once in fpfm from IR-SIM's own geometry: IR-SIM turns every circle into a 64-gon (shapely
``Point.buffer``), so fpfm's posts are those same 64-gons (``type: polygon``) and both cast
against exactly the same edges.

IR-SIM spreads ``number`` beams over ``linspace(-angle_range/2, angle_range/2, number)``, both
ends included, so a 2π range would give 360 beams 360/359° apart with the first and last on top
of each other. Here ``angle_range`` is 359° (1° apart) and the sensor is mounted rotated by
179.5° (``offset: [0, 0, 179.5°]``): beam k points at k·1° in the robot frame, k = 0..359, as
fpfm's LDS-01 (k·2π/360). The script checks that, then that both give the same noise-free scan:

1. **Scan check** (fails with exit 1 beyond 1e-6 m): for the 3 poses and 20 random free poses,
   IR-SIM's scan (ranges clipped to [range_min, range_max] plus a ``valid`` flag, mapped to
   REP 117: miss +inf, closer than range_min -inf) against ``LidarModel(noise="none").scan`` of
   fpfm on the same obstacles plus the other robots' bodies as IR-SIM draws them (64-gons).
   Printed: the largest |difference| over beams finite in both, and the number of beams
   where one sees nothing (or too close) and the other does not. For the record, fpfm's scan
   with its exact circular robot bodies, as the timed runs use them, is compared too: it
   differs from the 64-gons on beams that hit a robot (r(1 − cos(π/64)) ≈ 0.13 mm head-on,
   up to about 1 mm on grazing beams).

2. **Timing**, in this one process, repeats alternating (a), (b), (c):

   (a) IR-SIM ``env.step`` with zero velocity commands for the 3 robots: kinematics, geometry
       tree, the 3 LiDARs, status; no controller, no plotting. The reference rate.
   (b) fpfm's LiDAR alone: ``LidarModel(noise="none").scan`` of the same 3 poses (other
       robots as circles).
   (c) fpfm's full step: ``Simulation.run`` of an experiment on this world (narrow-passage
       settings, FIS controller, Gaussian LiDAR noise, one scan every step, i.e. lidar.rate
       10 Hz instead of the default 5 Hz) logging to a MemoryTrace: LiDAR + perception + FIS
       + forces + kinematics + logging, timed over the whole run (robots move through the
       passage), per iteration (steps 0..N are all logged).

   For the record only: (a') IR-SIM's three LiDARs alone (``sensor_step``), (b') fpfm's
   LiDAR with the 5 round posts as exact circles (fpfm's own representation, one pair per
   post instead of 64 edges), and (c') ``runner.simulate`` end to end (scene set-up and run
   statistics included) per iteration.

How to read it: the ratios (c)/(a) and (b)/(a), medians of the repeats, are the result (issue
target: (c)/(a) ≥ 20). Absolute steps/s depend on the machine and are printed for the record.
"""

from __future__ import annotations

import argparse
import contextlib
import io
import math
import os
import sys
import tempfile
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

os.environ.setdefault("MPLBACKEND", "Agg")

import numpy as np
import yaml
from _common import (
    machine_lines,
    median,
    prepare_run,
    print_table,
    time_run,
    time_split,
)

from fpfm_cli.config import Experiment
from fpfm_cli.config.outline import box_polygon
from fpfm_cli.experiment.loading import parse_experiment
from fpfm_cli.experiment.scene import build_scene
from fpfm_cli.runs.runner import RunJob, simulate
from fpfm_cli.sim.geometry import Shapes, distance_to_shapes
from fpfm_cli.sim.lidar import LidarModel

RADIUS = 0.105  # TurtleBot3 Burger body [m]
RANGE_MIN, RANGE_MAX, BEAMS = 0.12, 3.5, 360
TOLERANCE = 1e-6  # [m]
DT = 0.1  # [s]

# The 11 obstacles: the narrow passage's walls, then 9 posts. Circles [x, y, r]; boxes
# (centre, size, angle). All clear of the path y = 0 except the walls, and of the starts.
WALLS = [((2.5, 0.55), (1.0, 0.5), 0.0), ((2.5, -0.55), (1.0, 0.5), 0.0)]
POSTS = [(1.0, 1.1, 0.12), (1.3, -1.2, 0.15), (3.9, 1.0, 0.1), (4.2, -1.1, 0.12), (5.9, 0.8, 0.15)]
BOXES = [
    ((0.2, 1.5), (0.4, 0.3), 0.3),
    ((0.4, -1.6), (0.5, 0.3), -0.4),
    ((3.4, 1.7), (0.6, 0.4), 0.0),
    ((5.5, -1.4), (0.4, 0.4), 0.785),
]


# --------------------------------------------------------------------------------------------
# The world in IR-SIM


def irsim_world(poses: np.ndarray) -> dict[str, Any]:
    """IR-SIM's YAML content: 3 diff robots with a 360-beam lidar2d, the 11 obstacles."""
    inc = math.radians(1.0)
    lidar = {
        "type": "lidar2d",
        "range_min": RANGE_MIN,
        "range_max": RANGE_MAX,
        "angle_range": (BEAMS - 1) * inc,  # linspace(-179.5°, 179.5°, 360): 1° apart
        "number": BEAMS,
        "noise": False,
        "offset": [0.0, 0.0, (BEAMS - 1) * inc / 2],  # rotate by 179.5°: beam k at k·1°
    }
    obstacles: list[dict[str, Any]] = [
        {"shape": {"name": "polygon", "vertices": box_polygon(c, s, a).tolist()},
         "state": [0.0, 0.0, 0.0]}
        for c, s, a in WALLS
    ]  # fmt: skip
    obstacles += [
        {"shape": {"name": "circle", "radius": r}, "state": [x, y, 0.0]} for x, y, r in POSTS
    ]
    obstacles += [
        {"shape": {"name": "polygon", "vertices": box_polygon(c, s, a).tolist()},
         "state": [0.0, 0.0, 0.0]}
        for c, s, a in BOXES
    ]  # fmt: skip
    return {
        "world": {"height": 8, "width": 10, "offset": [-2, -4], "step_time": DT},
        "robot": [
            {
                "number": len(poses),
                "distribution": {"name": "manual"},
                "kinematics": {"name": "diff"},
                "shape": {"name": "circle", "radius": RADIUS},
                "state": [[float(v) for v in p] for p in poses],
                "vel_max": [0.22, 2.84],
                "vel_min": [-0.22, -2.84],
                "sensors": [lidar],
            }
        ],
        "obstacle": obstacles,
    }


def make_irsim_env(poses: np.ndarray, directory: Path) -> Any:
    """The headless IR-SIM environment of this world (IR-SIM reads worlds from files)."""
    path = directory / "vs_irsim_world.yaml"
    path.write_text(yaml.safe_dump(irsim_world(poses), sort_keys=False), encoding="utf-8")
    # IR-SIM tries interactive matplotlib backends at import and prints each failure.
    with contextlib.redirect_stdout(io.StringIO()):
        import irsim

        env = irsim.make(str(path), headless=True, log_level="ERROR")
    return env


def ring(geometry: Any) -> np.ndarray:
    """(K, 2) vertices of a shapely polygon's exterior, without the closing repeat."""
    import shapely

    return shapely.get_coordinates(geometry.exterior)[:-1]


def irsim_ranges(lidar: Any) -> np.ndarray:
    """IR-SIM's last scan as REP 117: misses +inf, returns closer than range_min -inf."""
    data = np.array(lidar.range_data, dtype=float)
    out = np.where(data <= lidar.range_min, -np.inf, np.inf)
    return np.where(lidar.valid, data, out)


# --------------------------------------------------------------------------------------------
# The same world in fpfm


def fpfm_experiment(obstacle_polygons: list[np.ndarray], steps: int) -> Experiment:
    """The narrow-passage experiment on this world, one scan per step."""
    data = {
        "name": "vs_irsim",
        "dt": DT,
        "duration": steps * DT,
        "seed": 2020,
        "robots": {"count": 3, "start_behind": 0.7},
        "world": {
            "obstacles": [{"type": "polygon", "points": p.tolist()} for p in obstacle_polygons]
        },
        "lidar": {"rate": 1.0 / DT},
        "reference": {"path": {"type": "line", "start": [0, 0], "end": [5, 0]}, "speed": 0.05},
        "formation": {"shape": "triangle", "r_form": 0.5},
        "controller": {"kind": "fis", "r_tar": 0.3, "r_obs": 0.25},
    }
    return parse_experiment(data, "vs_irsim")


def nominal_poses() -> np.ndarray:
    """The experiment's nominal (unjittered) start poses: where IR-SIM's robots stand."""
    return build_scene(fpfm_experiment([], 10)).starts


# --------------------------------------------------------------------------------------------
# The scan check


@dataclass
class ScanComparison:
    """How two sets of scans (P, B) differ."""

    max_abs: float  # over beams finite in both [m]
    mismatches: int  # beams finite in one, ±inf in the other, or +inf vs -inf
    beams: int
    finite: int

    @classmethod
    def of(cls, a: np.ndarray, b: np.ndarray) -> ScanComparison:
        both = np.isfinite(a) & np.isfinite(b)
        diff = np.abs(a[both] - b[both])
        same_class = np.where(both, True, a == b)  # inf == inf, -inf == -inf
        return cls(float(diff.max(initial=0.0)), int((~same_class).sum()), a.size, int(both.sum()))

    def line(self, label: str) -> str:
        return (
            f"{label}: max |Δ| {self.max_abs:.2e} m over {self.finite} finite beams, "
            f"{self.mismatches} hit/no-hit mismatches of {self.beams}"
        )


def free_poses(shapes: Shapes, count: int, rng: np.random.Generator) -> np.ndarray:
    """Random poses whose bodies (plus 5 cm) are clear of every shape."""
    poses: list[np.ndarray] = []
    while len(poses) < count:
        xy = rng.uniform((-1.5, -2.2), (6.5, 2.2))
        if distance_to_shapes(xy[None], shapes)[0] > RADIUS + 0.05:
            poses.append(np.array([*xy, rng.uniform(-math.pi, math.pi)]))
    return np.array(poses)


def scan_check(env: Any, world: Shapes, poses: np.ndarray, extra: int) -> bool:
    """Compare IR-SIM's and fpfm's noise-free scans; print the result; True if equal."""
    lidar_model = LidarModel(BEAMS, RANGE_MIN, RANGE_MAX, noise="none")
    robots = env.robot_list
    bodies = [ring(r.geometry) for r in robots]
    lidars = [r.sensors[0] for r in robots]

    # Beam directions: IR-SIM's world-frame rays against theta + k·2π/B.
    angle_err = 0.0
    for lidar, pose in zip(lidars, poses, strict=True):
        d = lidar._beam_directions
        expected = pose[2] + lidar_model.angles
        err = np.arctan2(d[:, 1], d[:, 0]) - expected
        angle_err = max(angle_err, float(np.abs((err + np.pi) % (2 * np.pi) - np.pi).max()))
    print(
        f"IR-SIM beams: {lidars[0].number}, angle_min {math.degrees(lidars[0].angle_min):.1f}°, "
        f"increment {math.degrees(lidars[0].angle_inc):.6f}°, mounted at "
        f"{math.degrees(float(lidars[0].offset[2, 0])):.1f}°; world-frame directions vs fpfm "
        f"theta + k·1°: max {angle_err:.1e} rad"
    )

    def fpfm_single(i: int, pose: np.ndarray) -> np.ndarray:
        """fpfm's scan from ``pose``, seeing the world and robot i's neighbours' 64-gons."""
        others = [b for k, b in enumerate(bodies) if k != i]
        shapes = Shapes.build(world.circles, world.plain_segments, [*world.polygons, *others])
        return lidar_model.scan(pose[None], shapes, RADIUS, None)[0]

    ir, fp = [], []
    for i, (lidar, pose) in enumerate(zip(lidars, poses, strict=True)):
        ir.append(irsim_ranges(lidar))
        fp.append(fpfm_single(i, pose))
    fixed = ScanComparison.of(np.array(ir), np.array(fp))

    # Robot 0's LiDAR from random free poses (robots 1 and 2 stay where they are).
    rng = np.random.default_rng(7)
    seen = Shapes.build(world.circles, world.plain_segments, [*world.polygons, *bodies[1:]])
    ir_r, fp_r = [], []
    for pose in free_poses(seen, extra, rng):
        lidars[0].step(pose.reshape(3, 1))
        ir_r.append(irsim_ranges(lidars[0]))
        fp_r.append(fpfm_single(0, pose))
    lidars[0].step(robots[0].state[:3])
    moved = ScanComparison.of(np.array(ir_r), np.array(fp_r))

    # For the record: fpfm's own robot bodies (exact circles), as in the timed runs.
    circles = ScanComparison.of(np.array(ir), lidar_model.scan(poses, world, RADIUS, None))

    print(fixed.line(f"scan check, the {len(poses)} robot poses"))
    print(moved.line(f"scan check, {extra} random free poses"))
    print(circles.line("for the record, fpfm's circular robot bodies vs IR-SIM's 64-gons"))
    ok = all(c.max_abs <= TOLERANCE and c.mismatches == 0 for c in (fixed, moved))
    print(f"scan check {'PASSED' if ok else 'FAILED'} (tolerance {TOLERANCE:g} m)")
    return ok


# --------------------------------------------------------------------------------------------
# Timing


def rate(call: Callable[[], object], count: int) -> float:
    """Calls per second of ``call`` over ``count`` calls."""
    begin = time.perf_counter()
    for _ in range(count):
        call()
    return count / (time.perf_counter() - begin)


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="short run: 5 repeats, fewer steps")
    parser.add_argument("--repeats", type=int, help="alternating repeats (default 7; ≥ 5)")
    args = parser.parse_args()
    repeats = max(5, args.repeats or (5 if args.quick else 7))
    irsim_steps, lidar_scans, fpfm_steps = (50, 300, 300) if args.quick else (200, 2000, 1200)

    for line in machine_lines(["ir-sim", "shapely"]):
        print(line)
    poses = nominal_poses()
    with tempfile.TemporaryDirectory() as tmp:
        env = make_irsim_env(poses, Path(tmp))
    obstacles = [ring(o.geometry) for o in env.obstacle_list]
    print(
        f"world: {len(obstacles)} obstacles ({sum(len(p) for p in obstacles)} edges: "
        f"circles are IR-SIM's {len(ring(env.obstacle_list[len(WALLS)].geometry))}-gons), "
        f"{len(poses)} robots at " + ", ".join(f"({x:.3f}, {y:.3f}, {t:.2f})" for x, y, t in poses)
    )
    world = Shapes.build(polygons=obstacles)
    env.step([[0.0, 0.0]] * len(poses), action_id=list(range(len(poses))))
    if not scan_check(env, world, poses, 5 if args.quick else 20):
        return 1

    exp = fpfm_experiment(obstacles, fpfm_steps)
    scanner = LidarModel(BEAMS, RANGE_MIN, RANGE_MAX, noise="none")
    zero = [[0.0, 0.0]] * len(poses)
    ids = list(range(len(poses)))
    robots = env.robot_list

    def irsim_step() -> None:
        env.step(zero, action_id=ids)

    def irsim_lidars() -> None:
        for robot in robots:
            robot.sensor_step()

    def fpfm_scan() -> None:
        scanner.scan(poses, world, RADIUS, None)

    native = Shapes.build(
        circles=POSTS, polygons=[box_polygon(c, s, a) for c, s, a in [*WALLS, *BOXES]]
    )

    def fpfm_scan_circles() -> None:
        scanner.scan(poses, native, RADIUS, None)

    print(
        f"\ntiming: {repeats} repeats alternating (a) {irsim_steps} IR-SIM steps, "
        f"(b) {lidar_scans} fpfm scans, (c) one fpfm run of {exp.steps} steps "
        f"({exp.steps + 1} iterations) ...",
        flush=True,
    )
    samples: dict[str, list[float]] = {k: [] for k in ("a", "a'", "b", "b'", "c")}
    irsim_step()
    fpfm_scan()
    for _ in range(repeats):
        samples["a"].append(rate(irsim_step, irsim_steps))
        samples["a'"].append(rate(irsim_lidars, irsim_steps))
        samples["b"].append(rate(fpfm_scan, lidar_scans))
        samples["b'"].append(rate(fpfm_scan_circles, lidar_scans))
        prepared = prepare_run(exp)
        samples["c"].append(prepared.iterations / time_run(prepared))
    begin = time.perf_counter()
    simulate(RunJob(exp, "fis", 1, None))
    end_to_end = (exp.steps + 1) / (time.perf_counter() - begin)
    split = time_split(prepare_run(exp))

    a = median(samples["a"])
    rows = [
        ("(a) IR-SIM env.step, zero velocity (LiDAR only)", samples["a"], "1.0"),
        ("(a') IR-SIM 3 LiDARs alone (record)", samples["a'"], ""),
        ("(b) fpfm LiDAR only (3 scans)", samples["b"], ""),
        ("(b') fpfm LiDAR only, posts as exact circles (record)", samples["b'"], ""),
        ("(c) fpfm full step (Simulation.run, FIS, MemoryTrace)", samples["c"], ""),
    ]
    table = []
    for label, values, fixed_ratio in rows:
        m = median(values)
        ratio = fixed_ratio or f"{m / a:.1f}"
        spread = f"{min(values):.0f}-{max(values):.0f}"
        table.append((label, f"{m:.0f}", spread, ratio))
    table.append(("(c') fpfm runner.simulate end to end (record)", f"{end_to_end:.0f}", "1 run",
                  f"{end_to_end / a:.1f}"))  # fmt: skip
    print()
    print_table(("", "steps/s (median)", "min-max", "ratio to (a)"), table)
    c_ratio = median(samples["c"]) / a
    b_ratio = median(samples["b"]) / a
    print(f"\n(c)/(a) = {c_ratio:.1f}  (target ≥ 20: {'met' if c_ratio >= 20 else 'NOT met'})")
    print(f"(b)/(a) = {b_ratio:.1f}")
    per_step = split.total / (exp.steps + 1) * 1e3
    print(f"fpfm full step, {per_step:.3f} ms per iteration: {split.describe()}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
