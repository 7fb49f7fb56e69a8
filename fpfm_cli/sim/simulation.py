"""The step loop: sense, communicate, let the controllers act, move, log.

The simulation knows nothing about how the robots decide: it hands each step's
:class:`~fpfm_cli.interfaces.Observation` to a controller and applies the
:class:`~fpfm_cli.interfaces.Command` it gets back.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from fpfm_cli.interfaces import BatchController, Command, Controller, Observation
from fpfm_cli.sim.comms import Broadcasts
from fpfm_cli.sim.contact import in_contact_runs, resolve_contacts_runs
from fpfm_cli.sim.geometry import (
    Shapes,
    Spans,
    Worlds,
    distance_to_shapes,
    stretches,
    world_spans,
)
from fpfm_cli.sim.lidar import LidarModel
from fpfm_cli.sim.odometry import Odometry, OdometryModel
from fpfm_cli.sim.row import ESTIMATE_COLUMNS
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
    """The random streams of one run, one per noise source (``odometry``: the gyro's, needed
    when the simulation has odometry)."""

    lidar: np.random.Generator | None
    comms: np.random.Generator
    odometry: np.random.Generator | None = None


StepSink = Callable[[float, dict[str, np.ndarray]], None]  # (t, column -> (N,))
BatchSink = Callable[[float, dict[str, np.ndarray]], None]  # (t, column -> (R, N))
Targets = Callable[[np.ndarray], np.ndarray]  # times (T,) -> targets (T, N, 2)


@dataclass(frozen=True)
class Site:
    """One static world of a batch's runs: its obstacles and its robots' moving targets."""

    shapes: Shapes
    targets: Targets


class PerRun:
    """R per-run controllers seen as one batch controller: run r's observation goes to
    controller r (any :class:`~fpfm_cli.interfaces.Controller`), the commands are stacked.
    A held scan reaches each controller as the same array object until the next scan."""

    def __init__(self, controllers: Sequence[Controller]) -> None:
        self.controllers = list(controllers)
        self._scan: np.ndarray | None = None
        self._held: list[tuple[np.ndarray, np.ndarray]] = []

    def batch(self, obs: Observation) -> Command:
        if obs.scan is not self._scan:
            self._scan, self._held = obs.scan, list(zip(obs.scan, obs.scan_pose, strict=True))
        cmds = [
            c(
                Observation(
                    obs.t,
                    obs.pose[r],
                    *self._held[r],
                    obs.scan_angles,
                    obs.range_min,
                    obs.target[r],
                    obs.neighbours[r],
                )
            )
            for r, c in enumerate(self.controllers)
        ]
        # a key some runs leave out this step is NaN for them, as in their traces alone
        names = dict.fromkeys(k for c in cmds for k in c.diagnostics)
        nan = np.full(len(obs.pose[0]), np.nan)
        return Command(
            np.stack([c.v for c in cmds]),
            np.stack([c.omega for c in cmds]),
            {k: np.stack([c.diagnostics.get(k, nan) for c in cmds]) for k in names},
        )


class Simulation:
    """N unicycle robots with LiDARs in a static world, following moving targets.

    :meth:`run_batch` advances R independent runs together, in one world or each in its own
    (one call per stage and step for all R × N robots; the stages that see the obstacles call
    their kernel once per stretch of runs in one world); every kernel computes a run's rows
    from that run's state alone, so each run's trace is the one it has when run alone.

    With ``odometry``, each robot's controller and broadcasts get its dead-reckoned pose
    (:mod:`fpfm_cli.sim.odometry`, from the true start pose) instead of the true one, and the
    trace logs it (``x_hat``, ``y_hat``, ``theta_hat``); the LiDAR still scans from the true
    pose.
    """

    def __init__(
        self,
        shapes: Shapes,
        lidar: LidarModel,
        body: Body,
        targets: Targets,
        dt: float,
        scan_every: int = 1,
        comms_delay: int = 0,
        comms_drop: float = 0.0,
        odometry: OdometryModel | None = None,
    ) -> None:
        self.shapes = shapes
        self.lidar = lidar
        self.body = body
        self.targets = targets
        self.dt = dt
        self.scan_every = max(1, scan_every)
        self.comms_delay = comms_delay
        self.comms_drop = comms_drop
        self.odometry = odometry

    def clearance(
        self, pose: np.ndarray, worlds: Worlds | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """Body clearance to obstacles and whether each robot is in contact with (within 1 mm
        of, or overlapping) an obstacle or another robot of its run: (N,) each for poses
        (N, 3), (R, N) for (R, N, 3); the obstacles ``worlds`` (one :class:`Shapes` or run r's
        at [r]), default the simulation's."""
        runs = pose if pose.ndim == 3 else pose[None]
        clear = np.empty(runs.shape[:2])
        for shapes, span in world_spans(self.shapes if worlds is None else worlds, len(runs)):
            points = runs[span, :, :2].reshape(-1, 2)
            clear[span] = distance_to_shapes(points, shapes).reshape(-1, runs.shape[1])
        clear -= self.body.radius
        collided = in_contact_runs(runs, clear, self.body.radius)
        return (clear, collided) if pose.ndim == 3 else (clear[0], collided[0])

    def move(
        self, pose: np.ndarray, v: np.ndarray, omega: np.ndarray, worlds: Worlds | None = None
    ) -> np.ndarray:
        """Poses (R, N, 3) after one step of (v, omega) (R, N), contacts with the obstacles
        ``worlds`` (as :meth:`clearance`'s) resolved if the body has them."""
        moved = integrate(pose.reshape(-1, 3), v.ravel(), omega.ravel(), self.dt)
        moved = moved.reshape(pose.shape)
        if not self.body.contact:
            return moved
        for s, span in world_spans(self.shapes if worlds is None else worlds, len(pose)):
            moved[span] = resolve_contacts_runs(
                pose[span], moved[span], self.body.radius, s.circles, s.segments, s.contact_bounds
            )
        return moved

    def run(
        self,
        start: np.ndarray,
        controller: Controller | BatchController,
        steps: int,
        noise: Noise,
        sink: StepSink,
    ) -> np.ndarray:
        """Simulate ``steps`` steps from ``start`` (N, 3); log steps 0..steps to ``sink``.

        Each logged row holds the state at ``t`` and the command applied over [t, t + dt].
        Returns the final poses. A controller with a ``batch`` method is called through it.
        """
        batch = controller if hasattr(controller, "batch") else PerRun([controller])

        def one(t: float, row: dict[str, np.ndarray]) -> None:
            sink(t, {k: v[0] for k, v in row.items()})

        start = np.asarray(start, dtype=float)
        return self.run_batch(start[None], batch, steps, [noise], one)[0]  # type: ignore[arg-type]

    def run_batch(
        self,
        starts: np.ndarray,
        controller: BatchController,
        steps: int,
        noises: Sequence[Noise],
        sink: BatchSink,
        sites: Sequence[Site] | None = None,
    ) -> np.ndarray:
        """:meth:`run` of R independent runs at once: ``starts`` (R, N, 3), run r drawing from
        ``noises[r]`` in world ``sites[r]`` (default: every run in the simulation's own;
        consecutive runs in one world share its kernel calls); ``controller.batch`` gets
        observations with a leading run axis and ``sink`` rows of (R, N) arrays. Returns the
        final poses (R, N, 3)."""
        pose = np.array(starts, dtype=float)
        n_runs, n = pose.shape[:2]
        if pose.shape != (n_runs, n, 3) or len(noises) != n_runs:
            raise ValueError(
                f"run_batch: expected starts (R, N, 3) and R noises, found "
                f"{pose.shape} and {len(noises)}"
            )
        odometry = None
        if self.odometry is not None:
            gyros = [z.odometry for z in noises]
            if any(g is None for g in gyros):
                raise ValueError("run_batch: odometry needs every run's Noise.odometry stream")
            odometry = Odometry(self.odometry, pose, gyros)  # type: ignore[arg-type]
        belief = pose if odometry is None else pose.copy()  # each robot's pose as it knows it
        comms = Broadcasts(
            belief[..., :2], self.comms_delay, self.comms_drop, [z.comms for z in noises]
        )
        if sites is not None and len(sites) != n_runs:
            raise ValueError(f"run_batch: expected {n_runs} sites, found {len(sites)}")
        sites = sites or [Site(self.shapes, self.targets)] * n_runs
        per_run = [site.shapes for site in sites]
        worlds = Spans(n_runs, tuple(world_spans(per_run, n_runs)))  # once, not every step
        noisy = noises[0].lidar is not None
        lidar_rngs = [z.lidar for z in noises]
        angles = self.lidar.angles
        b = self.body
        scan = scan_pose = None
        for k in range(steps + 1):
            t = k * self.dt
            if k % TARGET_CHUNK == 0:
                chunk = np.arange(k, min(k + TARGET_CHUNK, steps + 1)) * self.dt
                targets = np.empty((len(chunk), n_runs, n, 2))
                for site, span in stretches(sites):
                    targets[:, span] = site.targets(chunk)[:, None]
            if k % self.scan_every == 0:
                scan = self.lidar.scan(pose, worlds, b.radius, lidar_rngs, noisy=noisy)
                scan_pose = belief.copy()
            target = targets[k % TARGET_CHUNK]
            view = comms.exchange(belief[..., :2])
            assert scan is not None and scan_pose is not None  # step 0 scans
            obs = Observation(
                t, belief.copy(), scan, scan_pose, angles, self.lidar.range_min, target, view
            )
            cmd = controller.batch(obs)
            v, omega = saturate(
                np.ravel(cmd.v),
                np.ravel(cmd.omega),
                b.v_max,
                b.omega_max,
                b.wheel_separation or 0.0,
            )
            v, omega = v.reshape(n_runs, n), omega.reshape(n_runs, n)
            clear, collided = self.clearance(pose, worlds)
            columns = (
                pose[..., 0],
                pose[..., 1],
                pose[..., 2],
                v,
                omega,
                target[..., 0],
                target[..., 1],
            )
            row = dict(zip(STATE_COLUMNS, columns, strict=True))
            if odometry is not None:
                row.update(zip(ESTIMATE_COLUMNS, np.moveaxis(belief, -1, 0), strict=True))
            row.update(cmd.diagnostics)
            row["clearance"] = clear
            row["collided"] = collided
            sink(t, row)
            if k < steps:
                pose = self.move(pose, v, omega, worlds)
                belief = pose if odometry is None else odometry.step(v, omega, self.dt)
        return pose
