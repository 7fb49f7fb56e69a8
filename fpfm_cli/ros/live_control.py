"""``fpfm ros2 control``: an fpfm controller driving TurtleBot3s (or ``fpfm ros2 sim``) as a
ROS 2 node.

One node drives the robots named (one controller per robot: row i of the team's
:class:`~fpfm_cli.interfaces.Observation` is built from robot i's own topics only, and the
controller computes each row from its own row, :mod:`fpfm_cli.interfaces`). It subscribes every
robot's odometry (its own pose, and the others' positions: the neighbours of Eq. (3)) and the
scans of the robots it drives; it publishes ``/tb3_i/cmd_vel`` and, for a potential-field
controller, ``/tb3_i/fis_inputs`` (d_tar, d_obs, d_neb1, d_neb2) and ``/tb3_i/gains`` (k_tar,
k_obs, k_form) as std_msgs/Float64MultiArray (the topics ``fpfm score`` reads).

- **Frames.** Odometry is in each robot's odom frame, placed in the world by the topic map's
  ``frame_offset`` (the file ``fpfm score --topics`` reads), else at the robot's nominal start
  pose (a robot switched on where the experiment starts it).
- **Clock.** With sim time (``/clock`` has a publisher when the inputs are complete, or
  ``--use-sim-time``) the node acts once per odometry stamp that every robot has reported, with
  t = that stamp, waiting at a scan step for the scan of that step (one whose stamp is less than
  a LiDAR period old): the steps of ``fpfm ros2 sim``. On wall time it acts every dt with the
  latest inputs, t counted from the first complete set of messages.
- **Safety.** No command before every input has arrived. Zero velocity: on wall time when an
  odometry is older than :data:`STALE_ODOM` or a scan older than :data:`STALE_SCANS` LiDAR
  periods; on sim time when nothing new arrived for :data:`WATCHDOG` s of wall time (the
  simulator stopped); on any error; on Ctrl-C or SIGTERM; after the experiment's last step.
  Commands are saturated to the experiment's limits, at most the TurtleBot3 Burger's
  (0.22 m/s, 2.84 rad/s), each wheel within v_max with ``robot.saturation: wheels``.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from fpfm_cli.config import Experiment
from fpfm_cli.experiment import controllers
from fpfm_cli.experiment.controllers import Kind
from fpfm_cli.experiment.scene import Scene, build_scene, lidar_model
from fpfm_cli.interfaces import Command, Observation
from fpfm_cli.ros.frames import to_world
from fpfm_cli.ros.live import (
    BURGER_OMEGA_MAX,
    BURGER_V_MAX,
    SLICE,
    Live,
    RobotTopics,
    message,
    node,
    received_ranges,
    stamp_of,
    yaw,
)
from fpfm_cli.ros.live_sim import DIAGNOSTICS
from fpfm_cli.ros.score import TopicMap
from fpfm_cli.runtime.errors import FpfmError, Interrupted
from fpfm_cli.sim.unicycle import saturate

STALE_ODOM = 0.5  # [s] (wall time) an odometry older than this stops the robots
STALE_SCANS = 3  # LiDAR periods (0.6 s at 5 Hz) after which a scan is stale
WATCHDOG = 2.0  # [s] of wall time without new inputs on sim time: the robots are stopped
HISTORY = 64  # odometry stamps kept per robot (the pose at a scan's stamp)


@dataclass(frozen=True)
class Robots:
    """The team's topics (robot 1 first), each odom frame's world pose, the rows driven."""

    topics: list[RobotTopics]
    origins: np.ndarray  # (N, 3) world pose of each robot's odom frame
    driven: list[int]  # observation rows this node commands

    @classmethod
    def of(cls, exp: Experiment, scene: Scene, topic_map: Path | None, names: str | None):
        """The default namespaces or ``topic_map`` (``robots: [{odom, frame_offset}]``), and
        the robots ``names`` lists (comma-separated namespaces; default all)."""
        n = exp.n_robots
        topics = [RobotTopics.of(i + 1) for i in range(n)]
        origins = scene.starts.copy()
        if topic_map is not None:
            mapped = TopicMap.from_yaml(topic_map)
            if len(mapped.robots) != n:
                raise FpfmError(
                    f"{topic_map}: robots: expected {n} entries (the experiment's robots), "
                    f"found {len(mapped.robots)}"
                )
            topics = []
            for i, r in enumerate(mapped.robots):
                base = r.odom.rsplit("/", 1)[0]
                name = base.strip("/") or f"robot{i + 1}"
                topics.append(RobotTopics(name, r.odom, base + "/scan", base + "/cmd_vel"))
                if r.frame_offset is not None:
                    origins[i] = r.frame_offset
        known = [t.name for t in topics]
        driven = list(range(n))
        if names is not None:
            wanted = [s.strip() for s in names.split(",") if s.strip()]
            bad = [s for s in wanted if s not in known]
            if bad or not wanted:
                raise FpfmError(
                    f"--robots: expected names among {', '.join(known)}, found {names!r}"
                )
            driven = sorted({known.index(s) for s in wanted})
        return cls(topics, origins, driven)


def wrap(a: np.ndarray) -> np.ndarray:
    """Angles wrapped to [-π, π), as the simulator wraps headings."""
    return (a + np.pi) % (2 * np.pi) - np.pi


class Team:
    """The robots' inputs as they arrive, and the node's commands (module docstring)."""

    def __init__(
        self,
        live: Live,
        exp: Experiment,
        kind: Kind,
        robots: Robots,
        sim_time: bool | None,
        note: Callable[[str], None],
    ) -> None:
        self.live, self.exp, self.robots, self.sim_time, self.note = (
            live,
            exp,
            robots,
            sim_time,
            note,
        )
        self.scene = build_scene(exp)
        self.controller = controllers.build(exp, self.scene, kind)
        lidar = lidar_model(exp)
        self.angles, self.range_min, self.beams = lidar.angles, lidar.range_min, exp.lidar.beams
        n = exp.n_robots
        self.poses: list[dict[int, np.ndarray]] = [{} for _ in range(n)]  # stamp -> world pose
        self.odom_at = np.full(n, -np.inf)  # wall time of each robot's latest odometry
        self.scans: list[tuple[int, np.ndarray] | None] = [None] * n
        self.scan_at = np.full(n, -np.inf)
        self.acted: int | None = None  # the stamp (sim time) or tick (wall time) last acted on
        self.last_input = time.monotonic()
        self.started: float | None = None  # wall time of the first complete set (wall time)
        self.stopped_at = -np.inf  # wall time zero velocity was last sent for stale inputs
        self.period = 1.0 / exp.lidar.rate
        self.done = False
        self.step = 0  # the last step acted on
        self.body = exp.robot
        odom, scan = message("nav_msgs/msg/Odometry"), message("sensor_msgs/msg/LaserScan")
        twist, floats = (
            message("geometry_msgs/msg/Twist"),
            message("std_msgs/msg/Float64MultiArray"),
        )
        self.twist, self.floats = twist, floats
        self.cmd_pub: dict[int, Any] = {}
        self.diag_pub: dict[tuple[int, str], Any] = {}
        nd = live.node
        for i, t in enumerate(robots.topics):
            nd.create_subscription(odom, t.odom, self._on_odom(i), live.reliable)
            if i in robots.driven:
                nd.create_subscription(scan, t.scan, self._on_scan(i), live.sensor)
                self.cmd_pub[i] = nd.create_publisher(twist, t.cmd_vel, live.reliable)
                for topic, _ in DIAGNOSTICS:
                    self.diag_pub[i, topic] = nd.create_publisher(
                        self.floats, t.beside(topic), live.reliable
                    )

    def _on_odom(self, i: int) -> Callable[[Any], None]:
        origin = self.robots.origins[i]

        def heard(msg: Any) -> None:
            p = msg.pose.pose
            local = np.array([p.position.x, p.position.y, yaw(p.orientation)])
            world = to_world(origin, local)
            world[2] = wrap(world[2])
            poses = self.poses[i]
            poses[stamp_of(msg)] = world
            if len(poses) > HISTORY:
                del poses[min(poses)]
            self.odom_at[i] = self.last_input = time.monotonic()

        return heard

    def _on_scan(self, i: int) -> Callable[[Any], None]:
        def heard(msg: Any) -> None:
            if len(msg.ranges) != self.beams:
                raise FpfmError(
                    f"{self.robots.topics[i].scan}: expected {self.beams} beams (the experiment's "
                    f"lidar.beams), found {len(msg.ranges)}"
                )
            self.scans[i] = (stamp_of(msg), received_ranges(msg, self.range_min))
            self.scan_at[i] = self.last_input = time.monotonic()

        return heard

    def complete(self) -> bool:
        """Whether every input has arrived: each robot's odometry, the driven robots' scans."""
        return all(self.poses) and all(self.scans[i] is not None for i in self.robots.driven)

    def poll(self) -> None:
        """Act if the clock says so (after the inputs arrived; see the module docstring)."""
        if self.done or not self.complete():
            return
        if self.sim_time is None:
            self.sim_time = self.live.publishers("/clock") > 0
            self.note(f"inputs complete; clock: {'sim time (/clock)' if self.sim_time else 'wall'}")
        if self.sim_time:
            self._poll_sim()
        else:
            self._poll_wall()

    def _poll_sim(self) -> None:
        now = time.monotonic()
        common = set.intersection(*(set(p) for p in self.poses))
        fresh = [s for s in common if self.acted is None or s > self.acted]
        dt_ns = round(self.exp.dt * 1e9)
        if fresh:
            s = max(fresh)
            oldest = s - round((self.period - self.exp.dt / 2) * 1e9)
            if all(self.scans[i][0] > oldest for i in self.robots.driven):  # type: ignore[index]
                k = round(s / dt_ns)
                pose = np.array([p[s] for p in self.poses])
                self._act(k * self.exp.dt, pose)
                self.acted = s
                self.done = k >= self.exp.steps
                return
        if self.acted is not None and now - self.last_input > WATCHDOG:
            self._stale(now, f"no new input for {WATCHDOG:g} s")

    def _poll_wall(self) -> None:
        now = time.monotonic()
        if self.started is None:
            self.started, self.acted = now, -1
        assert self.acted is not None
        tick = int((now - self.started) / self.exp.dt)
        if tick <= self.acted:
            return
        self.acted = tick
        driven = self.robots.driven
        odom_age = now - self.odom_at
        scan_age = now - self.scan_at[driven]
        if odom_age.max() > STALE_ODOM or scan_age.max() > STALE_SCANS * self.period:
            self._stale(now, f"odometry {odom_age.max():.2f} s, scan {scan_age.max():.2f} s old")
            return
        pose = np.array([p[max(p)] for p in self.poses])
        self._act(tick * self.exp.dt, pose)
        self.done = tick >= self.exp.steps

    def _stale(self, now: float, why: str) -> None:
        """Zero velocity, at most once per dt; said once per stale spell."""
        if now - self.stopped_at < self.exp.dt:
            return
        if now - self.stopped_at > 2 * self.exp.dt:
            self.note(f"stale inputs ({why}): zero velocity")
        self.stopped_at = now
        self.stop()

    def observation(self, t: float, pose: np.ndarray) -> Observation:
        """Row i: robot i's own pose, its latest scan and the pose it was taken at, its target,
        and every robot's position as its odometry last reported it."""
        n = len(pose)
        scan = np.full((n, self.beams), np.inf)  # rows not driven here see nothing
        scan_pose = pose.copy()
        for i in self.robots.driven:
            stamp, ranges = self.scans[i]  # type: ignore[misc]
            scan[i] = ranges
            at = [s for s in self.poses[i] if s <= stamp]
            if at:
                scan_pose[i] = self.poses[i][max(at)]
        target = self.scene.targets(np.array([t]))[0]
        neighbours = np.broadcast_to(pose[None, :, :2], (n, n, 2)).copy()
        return Observation(
            t, pose, scan, scan_pose, self.angles, self.range_min, target, neighbours
        )

    def _act(self, t: float, pose: np.ndarray) -> None:
        self.step = round(t / self.exp.dt)
        cmd: Command = self.controller(self.observation(t, pose))
        b = self.body
        v, omega = saturate(
            np.asarray(cmd.v, dtype=float),
            np.asarray(cmd.omega, dtype=float),
            min(b.v_max, BURGER_V_MAX),
            min(b.omega_max, BURGER_OMEGA_MAX),
            b.wheel_separation if b.saturation == "wheels" else 0.0,
        )
        if not (np.isfinite(v).all() and np.isfinite(omega).all()):
            raise FpfmError(f"controller at t = {t:g} s: returned a velocity that is not finite")
        for i in self.robots.driven:
            for topic, names in DIAGNOSTICS:
                if all(name in cmd.diagnostics for name in names):
                    msg = self.floats()
                    msg.data = [float(cmd.diagnostics[name][i]) for name in names]
                    self.diag_pub[i, topic].publish(msg)
            self._send(i, float(v[i]), float(omega[i]))

    def _send(self, i: int, v: float, omega: float) -> None:
        msg = self.twist()
        msg.linear.x, msg.angular.z = v, omega
        self.cmd_pub[i].publish(msg)

    def stop(self) -> None:
        """Zero velocity to every driven robot."""
        for i in self.robots.driven:
            self._send(i, 0.0, 0.0)


