"""``fpfm export``: a stored run as a ROS 2 bag (MCAP) for Foxglove and ``ros2 bag play``.

A trace holds no scans, but a run is deterministic (same settings and seed, same trace): the
exporter simulates the run again, records the scans its controllers saw, and writes the bag
only if the new trace is byte-identical to the stored one. Topics (robot i in namespace
``tb3_{i-1}``, see :mod:`fpfm_cli.ros.messages`):

- ``/tb3_i/scan`` ``sensor_msgs/msg/LaserScan``: each fresh scan (REP 117 ranges, LDS-01 beam
  angles 0..359°, ``scan_time`` = 1 / lidar.rate), frame ``tb3_i/base_scan``;
- ``/tb3_i/odom`` ``nav_msgs/msg/Odometry``: the pose in ``tb3_i/odom`` (whose origin is the
  robot's start pose, as on a real robot) and the velocity applied over the step;
- ``/tb3_i/cmd_vel`` ``geometry_msgs/msg/Twist``: the (saturated) command;
- ``/tb3_i/target`` ``geometry_msgs/msg/PoseStamped``: the robot's moving target (its slot),
  in ``world``;
- ``/tb3_i/gains`` and ``/tb3_i/fis_inputs`` ``std_msgs/msg/Float64MultiArray``: k_tar, k_obs,
  k_form and d_tar, d_obs, d_neb1, d_neb2 of the step;
- ``/tf``: ``tb3_i/odom → tb3_i/base_footprint`` every step; ``/tf_static`` (transient local):
  ``world → tb3_i/odom`` and ``tb3_i/base_footprint → tb3_i/base_scan``;
- ``/obstacles`` ``visualization_msgs/msg/MarkerArray`` (transient local): obstacles and the
  reference path, in ``world``.

Every message is stamped with the simulation clock (t = 0 at the run's start) and the bag is
written in time order.
"""

from __future__ import annotations

import tempfile
from collections.abc import Callable, Iterator
from contextlib import ExitStack, contextmanager
from pathlib import Path
from typing import Any

import numpy as np

from fpfm_cli.experiment.controllers import file_stem
from fpfm_cli.experiment.scene import build_scene, geometry_record
from fpfm_cli.interfaces import Command, Controller, Observation
from fpfm_cli.results.trace import TraceWriter
from fpfm_cli.results.transaction import replace_folder
from fpfm_cli.ros import messages as m
from fpfm_cli.ros.frames import in_frame
from fpfm_cli.runs.runner import run_into, run_streams, start_poses
from fpfm_cli.runtime.errors import FpfmError, held_signals, standing
from fpfm_cli.runtime.optional import require
from fpfm_cli.studies.folder_run import StoredRun

GAINS = ("k_tar", "k_obs", "k_form")
FIS_INPUTS = ("d_tar", "d_obs", "d_neb1", "d_neb2")
BAG_VERSIONS = (8, 9)


def nanoseconds(t: float) -> int:
    """Simulation time [s] → bag time [ns]."""
    return round(t * 1e9)


class _ScanTap:
    """Wraps a controller; calls ``on_scan(t, scan)`` whenever its observation holds a new scan."""

    def __init__(self, controller: Controller, on_scan: Callable[[float, np.ndarray], None]):
        self.controller, self.on_scan = controller, on_scan
        self._last: np.ndarray | None = None

    def __call__(self, obs: Observation) -> Command:
        if obs.scan is not self._last:
            self._last = obs.scan
            self.on_scan(obs.t, obs.scan)
        return self.controller(obs)


