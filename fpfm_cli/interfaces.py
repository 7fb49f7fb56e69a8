"""What passes between the world (`sim/`) and the robots' brains (`control/`).

Both packages import this module and never each other. Arrays are batched over
the N robots of a team, but row ``i`` of every field is robot ``i``'s own
knowledge: a controller must compute robot ``i``'s command from row ``i`` only.
Row ``i`` is robot ``i + 1`` of the trace and the reports (R1 is row 0). Positions are
in the world frame [m], angles in radians, counter-clockwise; docs/controllers.md has
the reference and a complete example.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

import numpy as np


@dataclass(frozen=True)
class Observation:
    """Everything the robots could know at time ``t`` (one row per robot).

    - ``t`` [s]: simulated time, ``k · dt`` at step k.
    - ``pose`` (N, 3): own pose x, y [m] and heading theta [rad, wrapped to ±π], world frame:
      the true pose, or with the experiment's ``odometry:`` the robot's dead-reckoned estimate.
    - ``scan`` (N, B): the latest LiDAR ranges [m] from the robot's centre, B beams (360 for
      the LDS-01), with the experiment's noise; held between scans (``lidar.rate``). ROS REP
      117: ``+inf`` no hit within range_max, ``-inf`` closer than ``range_min``. Obstacles and
      the other robots' bodies are seen, the robot's own body is not.
    - ``scan_pose`` (N, 3): own pose when that scan was taken (beam k points at world angle
      ``scan_pose[i, 2] + scan_angles[k]`` from ``scan_pose[i, :2]``).
    - ``scan_angles`` (B,) [rad]: beam angles in the robot frame, ``k · 2π/B``
      counter-clockwise from the heading (beam 0 straight ahead).
    - ``range_min`` [m]: the LiDAR's minimum range.
    - ``target`` (N, 2) [m]: own moving target, its formation slot around the reference
      point at ``t``, world frame.
    - ``neighbours`` (N, N, 2) [m]: ``[i, j]`` = position x, y of robot j as robot i last
      received it (``comms.delay`` old, older when messages were lost; the start positions
      before anything arrived; estimates, with odometry). It includes the robot itself:
      ``[i, i]`` is robot i's own position now (``pose[i, :2]``).
    """

    t: float
    pose: np.ndarray  # (N, 3) own pose x, y, theta [m, m, rad]
    scan: np.ndarray  # (N, B) latest LiDAR ranges, ROS REP 117 (+inf no hit, -inf < range_min)
    scan_pose: np.ndarray  # (N, 3) own pose when that scan was taken
    scan_angles: np.ndarray  # (B,) beam angles in the robot frame [rad]
    range_min: float  # LiDAR minimum range [m]
    target: np.ndarray  # (N, 2) own moving target position [m]
    neighbours: np.ndarray  # (N, N, 2) [i, j] = robot j's position as robot i received it


@dataclass(frozen=True)
class Command:
    """Velocity commands and the controller's internals, logged in the trace.

    - ``v`` (N,) [m/s]: forward speed, ``omega`` (N,) [rad/s]: turn rate, counter-clockwise;
      applied over [t, t + dt]. The simulator saturates them to ``robot.v_max`` and
      ``robot.omega_max`` (and each wheel's speed with ``robot.saturation: wheels``); the
      trace logs the applied values.
    - ``diagnostics``: name → (N,) array, one trace column each; the names must be those the
      controller's registry entry declares (:class:`.controllers.ControllerEntry`).
    """

    v: np.ndarray  # (N,) linear velocity [m/s]
    omega: np.ndarray  # (N,) angular velocity [rad/s]
    diagnostics: dict[str, np.ndarray] = field(default_factory=dict)  # name -> (N,)


class Controller(Protocol):
    """Anything that turns an observation into a command: the whole team's, once per step
    (built once per run, so it may keep state between steps)."""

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
