"""``fpfm ros2 sim``: fpfm's simulator serving a run on ROS 2 topics, any controller driving it.

Each step k (t = k·dt) the simulator hands its :class:`~fpfm_cli.interfaces.Observation` to a
:class:`Bridge` instead of a controller. The bridge publishes ``/clock`` = t, every robot's
``/tb3_i/odom`` (nav_msgs/Odometry, stamped t, in the robot's odom frame: the frame whose
world pose is the robot's nominal start pose, so a robot starts near the origin as a real one
does), on each LiDAR scan (``lidar.rate``, 5 Hz: the LDS-01) ``/tb3_i/scan``
(sensor_msgs/LaserScan, float32 ranges, REP 117 ±inf, beam 0 straight ahead), and once
``/obstacles`` (visualization_msgs/MarkerArray, latched). It returns the velocities received
on ``/tb3_i/cmd_vel`` (geometry_msgs/Twist), which the simulator saturates and applies over
[t, t + dt] as it applies a controller's:

- **lockstep**: step k ends once every robot's command has arrived after step k's messages
  went out (the first one after them counts) and, where ``/tb3_i/gains`` or
  ``/tb3_i/fis_inputs`` has a publisher, those too (logged as the trace's diagnostics). The
  run is then a function of the commands; the simulation waits for a controller as long as
  it takes (the last messages go out again every :data:`REPUBLISH` s for one that starts
  late).
- **realtime**: step 0 waits for every robot's first command as in lockstep; from then on
  step k lasts dt of wall-clock time and applies the last command received, as Gazebo holds
  one. The latency of each command, from
  the step's messages out to the first command in after them, is measured (:class:`Latency`).

The run is written as fpfm writes a simulated one: the trace, summary.json and the results
store of ``OUT/<experiment>-<label>/`` (``fpfm report``, ``fpfm animate`` work on it).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from fpfm_cli.config import Experiment
from fpfm_cli.control.diagnostics import POTENTIAL_FIELD
from fpfm_cli.experiment.controllers import ControllerEntry
from fpfm_cli.experiment.scene import Scene, build_scene, geometry_record
from fpfm_cli.interfaces import Command, Observation
from fpfm_cli.results import store
from fpfm_cli.results.statistics import robot_statistics
from fpfm_cli.results.trace import TraceWriter, columns, trace_columns
from fpfm_cli.results.transaction import transaction
from fpfm_cli.ros.export import obstacle_markers
from fpfm_cli.ros.frames import in_frame
from fpfm_cli.ros.live import Live, RobotTopics, copied, message, nanoseconds, node, set_stamp
from fpfm_cli.ros.live import ranges as float32_ranges
from fpfm_cli.ros.score import LABEL
from fpfm_cli.runs.runner import run_into
from fpfm_cli.runtime.errors import FpfmError, Interrupted
from fpfm_cli.sim.unicycle import saturate

REPUBLISH = 0.5  # [s] of waiting in lockstep before a step's messages go out again
DIAGNOSTICS = (("fis_inputs", POTENTIAL_FIELD[:4]), ("gains", POTENTIAL_FIELD[4:]))


@dataclass
class Latency:
    """Wall-clock times [s] from a step's messages out to each robot's next command in (from
    the first step after every robot has sent a command: not the wait for a late start)."""

    samples: list[float] = field(default_factory=list)
    overruns: int = 0  # realtime steps that started late (the step's own work took > dt)

    def record(self) -> dict[str, Any]:
        if not self.samples:
            return {"commands": 0, "overruns": self.overruns}
        s = np.array(self.samples) * 1e3
        return {
            "commands": len(s),
            "median_ms": float(np.median(s)),
            "p95_ms": float(np.percentile(s, 95)),
            "max_ms": float(s.max()),
            "overruns": self.overruns,
        }


class Bridge:
    """The controller :class:`~fpfm_cli.sim.simulation.Simulation` calls: each step's
    observation out on the robots' topics, the commands received back (module docstring)."""

    def __init__(
        self,
        live: Live,
        exp: Experiment,
        scene: Scene,
        realtime: bool,
        note: Callable[[str], None],
    ) -> None:
        self.live, self.exp, self.scene, self.realtime, self.note = live, exp, scene, realtime, note
        n = exp.n_robots
        self.topics = [RobotTopics.of(i + 1) for i in range(n)]
        self.v, self.omega = np.zeros(n), np.zeros(n)
        self.diagnostics = {name: np.full(n, np.nan) for name in POTENTIAL_FIELD}
        self.fresh: set[str] = set()  # topics heard since this step's messages went out
        self.heard: set[str] = set()  # command topics heard at all
        self.measuring = False  # latencies of this step are measured (every robot commanded)
        self.sent = 0.0  # wall time this step's messages went out
        self.start: float | None = None  # realtime: wall time of step 0
        self.step = 0  # the step being served
        self.latency = Latency()
        self._scan: np.ndarray | None = None
        self._scan_msgs: list[Any] = []
        self._odom = [self._odometry(t) for t in self.topics]
        made = live.node
        laser, odometry = message("sensor_msgs/msg/LaserScan"), message("nav_msgs/msg/Odometry")
        self.scan_pub = [made.create_publisher(laser, t.scan, live.sensor) for t in self.topics]
        self.odom_pub = [
            made.create_publisher(odometry, t.odom, live.reliable) for t in self.topics
        ]
        clock, markers = (
            message("rosgraph_msgs/msg/Clock"),
            message("visualization_msgs/msg/MarkerArray"),
        )
        self.clock_pub, self.clock = made.create_publisher(clock, "/clock", live.clock), clock()
        latched = made.create_publisher(markers, "/obstacles", live.latched)
        latched.publish(copied(obstacle_markers(geometry_record(exp, scene)), markers))
        twist = message("geometry_msgs/msg/Twist")
        floats = message("std_msgs/msg/Float64MultiArray")
        for i, t in enumerate(self.topics):
            made.create_subscription(
                twist, t.cmd_vel, self._on_command(i, t.cmd_vel), live.reliable
            )
            for topic, names in DIAGNOSTICS:
                name = t.beside(topic)
                made.create_subscription(
                    floats, name, self._on_floats(i, name, names), live.reliable
                )

    def _odometry(self, topics: RobotTopics) -> Any:
        msg = message("nav_msgs/msg/Odometry")()
        msg.header.frame_id = f"{topics.name}/odom"
        msg.child_frame_id = f"{topics.name}/base_footprint"
        return msg

    def _on_command(self, i: int, topic: str) -> Callable[[Any], None]:
        def heard(msg: Any) -> None:
            first = topic not in self.fresh
            if first and self.measuring:
                self.latency.samples.append(time.monotonic() - self.sent)
            if first or self.realtime:  # lockstep: a step's first command; realtime: the last
                self.v[i], self.omega[i] = msg.linear.x, msg.angular.z
            self.fresh.add(topic)
            self.heard.add(topic)

        return heard

    def _on_floats(self, i: int, topic: str, names: tuple[str, ...]) -> Callable[[Any], None]:
        def heard(msg: Any) -> None:
            if topic in self.fresh and not self.realtime:
                return
            for name, value in zip(names, msg.data, strict=False):
                self.diagnostics[name][i] = value
            self.fresh.add(topic)

        return heard

    def _publish(self, obs: Observation, ns: int, new_scan: bool) -> None:
        set_stamp(self.clock.clock, ns)
        self.clock_pub.publish(self.clock)
        body = self.exp.robot
        wheels = body.wheel_separation if body.saturation == "wheels" else 0.0
        v, omega = saturate(self.v, self.omega, body.v_max, body.omega_max, wheels)
        for i, (msg, pub) in enumerate(zip(self._odom, self.odom_pub, strict=True)):
            x, y, theta = in_frame(self.scene.starts[i], obs.pose[i])
            set_stamp(msg.header.stamp, ns)
            p = msg.pose.pose
            p.position.x, p.position.y = float(x), float(y)
            p.orientation.z, p.orientation.w = math.sin(theta / 2), math.cos(theta / 2)
            msg.twist.twist.linear.x, msg.twist.twist.angular.z = float(v[i]), float(omega[i])
            pub.publish(msg)
        if new_scan:
            self._scan_msgs = [self._laser(obs, i, ns) for i in range(len(self.topics))]
        for msg, pub in zip(self._scan_msgs, self.scan_pub, strict=True):
            pub.publish(msg)

    def _laser(self, obs: Observation, i: int, ns: int) -> Any:
        lid = self.exp.lidar
        msg = message("sensor_msgs/msg/LaserScan")()
        set_stamp(msg.header.stamp, ns)
        msg.header.frame_id = f"{self.topics[i].name}/base_scan"
        msg.angle_min, msg.angle_increment = 0.0, 2 * math.pi / lid.beams
        msg.angle_max = 2 * math.pi * (lid.beams - 1) / lid.beams
        msg.scan_time, msg.range_min, msg.range_max = 1.0 / lid.rate, lid.range_min, lid.range_max
        msg.ranges = float32_ranges(obs.scan[i])
        return msg

    def _awaited(self) -> list[str]:
        """The topics step k still waits for (lockstep)."""
        waiting = []
        for t in self.topics:
            if t.cmd_vel not in self.fresh:
                waiting.append(t.cmd_vel)
                continue
            for topic, _ in DIAGNOSTICS:
                name = t.beside(topic)
                if name not in self.fresh and self.live.publishers(name) > 0:
                    waiting.append(name)
        return waiting

    def __call__(self, obs: Observation) -> Command:
        ns = nanoseconds(obs.t)
        self.step = round(obs.t / self.exp.dt)
        new_scan = obs.scan is not self._scan
        self._scan = obs.scan
        self.fresh = set()
        self.measuring = len(self.heard) == len(self.topics)  # not the wait for a late starter
        self.sent = time.monotonic()
        self._publish(obs, ns, new_scan)
        if self.realtime and self.start is not None:
            self._hold(obs.t)
        else:  # lockstep, and realtime's step 0: every robot's first command
            self._wait(obs, ns)
            if self.realtime:
                self.start = time.monotonic() - self.exp.dt
        diagnostics = {k: v.copy() for k, v in self.diagnostics.items()}
        return Command(self.v.copy(), self.omega.copy(), diagnostics)

    def _hold(self, t: float) -> None:
        now = time.monotonic()
        assert self.start is not None
        end = self.start + t + self.exp.dt
        if end < now:  # late: the step's own work took longer than dt; do not rush to catch up
            self.latency.overruns += 1
            self.start += now - end
            end = now
        self.live.spin(end - now)

    def _wait(self, obs: Observation, ns: int) -> None:
        told = False
        last = time.monotonic()
        while waiting := self._awaited():
            self.live.spin(0.01)
            now = time.monotonic()
            if now - last >= REPUBLISH:
                self._publish(obs, ns, False)
                last = now
                if not told and now - self.sent > 2.0:
                    self.note(f"t = {obs.t:g} s: waiting for {', '.join(waiting)}")
                    told = True


