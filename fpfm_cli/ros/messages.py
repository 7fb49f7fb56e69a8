"""ROS 2 message types of the bags fpfm writes and reads, built with ``rosbags``' typestore.

Names and frames (REP 105, no leading slashes in frame ids): robot i (1-based in traces) is
namespace ``tb3_{i-1}``, with frames ``tb3_{i-1}/odom``, ``tb3_{i-1}/base_footprint`` and
``tb3_{i-1}/base_scan``; the world frame is ``world``.
"""

from __future__ import annotations

import math
from functools import cache
from typing import Any

import numpy as np

from fpfm_cli.runtime.optional import require

WORLD = "world"
LDS01_HEIGHT = 0.172  # [m] base_footprint -> base_scan of the TurtleBot3 Burger (z only: the
# emulated LiDAR sits on the robot's centre, as in fpfm's simulator)
_NUMPY = {
    "float32": np.float32,
    "float64": np.float64,
    "int8": np.int8,
    "uint8": np.uint8,
    "int16": np.int16,
    "uint16": np.uint16,
    "int32": np.int32,
    "uint32": np.uint32,
    "int64": np.int64,
    "uint64": np.uint64,
}


def namespace(robot: int) -> str:
    """The ROS namespace of trace robot ``robot`` (1-based): ``tb3_0``, ``tb3_1``, …"""
    return f"tb3_{robot - 1}"


@cache
def typestore() -> Any:
    """The ROS 2 Humble message definitions (unchanged in later distributions for these types)."""
    typesys = require("rosbags.typesys", "ros")
    return typesys.get_typestore(typesys.Stores.ROS2_HUMBLE)


def make(msgtype: str, **fields: Any) -> Any:
    """A message of ``msgtype`` with ``fields`` set and every other field at its zero value."""
    store = typestore()
    nodetype = require("rosbags.interfaces", "ros").Nodetype
    values = {}
    for name, (kind, spec) in store.fielddefs[msgtype][1]:
        if name in fields:
            values[name] = fields[name]
        elif kind == nodetype.NAME:
            values[name] = make(spec)
        elif kind == nodetype.BASE:
            values[name] = {"string": "", "bool": False}.get(spec[0], 0)
        else:  # a sequence or fixed-size array
            (item_kind, item), size = spec
            if item_kind == nodetype.BASE and item[0] in _NUMPY:
                values[name] = np.zeros(size, dtype=_NUMPY[item[0]])
            else:
                values[name] = [make(item) for _ in range(size)] if size else []
    return store.types[msgtype](**values)


def stamp(ns: int) -> Any:
    """``builtin_interfaces/msg/Time`` of a time in nanoseconds."""
    return make("builtin_interfaces/msg/Time", sec=ns // 1_000_000_000, nanosec=ns % 1_000_000_000)


def header(ns: int, frame: str) -> Any:
    return make("std_msgs/msg/Header", stamp=stamp(ns), frame_id=frame)


def quaternion(theta: float) -> Any:
    """A rotation by ``theta`` about z."""
    return make("geometry_msgs/msg/Quaternion", z=math.sin(theta / 2), w=math.cos(theta / 2))


def yaw(q: Any) -> float:
    """The rotation about z of a quaternion (x = y = 0 for planar poses)."""
    return 2.0 * math.atan2(q.z, q.w)


def pose(x: float, y: float, theta: float) -> Any:
    return make(
        "geometry_msgs/msg/Pose",
        position=make("geometry_msgs/msg/Point", x=x, y=y),
        orientation=quaternion(theta),
    )


def transform(ns: int, parent: str, child: str, x: float, y: float, z: float, theta: float) -> Any:
    """``geometry_msgs/msg/TransformStamped`` of ``child`` in ``parent``."""
    t = make(
        "geometry_msgs/msg/Transform",
        translation=make("geometry_msgs/msg/Vector3", x=x, y=y, z=z),
        rotation=quaternion(theta),
    )
    return make(
        "geometry_msgs/msg/TransformStamped",
        header=header(ns, parent),
        child_frame_id=child,
        transform=t,
    )


def twist(v: float, omega: float) -> Any:
    vector = "geometry_msgs/msg/Vector3"
    return make("geometry_msgs/msg/Twist", linear=make(vector, x=v), angular=make(vector, z=omega))


def float_array(label: str, values: np.ndarray) -> Any:
    """``std_msgs/msg/Float64MultiArray`` with one dimension named ``label``."""
    dim = make(
        "std_msgs/msg/MultiArrayDimension", label=label, size=len(values), stride=len(values)
    )
    layout = make("std_msgs/msg/MultiArrayLayout", dim=[dim])
    return make(
        "std_msgs/msg/Float64MultiArray", layout=layout, data=np.asarray(values, dtype=np.float64)
    )


def qos(transient_local: bool) -> Any:
    """Reliable, keep-last QoS; transient-local (latched) for ``/tf_static`` and the map."""
    i = require("rosbags.interfaces", "ros")
    zero = i.QosTime(0, 0)
    durability = i.QosDurability.TRANSIENT_LOCAL if transient_local else i.QosDurability.VOLATILE
    return i.Qos(
        i.QosHistory.KEEP_LAST,
        1 if transient_local else 10,
        i.QosReliability.RELIABLE,
        durability,
        zero,
        zero,
        i.QosLiveliness.AUTOMATIC,
        zero,
        False,
    )
