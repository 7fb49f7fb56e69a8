"""The step loop: sense, communicate, let the controllers act, move, log.

The simulation knows nothing about how the robots decide: it hands each step's
:class:`~fpfm_cli.interfaces.Observation` to a controller and applies the
:class:`~fpfm_cli.interfaces.Command` it gets back.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from fpfm_cli.interfaces import Controller, Observation
from fpfm_cli.sim.comms import Broadcasts
from fpfm_cli.sim.contact import in_contact, resolve_contacts
from fpfm_cli.sim.geometry import Shapes, distance_to_shapes
from fpfm_cli.sim.lidar import LidarModel
from fpfm_cli.sim.unicycle import integrate, saturate

STATE_COLUMNS = ("x", "y", "theta", "v", "omega", "target_x", "target_y")
TARGET_CHUNK = 1000  # the targets are computed this many steps at a time


@dataclass(frozen=True)
class Body:
    """The robots' shared body and velocity limits.

    With ``wheel_separation`` set, each wheel's speed |v +- omega L/2| is also kept within
    v_max by scaling (v, omega) together (the curvature is kept): a TurtleBot3 cannot drive
    at full speed and turn at full rate at once. With ``contact``, a body stops at contact
    with an obstacle or another body (:mod:`fpfm_cli.sim.contact`); without, bodies pass
    through each other and contacts are only recorded.
    """

    radius: float
    v_max: float
    omega_max: float
    wheel_separation: float | None = None
    contact: bool = True


@dataclass(frozen=True)
class Noise:
    """The random streams of one run, one per noise source."""

    lidar: np.random.Generator | None
    comms: np.random.Generator


StepSink = Callable[[float, dict[str, np.ndarray]], None]


class Simulation:
    """N unicycle robots with LiDARs in a static world, following moving targets."""

    def __init__(
        self,
        shapes: Shapes,
        lidar: LidarModel,
        body: Body,
        targets: Callable[[np.ndarray], np.ndarray],  # times (T,) -> targets (T, N, 2)
        dt: float,
        scan_every: int = 1,
        comms_delay: int = 0,
        comms_drop: float = 0.0,
    ) -> None:
        self.shapes = shapes
        self.lidar = lidar
        self.body = body
        self.targets = targets
        self.dt = dt
        self.scan_every = max(1, scan_every)
        self.comms_delay = comms_delay
        self.comms_drop = comms_drop

    def clearance(self, pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Body clearance to obstacles (N,) and whether each robot is in contact with (within
        1 mm of, or overlapping) an obstacle or another robot (N,)."""
        clear = distance_to_shapes(pose[:, :2], self.shapes) - self.body.radius
        return clear, in_contact(pose, clear, self.body.radius)

    def move(self, pose: np.ndarray, v: np.ndarray, omega: np.ndarray) -> np.ndarray:
        """Poses after one step of (v, omega), contacts resolved if the body has them."""
        moved = integrate(pose, v, omega, self.dt)
        if not self.body.contact:
            return moved
        return resolve_contacts(
            pose, moved, self.body.radius, self.shapes.circles, self.shapes.segments
        )

    def run(
        self, start: np.ndarray, controller: Controller, steps: int, noise: Noise, sink: StepSink
    ) -> np.ndarray:
        """Simulate ``steps`` steps from ``start`` (N, 3); log steps 0..steps to ``sink``.

        Each logged row holds the state at ``t`` and the command applied over [t, t + dt].
        Returns the final poses.
        """
        pose = np.array(start, dtype=float)
        comms = Broadcasts(pose[:, :2], self.comms_delay, self.comms_drop, noise.comms)
        angles = self.lidar.angles
        scan = scan_pose = None
        for k in range(steps + 1):
            t = k * self.dt
            if k % TARGET_CHUNK == 0:
                chunk = np.arange(k, min(k + TARGET_CHUNK, steps + 1)) * self.dt
                targets = self.targets(chunk)
            if k % self.scan_every == 0:
                scan = self.lidar.scan(
                    pose, self.shapes, self.body.radius, noise.lidar, noisy=noise.lidar is not None
                )
                scan_pose = pose.copy()
            target = targets[k % TARGET_CHUNK]
            view = comms.exchange(pose[:, :2])
            assert scan is not None and scan_pose is not None  # step 0 scans
            obs = Observation(
                t, pose.copy(), scan, scan_pose, angles, self.lidar.range_min, target, view
            )
            cmd = controller(obs)
            b = self.body
            v, omega = saturate(cmd.v, cmd.omega, b.v_max, b.omega_max, b.wheel_separation or 0.0)
            clear, collided = self.clearance(pose)
            row = dict(zip(STATE_COLUMNS, (*pose.T, v, omega, *target.T), strict=True))
            row.update(cmd.diagnostics)
            row["clearance"] = clear
            row["collided"] = collided
            sink(t, row)
            if k < steps:
                pose = self.move(pose, v, omega)
        return pose
