"""``fpfm score``: a recorded bag of N robots' odometry, scored like a simulated run.

The recording (``.mcap`` or ``.db3`` rosbag2, or a ROS 1 ``.bag``; read with ``rosbags``'
AnyReader) gives each robot's ``nav_msgs/msg/Odometry`` in its own odom frame. Scoring:

1. **Frames.** Each robot's odom frame is placed in the world by, in this order: the
   ``frame_offset`` of the topic map, the bag's ``/tf_static`` or ``/tf`` transform
   ``world → <odom frame>``, or else the assumption that the robot started on its nominal
   start pose (its first sample at t = 0 is mapped there).
2. **Time.** t = 0 is ``t0`` (bag time of the reference's start) or, by default, the first
   time every robot has reported. The odometry (header stamps) is interpolated linearly onto
   the experiment's steps t_k = k·dt (heading unwrapped first), up to the last time every
   robot has reported and at most the experiment's duration; gaps from dropped messages are
   bridged and reported.
3. **The trace.** Targets, body clearance and contacts follow from the experiment's scene as in
   a simulated run; d_obs (for |Δθ| near obstacles) is the robot's own ``fis_inputs`` topic if
   the bag has it (an fpfm export, or a robot running fpfm's controller), else the distance
   from the robot's centre to the nearest obstacle; gains come from ``gains`` if present.
4. **Statistics** of :func:`fpfm_cli.results.statistics.robot_statistics`, written with the
   trace into a results folder that ``fpfm report`` reads like any other.
"""

from __future__ import annotations

import math
import os
import re
import stat
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fpfm_cli.config import Experiment
from fpfm_cli.experiment.loading import read_yaml
from fpfm_cli.experiment.scene import Scene, build_scene, geometry_record
from fpfm_cli.results.folder import load_summary
from fpfm_cli.results.statistics import robot_statistics
from fpfm_cli.results.summary import summary_record, write_summary
from fpfm_cli.results.trace import TraceWriter, read_trace
from fpfm_cli.ros.bag_bounds import check_bag
from fpfm_cli.ros.frames import frame_origin, to_world
from fpfm_cli.ros.messages import WORLD, namespace, yaw
from fpfm_cli.runs.runner import build_simulation
from fpfm_cli.runtime.errors import FpfmError, problem
from fpfm_cli.runtime.optional import require
from fpfm_cli.sim.geometry import distance_to_shapes

LABEL = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")
MAX_BAG_TIME = (2**63 - 1) / 1e9  # [s] the last time of a bag's int64 nanosecond stamps
ODOMETRY = "nav_msgs/msg/Odometry"
ARRAY = "std_msgs/msg/Float64MultiArray"
RECORDED = {
    "fis_inputs": ("d_tar", "d_obs", "d_neb1", "d_neb2"),
    "gains": ("k_tar", "k_obs", "k_form"),
}


@dataclass(frozen=True)
class RobotTopics:
    """Where one robot's data are in the bag."""

    odom: str
    frame_offset: tuple[float, float, float] | None = None  # the odom frame's world pose

    @property
    def fis_inputs(self) -> str:
        return self.odom.rsplit("/", 1)[0] + "/fis_inputs"

    @property
    def gains(self) -> str:
        return self.odom.rsplit("/", 1)[0] + "/gains"


@dataclass(frozen=True)
class TopicMap:
    """The robots' topics in formation order (robot 1 first) and the bag time of t = 0."""

    robots: list[RobotTopics]
    t0: float | None = None  # [s] bag time; None: the first time every robot has reported

    @classmethod
    def default(cls, n: int) -> TopicMap:
        """``/tb3_0/odom`` … ``/tb3_{n-1}/odom``, fpfm export's and TurtleBot3's namespaces."""
        return cls([RobotTopics(f"/{namespace(i + 1)}/odom") for i in range(n)])

    @classmethod
    def from_yaml(cls, path: Path) -> TopicMap:
        """``robots: [{odom: TOPIC, frame_offset: [x, y, theta]}, …]`` and optional ``t0``."""
        data = read_yaml(path)
        source = str(path)
        robots = data.get("robots") if isinstance(data, dict) else None
        if not isinstance(robots, list) or not robots:
            raise FpfmError(problem(source, "robots", "a list of {odom: TOPIC} entries"))
        out = []
        for k, entry in enumerate(robots):
            if not isinstance(entry, dict) or not isinstance(entry.get("odom"), str):
                raise FpfmError(problem(source, f"robots[{k}].odom", "a topic name", entry))
            offset = entry.get("frame_offset")
            if offset is not None and not (
                isinstance(offset, list) and len(offset) == 3 and all(map(_finite, offset))
            ):
                raise FpfmError(
                    problem(source, f"robots[{k}].frame_offset", "[x, y, theta]", offset)
                )
            out.append(RobotTopics(entry["odom"], None if offset is None else tuple(offset)))
        t0 = data.get("t0")
        return cls(out, None if t0 is None else bag_time(t0, f"{source}: t0"))


