"""Live ROS 2 over ``rclpy`` (the ``ros2`` extra): one node in its own context, the QoS of
the TurtleBot3 stack, and the messages ``fpfm ros2 sim`` and ``fpfm ros2 control`` exchange.

Names are those of :mod:`fpfm_cli.ros.messages` (robot i is namespace ``tb3_{i-1}``, frames
``tb3_{i-1}/odom``, ``tb3_{i-1}/base_footprint``, ``tb3_{i-1}/base_scan``). QoS: scans with
the sensor-data profile (best effort, keep last 5, as the LDS-01 driver publishes them),
odometry, velocity commands and diagnostics reliable keep-last 10, the obstacles reliable and
transient local (latched), ``/clock`` reliable keep-last 1 (rclpy's time source subscribes
best effort, which a reliable publisher serves).

rclpy installs no signal handlers here (``SignalHandlerOptions.NO``): Ctrl-C and SIGTERM stay
fpfm's (:func:`fpfm_cli.runtime.errors.interruptible`), so that the commands leave the robots
stopped before the process ends. The node is spun from the main thread in short slices
(:meth:`Live.spin`), so a signal is handled within one slice.
"""

from __future__ import annotations

import array
import contextlib
import importlib
import math
import os
import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import Any

import numpy as np

from fpfm_cli.ros.messages import namespace
from fpfm_cli.runtime.errors import FpfmError
from fpfm_cli.runtime.optional import require

EXTRA = "ros2"
SLICE = 0.05  # [s] longest a spin blocks: a signal is handled within this
# TurtleBot3 Burger limits (turtlebot3_node, burger.yaml): no command beyond them is published
BURGER_V_MAX = 0.22  # [m/s]
BURGER_OMEGA_MAX = 2.84  # [rad/s]


def rclpy() -> Any:
    """``rclpy``, or one line naming the extra to install."""
    module = require("rclpy", EXTRA)
    for package in ("sensor_msgs", "nav_msgs", "geometry_msgs", "std_msgs", "rosgraph_msgs"):
        require(f"{package}.msg", EXTRA)
    require("visualization_msgs.msg", EXTRA)
    return module


def message(spec: str) -> Any:
    """The rclpy message class ``package/msg/Name``."""
    package, _, name = spec.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def nanoseconds(t: float) -> int:
    """A time [s] as whole nanoseconds (a stamp)."""
    return round(t * 1e9)


def stamp_of(msg: Any) -> int:
    """A header's stamp [ns]."""
    return int(msg.header.stamp.sec) * 1_000_000_000 + int(msg.header.stamp.nanosec)


def set_stamp(time: Any, ns: int) -> None:
    time.sec, time.nanosec = ns // 1_000_000_000, ns % 1_000_000_000


def yaw(q: Any) -> float:
    """The rotation about z of a planar quaternion, wrapped to [-π, π]."""
    return 2.0 * math.atan2(q.z, q.w)


def ranges(values: np.ndarray) -> array.array:
    """LaserScan ranges: float32, as the message carries them."""
    return array.array("f", np.asarray(values, dtype=np.float32).tobytes())


def received_ranges(msg: Any, range_min: float) -> np.ndarray:
    """A LaserScan's ranges as fpfm reads a scan (ROS REP 117): NaN and 0 (the LDS-01 driver's
    "no return") are +inf, other readings below ``range_min`` are -inf."""
    r = np.asarray(msg.ranges, dtype=np.float32).astype(np.float64)
    r[np.isnan(r) | (r == 0.0)] = np.inf
    r[r < range_min] = -np.inf
    return r


@dataclass(frozen=True)
class RobotTopics:
    """One robot's topics: under its namespace unless the topic map says otherwise."""

    name: str  # the namespace, e.g. tb3_0
    odom: str
    scan: str
    cmd_vel: str

    @classmethod
    def of(cls, robot: int) -> RobotTopics:
        """Trace robot ``robot`` (1-based): ``/tb3_{robot-1}/…``."""
        ns = namespace(robot)
        return cls(ns, f"/{ns}/odom", f"/{ns}/scan", f"/{ns}/cmd_vel")

    def beside(self, topic: str) -> str:
        """A topic in the odometry's namespace: ``/tb3_0/odom`` → ``/tb3_0/<topic>``."""
        return self.odom.rsplit("/", 1)[0] + "/" + topic