class _Bag:
    """The connections of one run's bag and the messages of each event."""

    def __init__(self, writer: Any, stored: StoredRun, starts: np.ndarray) -> None:
        self.writer, self.exp, self.starts = writer, stored.experiment, starts
        self.store = m.typestore()
        self.robots = [m.namespace(i + 1) for i in range(self.exp.n_robots)]
        self._conn: dict[str, tuple[Any, str]] = {}
        # the arrays the run's trace logs (a controller without gains logs none: no NaN topic)
        self.arrays = [
            (topic, names)
            for topic, names in (("gains", GAINS), ("fis_inputs", FIS_INPUTS))
            if set(names) <= set(stored.columns)
        ]
        latched = m.qos(True)
        for name, msgtype, qos in (
            ("/tf_static", "tf2_msgs/msg/TFMessage", latched),
            ("/obstacles", "visualization_msgs/msg/MarkerArray", latched),
            ("/tf", "tf2_msgs/msg/TFMessage", m.qos(False)),
        ):
            self._add(name, msgtype, qos)
        for ns in self.robots:
            for topic, msgtype in (
                ("scan", "sensor_msgs/msg/LaserScan"),
                ("odom", "nav_msgs/msg/Odometry"),
                ("cmd_vel", "geometry_msgs/msg/Twist"),
                ("target", "geometry_msgs/msg/PoseStamped"),
                *((topic, "std_msgs/msg/Float64MultiArray") for topic, _ in self.arrays),
            ):
                self._add(f"/{ns}/{topic}", msgtype, m.qos(False))

    def _add(self, topic: str, msgtype: str, qos: Any) -> None:
        conn = self.writer.add_connection(
            topic, msgtype, typestore=self.store, offered_qos_profiles=[qos]
        )
        self._conn[topic] = (conn, msgtype)

    def _write(self, topic: str, ns: int, msg: Any) -> None:
        conn, msgtype = self._conn[topic]
        self.writer.write(conn, ns, self.store.serialize_cdr(msg, msgtype))

    def static(self, geometry: dict[str, Any]) -> None:
        """``/tf_static`` and ``/obstacles`` at t = 0."""
        tfs = []
        for ns, start in zip(self.robots, self.starts, strict=True):
            tfs.append(m.transform(0, m.WORLD, f"{ns}/odom", start[0], start[1], 0.0, start[2]))
            tfs.append(
                m.transform(
                    0, f"{ns}/base_footprint", f"{ns}/base_scan", 0.0, 0.0, m.LDS01_HEIGHT, 0.0
                )
            )
        self._write("/tf_static", 0, m.make("tf2_msgs/msg/TFMessage", transforms=tfs))
        self._write("/obstacles", 0, obstacle_markers(geometry))

    def scan(self, t: float, ranges: np.ndarray) -> None:
        """One fresh scan of every robot."""
        lid, ns_t = self.exp.lidar, nanoseconds(t)
        step = 2.0 * np.pi / lid.beams
        for ns, row in zip(self.robots, ranges, strict=True):
            msg = m.make(
                "sensor_msgs/msg/LaserScan",
                header=m.header(ns_t, f"{ns}/base_scan"),
                angle_min=0.0,
                angle_max=step * (lid.beams - 1),
                angle_increment=step,
                time_increment=1.0 / (lid.rate * lid.beams),
                scan_time=1.0 / lid.rate,
                range_min=lid.range_min,
                range_max=lid.range_max,
                ranges=np.asarray(row, dtype=np.float32),
            )
            self._write(f"/{ns}/scan", ns_t, msg)

    def step(self, t: float, row: dict[str, np.ndarray]) -> None:
        """Odometry, command, target, gains and FIS inputs of every robot, and ``/tf``."""
        ns_t = nanoseconds(t)
        world = np.column_stack([row["x"], row["y"], row["theta"]])
        tfs = []
        for i, ns in enumerate(self.robots):
            x, y, theta = in_frame(self.starts[i], world[i])
            odom, base = f"{ns}/odom", f"{ns}/base_footprint"
            tfs.append(m.transform(ns_t, odom, base, x, y, 0.0, theta))
            velocity = m.twist(float(row["v"][i]), float(row["omega"][i]))
            self._write(
                f"/{ns}/odom",
                ns_t,
                m.make(
                    "nav_msgs/msg/Odometry",
                    header=m.header(ns_t, odom),
                    child_frame_id=base,
                    pose=m.make("geometry_msgs/msg/PoseWithCovariance", pose=m.pose(x, y, theta)),
                    twist=m.make("geometry_msgs/msg/TwistWithCovariance", twist=velocity),
                ),
            )
            self._write(f"/{ns}/cmd_vel", ns_t, velocity)
            target = m.pose(float(row["target_x"][i]), float(row["target_y"][i]), 0.0)
            stamped = m.make("geometry_msgs/msg/PoseStamped", header=m.header(ns_t, m.WORLD))
            stamped.pose = target
            self._write(f"/{ns}/target", ns_t, stamped)
            for topic, names in self.arrays:
                values = np.array([row[name][i] for name in names])
                self._write(f"/{ns}/{topic}", ns_t, m.float_array(",".join(names), values))
        self._write("/tf", ns_t, m.make("tf2_msgs/msg/TFMessage", transforms=tfs))