def _finite(value: object) -> bool:
    """A finite number (not true/false)."""
    return isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)


def bag_time(value: object, where: str) -> float:
    """``value`` as a bag time [s], or one line: a finite time that nanoseconds since 1970 in a
    64-bit integer hold, as the bag's stamps."""
    if not (_finite(value) and 0 <= value <= MAX_BAG_TIME):  # type: ignore[operator]
        raise FpfmError(
            f"{where}: expected a bag time of 0 to {MAX_BAG_TIME:.4g} s, found {value!r}"
        )
    return float(value)  # type: ignore[arg-type]


@dataclass
class _Series:
    """One topic's samples: header stamps [ns] and values (samples, columns)."""

    stamps: list[int] = field(default_factory=list)
    values: list[list[float]] = field(default_factory=list)
    frame: str = ""

    def arrays(self) -> tuple[np.ndarray, np.ndarray]:
        order = np.argsort(np.array(self.stamps, dtype=np.int64), kind="stable")
        return np.array(self.stamps, dtype=np.int64)[order], np.array(self.values)[order]


@dataclass(frozen=True)
class ScoredRobot:
    """What scoring found about one robot's recording."""

    topic: str
    samples: int
    largest_gap: float  # [s] between consecutive odometry stamps
    frame_source: str  # "topic map", "tf", "start pose"


def _stamp(msg: Any) -> int:
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def _frame(name: str) -> str:
    return name.lstrip("/")


def _readable(bag: Path) -> None:
    """One line unless ``bag`` is a regular file or a folder of regular files (a FIFO or a
    device would block or never end)."""
    paths = [bag, *(sorted(bag.iterdir()) if bag.is_dir() else [])]
    for path in paths:
        try:
            mode = os.stat(path).st_mode
        except OSError as exc:
            raise FpfmError(f"{path}: {exc.strerror}") from None
        if not (stat.S_ISREG(mode) or (path == bag and stat.S_ISDIR(mode))):
            raise FpfmError(problem(str(path), "", "a bag file or folder of files", "another kind"))


def read_bag(bag: Path, topics: TopicMap) -> tuple[dict[str, _Series], dict[str, np.ndarray]]:
    """The mapped topics' samples, and ``world → frame`` poses found on /tf_static or /tf; one
    line for a topic of another type, an array of another length, a pose or twist that is not
    finite, or a bag rosbags cannot read."""
    highlevel = require("rosbags.highlevel", "ros")
    _readable(Path(bag))
    check_bag(Path(bag))  # before rosbags decompresses anything
    odoms = {r.odom for r in topics.robots}
    types = {r.odom: ODOMETRY for r in topics.robots}
    types |= {getattr(r, attr): ARRAY for r in topics.robots for attr in RECORDED}
    lengths = {
        getattr(r, attr): len(names) for r in topics.robots for attr, names in RECORDED.items()
    }
    series: dict[str, _Series] = {}
    frames: dict[str, np.ndarray] = {}
    try:
        reader = highlevel.AnyReader([Path(bag)])
        reader.open()
    except Exception as exc:  # rosbags raises several types for an unreadable bag
        raise FpfmError(
            problem(str(bag), "", "a rosbag2 folder, .mcap, .db3 or ROS 1 .bag", str(exc))
        ) from None
    try:
        present = {c.topic for c in reader.connections}
        missing = [r.odom for r in topics.robots if r.odom not in present]
        if missing:
            found = sorted(c.topic for c in reader.connections if c.msgtype == ODOMETRY)
            raise FpfmError(
                problem(
                    str(bag),
                    "odom topics",
                    "topics in the bag",
                    f"no {missing}; odometry topics: {found}",
                )
            )
        for c in reader.connections:
            if c.topic in types and c.msgtype != types[c.topic]:
                raise FpfmError(problem(str(bag), c.topic, f"{types[c.topic]} messages", c.msgtype))
        conns = [
            c for c in reader.connections if c.topic in types or c.topic in ("/tf", "/tf_static")
        ]
        for conn, received, raw in reader.messages(connections=conns):
            msg = reader.deserialize(raw, conn.msgtype)
            if conn.topic in ("/tf", "/tf_static"):
                for tf in msg.transforms:
                    child = _frame(tf.child_frame_id)
                    if _frame(tf.header.frame_id) == WORLD and child not in frames:
                        t, q = tf.transform.translation, tf.transform.rotation
                        frames[child] = np.array([t.x, t.y, yaw(q)])
                continue
            s = series.setdefault(conn.topic, _Series())
            if conn.topic in odoms:
                p, tw = msg.pose.pose, msg.twist.twist
                s.frame = _frame(msg.header.frame_id)
                s.stamps.append(_stamp(msg))
                values = [p.position.x, p.position.y, yaw(p.orientation), tw.linear.x, tw.angular.z]
            else:  # Float64MultiArray: no header, the bag's receive time is the only stamp
                s.stamps.append(received)
                values = list(msg.data)
                if len(values) != lengths[conn.topic]:
                    raise FpfmError(
                        problem(
                            str(bag),
                            f"{conn.topic} message {len(s.stamps)}",
                            f"{lengths[conn.topic]} values",
                            len(values),
                        )
                    )
            if not all(map(math.isfinite, values)):
                raise FpfmError(
                    problem(
                        str(bag), f"{conn.topic} message {len(s.stamps)}", "finite values", values
                    )
                )
            s.values.append(values)
    except FpfmError:
        raise
    except Exception as exc:  # a damaged record: rosbags raises several types
        raise FpfmError(
            problem(str(bag), "", "a readable bag", f"{type(exc).__name__}: {exc}")
        ) from None
    finally:
        reader.close()
    return series, frames