@dataclass(frozen=True)
class Served:
    """A finished ``fpfm ros2 sim`` run: its summary entry, folder and latency record."""

    entry: dict[str, Any]
    folder: Path
    latency: dict[str, Any]


def serve(
    exp: Experiment,
    source: str,
    realtime: bool,
    out: Path,
    label: str = "ros2",
    run: int = 1,
    note: Callable[[str], None] = lambda _line: None,
    ready: Callable[[], None] = lambda: None,
) -> Served:
    """Run ``exp``'s run ``run`` (its seed's start jitter and noise) driven over ROS 2; add it
    to ``out/<experiment>-<label>`` as controller ``label``. ``ready()`` once the node is up."""
    if not LABEL.match(label):
        raise FpfmError(f"--label: expected letters, digits, '_', '.', '-', found {label!r}")
    if run < 1:
        raise FpfmError(f"--run: expected a whole number >= 1, found {run}")
    folder = out / f"{exp.name}-{label}"
    scene = build_scene(exp)
    bridges: list[Bridge] = []
    with node("fpfm_sim") as live, transaction(folder) as staging:
        kept = store.carry_over(folder, staging, exp)

        def factory(e: Experiment, s: Scene) -> Bridge:
            bridges.append(Bridge(live, e, s, realtime, note))
            return bridges[-1]

        entry = ControllerEntry(factory, label, POTENTIAL_FIELD)
        name = f"runs/{label}-seed{run}.csv"
        ready()
        try:
            with TraceWriter(staging / name, exp.n_robots, columns(POTENTIAL_FIELD)) as sink:
                run_into(exp, entry, run, sink)
        except Interrupted as exc:
            exc.done, exc.total, exc.unit = bridges[0].step if bridges else 0, exp.steps, "steps"
            raise
        latency = bridges[0].latency.record()
        result = {
            "controller": label,
            "label": label,
            "about": f"ROS 2 topics, {'realtime' if realtime else 'lockstep'}",
            "diagnostics": list(POTENTIAL_FIELD),
            "run": run,
            "seed": exp.seed,
            "trace": name,
            "trace_check": sink.record,
            "robots": robot_statistics(
                trace_columns(staging / name), geometry_record(exp, scene), exp.metrics
            ),
            "ros2": {"mode": "realtime" if realtime else "lockstep", "latency": latency},
        }
        store.record(folder, staging, exp, source, kept, [result], "ros2 sim")
    return Served(result, folder, latency)