def wait_for_subscribers(live: Live, team: Team) -> None:
    """Spin until every velocity publisher has a subscriber, so that the first command is
    delivered (messages published before discovery are lost)."""
    told = False
    start = time.monotonic()
    while any(pub.get_subscription_count() == 0 for pub in team.cmd_pub.values()):
        live.executor.spin_once(timeout_sec=SLICE)
        if not told and time.monotonic() - start > 2.0:
            missing = [
                team.robots.topics[i].cmd_vel
                for i, p in team.cmd_pub.items()
                if p.get_subscription_count() == 0
            ]
            team.note(f"waiting for a subscriber of {', '.join(missing)}")
            told = True


def control(
    exp: Experiment,
    kind: Kind,
    robots: Robots,
    sim_time: bool | None = None,
    note: Callable[[str], None] = lambda _line: None,
) -> None:
    """Drive ``robots`` with controller ``kind`` until the experiment's last step (module
    docstring); zero velocity whenever it ends, on an error or a signal too."""
    with node("fpfm_control", use_sim_time=bool(sim_time)) as live:
        team = Team(live, exp, kind, robots, sim_time, note)
        try:
            wait_for_subscribers(live, team)
            while not team.done:
                live.executor.spin_once(timeout_sec=SLICE)
                team.poll()
        except Interrupted as exc:
            exc.done, exc.total, exc.unit = team.step, exp.steps, "steps"
            exc.kept = "robots stopped (zero velocity sent)"
            raise
        finally:
            team.stop()
            live.spin(0.3)  # reliable delivery of the zero commands before the node goes