def domain_note() -> str:
    """Where this node's traffic goes: the ROS_DOMAIN_ID and discovery range in force."""
    domain = os.environ.get("ROS_DOMAIN_ID", "0")
    reach = os.environ.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "SUBNET")
    return f"ROS_DOMAIN_ID={domain}, ROS_AUTOMATIC_DISCOVERY_RANGE={reach}"


class Live:
    """One rclpy node in a context of its own, spun from this thread."""

    def __init__(self, node: Any, executor: Any) -> None:
        self.node, self.executor = node, executor
        qos = importlib.import_module("rclpy.qos")
        self.sensor = qos.qos_profile_sensor_data
        self.reliable = qos.QoSProfile(depth=10, reliability=qos.ReliabilityPolicy.RELIABLE)
        self.clock = qos.QoSProfile(depth=1, reliability=qos.ReliabilityPolicy.RELIABLE)
        self.latched = qos.QoSProfile(
            depth=1,
            reliability=qos.ReliabilityPolicy.RELIABLE,
            durability=qos.DurabilityPolicy.TRANSIENT_LOCAL,
        )

    def spin(self, seconds: float) -> None:
        """Handle what arrives for ``seconds`` (at least once; in slices of :data:`SLICE`)."""
        end = time.monotonic() + seconds
        while True:
            left = end - time.monotonic()
            self.executor.spin_once(timeout_sec=max(0.0, min(SLICE, left)))
            if left <= 0:
                return

    def publishers(self, topic: str) -> int:
        return int(self.node.count_publishers(topic))


@contextlib.contextmanager
def node(name: str, use_sim_time: bool = False) -> Iterator[Live]:
    """A node ``name`` in a fresh rclpy context, shut down on leaving (also on an error or a
    signal): no node outlives the command."""
    rcl = rclpy()
    signals = importlib.import_module("rclpy.signals")
    parameter = importlib.import_module("rclpy.parameter")
    executors = importlib.import_module("rclpy.executors")
    context = rcl.Context()
    try:
        rcl.init(context=context, signal_handler_options=signals.SignalHandlerOptions.NO)
    except Exception as exc:  # rclpy's RCLError: a bad ROS_DOMAIN_ID, no middleware
        raise FpfmError(f"rclpy: could not start ({domain_note()}): {exc}") from None
    try:
        made = rcl.create_node(
            name,
            context=context,
            parameter_overrides=[parameter.Parameter("use_sim_time", value=use_sim_time)],
        )
        executor = executors.SingleThreadedExecutor(context=context)
        executor.add_node(made)
        try:
            yield Live(made, executor)
        finally:
            executor.shutdown(timeout_sec=1.0)
            made.destroy_node()
    finally:
        context.try_shutdown()


def copied(source: Any, target_type: Any) -> Any:
    """A rosbags message (:mod:`fpfm_cli.ros.messages`) as the rclpy message ``target_type``:
    fields copied by name, recursively; fields the rosbags type lacks keep their defaults."""
    out = target_type()
    slots = dict(zip(out.get_fields_and_field_types(), target_type.SLOT_TYPES, strict=True))
    for field, slot in slots.items():
        if not hasattr(source, field):
            continue
        value = getattr(source, field)
        kind: Any = getattr(slot, "value_type", slot)
        if hasattr(kind, "namespaces"):  # a message, or a sequence of them
            cls = message("/".join([*kind.namespaces, kind.name]))
            value = [copied(v, cls) for v in value] if kind is not slot else copied(value, cls)
        elif isinstance(value, np.ndarray):
            value = value.tolist()
        setattr(out, field, value)
    return out
