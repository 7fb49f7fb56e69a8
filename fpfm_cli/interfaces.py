"""What passes between the world (`sim/`) and the robots' brains (`control/`).

Both packages import this module and never each other. Arrays are batched over
the N robots of a team, but row ``i`` of every field is robot ``i``'s own
knowledge: a controller must compute robot ``i``'s command from row ``i`` only.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class Observation:
    """Everything the robots could know at time ``t`` (one row per robot)."""

    t: float
    pose: np.ndarray  # (N, 3) own pose x, y, theta [m, m, rad]
    scan: np.ndarray  # (N, B) latest LiDAR ranges, ROS REP 117 (+inf no hit, -inf < range_min)
    scan_pose: np.ndarray  # (N, 3) own pose when that scan was taken
    scan_angles: np.ndarray  # (B,) beam angles in the robot frame [rad]
    range_min: float  # LiDAR minimum range [m]
    target: np.ndarray  # (N, 2) own moving target position [m]
    neighbours: np.ndarray  # (N, N, 2) [i, j] = last position of robot j received by robot i


@dataclass(frozen=True)
class Command:
    """Velocity commands and the controller's internals, logged in the trace."""

    v: np.ndarray  # (N,) linear velocity [m/s]
    omega: np.ndarray  # (N,) angular velocity [rad/s]
    diagnostics: dict[str, np.ndarray] = field(default_factory=dict)  # name -> (N,)


class Controller(Protocol):
    """Anything that turns an observation into a command."""

    def __call__(self, obs: Observation) -> Command: ...


class BatchController(Protocol):
    """A controller that can also step R independent runs at once (a capability: the
    simulator calls any :class:`Controller` run by run otherwise).

    ``batch`` takes an :class:`Observation` whose arrays have a leading run axis (pose
    (R, N, 3), scan (R, N, B), target (R, N, 2), neighbours (R, N, N, 2); ``t``,
    ``scan_angles`` and ``range_min`` are shared) and returns a :class:`Command` of (R, N)
    arrays, run r's rows exactly those ``__call__`` gives for run r alone.
    """

    def batch(self, obs: Observation) -> Command: ...