def obstacle_markers(geometry: dict[str, Any]) -> Any:
    """The obstacles (circles as cylinders, polygons and walls as lines) and the reference path."""
    point = "geometry_msgs/msg/Point"
    markers: list[Any] = []

    def add(kind: int, ns: str, points: list[tuple[float, float]], rgba: tuple, **extra) -> None:
        r, g, b, a = rgba
        markers.append(
            m.make(
                "visualization_msgs/msg/Marker",
                header=m.header(0, m.WORLD),
                ns=ns,
                id=len(markers),
                type=kind,
                action=0,
                color=m.make("std_msgs/msg/ColorRGBA", r=r, g=g, b=b, a=a),
                points=[m.make(point, x=x, y=y) for x, y in points],
                **(
                    {
                        "pose": m.pose(0.0, 0.0, 0.0),
                        "scale": m.make("geometry_msgs/msg/Vector3", x=0.02),
                    }
                    | extra
                ),
            )
        )

    grey, green = (0.35, 0.35, 0.35, 1.0), (0.1, 0.6, 0.2, 1.0)
    obstacles = geometry["obstacles"]
    for x, y, radius in obstacles["circles"]:
        size = m.make("geometry_msgs/msg/Vector3", x=2 * radius, y=2 * radius, z=0.2)
        add(3, "obstacles", [], grey, pose=m.pose(x, y, 0.0), scale=size)
    for polygon in obstacles["polygons"]:
        add(4, "obstacles", [*map(tuple, polygon), tuple(polygon[0])], grey)
    for x0, y0, x1, y1 in obstacles["segments"]:
        add(5, "obstacles", [(x0, y0), (x1, y1)], grey)
    add(4, "reference_path", [tuple(p) for p in geometry["reference_polyline"]], green)
    return m.make("visualization_msgs/msg/MarkerArray", markers=markers)


def bag_name(stored: StoredRun) -> str:
    """``<experiment>-<controller>-seed<k>``: the bag folder of a run."""
    e = stored.entry
    return f"{stored.summary['experiment']}-{file_stem(e['controller'])}-seed{e['run']}"


@contextmanager
def _named(dest: Path) -> Iterator[None]:
    """An OSError while the bag and its check trace are staged (disk full) as one line naming
    the bag, not the staging files (the writer names none); nothing is written."""
    try:
        yield
    except OSError as exc:
        raise FpfmError(
            f"{dest}: {exc.strerror or exc} while writing the bag; no bag written"
        ) from None


def export_run(
    stored: StoredRun,
    out_dir: Path,
    version: int = 8,
    on_steps: Callable[[int], None] | None = None,
) -> Path:
    """Write ``out_dir/<bag_name>/`` (metadata.yaml + .mcap) of a stored run; return its path.

    The run is simulated again; if its trace differs from the stored one in any byte, nothing
    is written and an :class:`FpfmError` says so (the run was made by another fpfm version or
    the files were edited). An existing bag of that name is replaced.
    """
    rosbag2 = require("rosbags.rosbag2", "ros")
    if version not in BAG_VERSIONS:
        raise FpfmError(f"--bag-version: expected 8 or 9, found {version}")
    stored.check_simulated()
    stored.check_trace()
    exp, entry = stored.experiment, stored.entry
    scene = build_scene(exp)
    starts = start_poses(scene, run_streams(exp.seed, int(entry["run"]))[0])
    dest = Path(out_dir) / bag_name(stored)
    dest.parent.mkdir(parents=True, exist_ok=True)
    progress = on_steps or (lambda _n: None)
    with tempfile.TemporaryDirectory(dir=dest.parent, prefix=f".{dest.name}.") as tmp:
        bag_dir, trace_path = Path(tmp) / dest.name, Path(tmp) / "trace.csv"
        writer = rosbag2.Writer(bag_dir, version=version, storage_plugin=rosbag2.StoragePlugin.MCAP)
        with _named(dest), ExitStack() as stack:  # the writer closed inside
            stack.enter_context(writer)
            bag = _Bag(writer, stored, starts)
            bag.static(geometry_record(exp, scene))
            trace = stack.enter_context(TraceWriter(trace_path, exp.n_robots, stored.columns))

            def sink(t: float, row: dict[str, np.ndarray]) -> None:
                trace(t, row)
                bag.step(t, row)
                progress(1)

            run_into(
                exp,
                entry["controller"],
                int(entry["run"]),
                sink,
                watch=lambda controller: _ScanTap(controller, bag.scan),
            )
        if trace_path.read_bytes() != stored.trace_path.read_bytes():
            raise FpfmError(
                f"{stored.trace_path}: simulating {stored.label} again gives another trace "
                "(made by another fpfm version, or edited); no bag written"
            )
        with held_signals():  # a signal meanwhile is reported once the bag is in place
            replace_folder(bag_dir, dest)  # the previous bag until the new one is whole
            standing(after=f"writing {dest} (whole)", kept="the command stopped there")
    return dest