def _interpolate(stamps: np.ndarray, values: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """Linear interpolation of each column of ``values`` onto ``grid`` (both in ns)."""
    x = stamps.astype(np.float64)
    return np.column_stack([np.interp(grid, x, values[:, c]) for c in range(values.shape[1])])


@dataclass(frozen=True)
class Aligned:
    """A recording on the experiment's steps: times (steps,) and trace columns (steps, N)."""

    t: np.ndarray
    columns: dict[str, np.ndarray]
    robots: list[ScoredRobot]


def aligned_trace(bag: Path, exp: Experiment, topics: TopicMap, scene: Scene) -> Aligned:
    """The recording as a trace on the experiment's steps (see the module docstring)."""
    n = exp.n_robots
    if len(topics.robots) != n:
        raise FpfmError(
            f"odom topics: expected {n} (the experiment's robots), found {len(topics.robots)}"
        )
    odoms = [r.odom for r in topics.robots]
    if twice := sorted({t for t in odoms if odoms.count(t) > 1}):
        raise FpfmError(f"odom topics: expected one per robot, found {twice[0]} for several")
    series, frames = read_bag(bag, topics)
    odom = [series[r.odom].arrays() for r in topics.robots]
    for r, (stamps, _) in zip(topics.robots, odom, strict=True):
        if len(stamps) < 2:
            raise FpfmError(problem(str(bag), r.odom, "at least 2 odometry messages", len(stamps)))
    t0 = max(int(s[0]) for s, _ in odom) if topics.t0 is None else round(topics.t0 * 1e9)
    end = min(int(s[-1]) for s, _ in odom)
    if int(np.floor((end - t0) / (exp.dt * 1e9) + 1e-9)) < exp.steps:
        raise FpfmError(
            f"{bag}: every robot reports for {max(0, end - t0) / 1e9:.3f} s after t0, the "
            f"experiment lasts {exp.duration:g} s (an earlier --t0, or a shorter duration:)"
        )
    steps = exp.steps
    t = np.arange(steps + 1) * exp.dt
    grid = np.array([round(v * 1e9) for v in t], dtype=np.float64)  # [ns] after t0
    pose = np.empty((steps + 1, n, 3))
    vel = np.empty((steps + 1, n, 2))
    robots = []
    for i, (r, (stamps, values)) in enumerate(zip(topics.robots, odom, strict=True)):
        values = values.copy()
        values[:, 2] = np.unwrap(values[:, 2])
        local = _interpolate(stamps - t0, values, grid)
        if r.frame_offset is not None:
            origin, source = np.array(r.frame_offset, dtype=float), "topic map"
        elif series[r.odom].frame in frames:
            origin, source = frames[series[r.odom].frame], "tf"
        else:  # the robot's first pose is its nominal start pose
            origin, source = frame_origin(scene.starts[i], local[0, :3]), "start pose"
        pose[:, i] = to_world(origin, local[:, :3])
        vel[:, i] = local[:, 3:]
        gap = float(np.diff(stamps).max()) / 1e9
        robots.append(ScoredRobot(r.odom, len(stamps), gap, source))
    return Aligned(t, _columns(exp, scene, series, topics, t0, grid, pose, vel), robots)


def _columns(
    exp: Experiment,
    scene: Scene,
    series: dict[str, _Series],
    topics: TopicMap,
    t0: int,
    grid: np.ndarray,
    pose: np.ndarray,
    vel: np.ndarray,
) -> dict[str, np.ndarray]:
    """(steps, N) arrays of every trace column but t and robot."""
    target = scene.targets(np.arange(len(grid)) * exp.dt)
    sim = build_simulation(exp, scene)
    clearance, collided = np.empty(pose.shape[:2]), np.empty(pose.shape[:2])
    for k in range(len(grid)):
        clearance[k], collided[k] = sim.clearance(pose[k])
    xy = pose[..., :2]
    gaps = np.linalg.norm(xy[:, :, None] - xy[:, None, :], axis=-1)
    gaps[:, np.arange(exp.n_robots), np.arange(exp.n_robots)] = np.inf
    nearest = np.sort(gaps, axis=2)
    cols = {
        "x": pose[..., 0],
        "y": pose[..., 1],
        "theta": pose[..., 2],
        "v": vel[..., 0],
        "omega": vel[..., 1],
        "target_x": target[..., 0],
        "target_y": target[..., 1],
        "d_tar": np.hypot(*(xy - target).transpose(2, 0, 1)),
        "d_obs": distance_to_shapes(xy.reshape(-1, 2), scene.shapes).reshape(xy.shape[:2]),
        "d_neb1": nearest[..., 0] if exp.n_robots > 1 else np.full(xy.shape[:2], np.inf),
        "d_neb2": nearest[..., 1] if exp.n_robots > 2 else np.full(xy.shape[:2], np.inf),
        "k_tar": np.full(xy.shape[:2], np.nan),
        "k_obs": np.full(xy.shape[:2], np.nan),
        "k_form": np.full(xy.shape[:2], np.nan),
        "clearance": clearance,
        "collided": collided,
    }
    for i, r in enumerate(topics.robots):
        for attr, names in RECORDED.items():
            s = series.get(getattr(r, attr))
            if s is None or len(s.stamps) < 2:
                continue
            stamps, values = s.arrays()
            values = _interpolate(stamps - t0, values[:, : len(names)], grid)
            for c, name in enumerate(names):
                cols[name][:, i] = values[:, c]
    return cols


def score_bag(
    bag: Path, exp: Experiment, source: str, topics: TopicMap, out_dir: Path,
    label: str = "bag", run: int = 1,
) -> tuple[Path, dict[str, Any], list[ScoredRobot]]:  # fmt: skip
    """Score ``bag`` against ``exp``; write ``out_dir/runs/<label>-seed<run>.csv`` and the run's
    entry in ``out_dir/summary.json`` (added to the runs already there, replacing the same
    label and run). Returns the summary path, the entry and what was found per robot."""
    if not LABEL.match(label):
        raise FpfmError(f"--label: expected letters, digits, '_', '.', '-', found {label!r}")
    if run < 1:
        raise FpfmError(f"--run: expected a whole number >= 1, found {run}")
    path = out_dir / "summary.json"
    old = load_summary(path) if path.exists() else None
    if old is not None and old["experiment"] != exp.name:
        raise FpfmError(
            f"{path}: holds experiment {old['experiment']!r}, not {exp.name!r} "
            "(choose another --out)"
        )
    scene = build_scene(exp)
    aligned = aligned_trace(bag, exp, topics, scene)
    name = f"runs/{label}-seed{run}.csv"
    with TraceWriter(out_dir / name, exp.n_robots) as writer:
        for k, t in enumerate(aligned.t):
            writer(float(t), {c: values[k] for c, values in aligned.columns.items()})
    stats = robot_statistics(read_trace(out_dir / name), geometry_record(exp, scene), exp.metrics)
    entry = {
        "controller": label,
        "run": run,
        "seed": exp.seed,
        "trace": name,
        "trace_check": writer.record,
        "robots": stats,
        "bag": str(bag),
        "topics": [r.odom for r in topics.robots],
    }
    runs = (
        []
        if old is None
        else [e for e in old["runs"] if (e["controller"], e["run"]) != (label, run)]
    )
    record = summary_record(exp, source, [*runs, entry])
    return write_summary(out_dir, record), entry, aligned.robots
