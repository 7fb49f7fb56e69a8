"""A controller of your own: go to the target, turn away from the nearest LiDAR reading.

Run it against the FIS (from the repository root, so that ``examples`` is importable)::

    fpfm compare narrow_passage --controllers fis,examples.my_controller:make

Every robot uses only its own row of the observation (its pose, its scan, its target), as a
decentralised controller must. Its one setting comes from the YAML, beside ``kind``::

    controller: {kind: examples.my_controller:make, avoid_distance: 0.4}
"""

from __future__ import annotations

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from fpfm_cli.config import Experiment
from fpfm_cli.experiment.controllers import ControllerEntry, settings_of
from fpfm_cli.experiment.scene import Scene
from fpfm_cli.interfaces import Command, Observation


class Settings(BaseModel):
    """Its keys under ``controller:`` (unknown keys are errors, as everywhere in the YAML)."""

    model_config = ConfigDict(extra="forbid")

    avoid_distance: float = Field(0.3, gt=0, description="turn away within this range [m]")


class GoToTarget:
    """Proportional heading control to the target, slowed and deflected near obstacles."""

    def __init__(self, v_max: float, omega_max: float, avoid_distance: float) -> None:
        self.v_max, self.omega_max, self.reach = v_max, omega_max, avoid_distance

    def __call__(self, obs: Observation) -> Command:
        theta = obs.pose[:, 2]  # (N,) headings, world frame [rad]
        to_target = obs.target - obs.pose[:, :2]  # (N, 2) [m]
        d_tar = np.hypot(to_target[:, 0], to_target[:, 1])
        # (N, B) [m]; REP 117: +inf no hit (stays inf), -inf closer than range_min
        ranges = np.where(obs.scan == -np.inf, obs.range_min, obs.scan)
        nearest = ranges.argmin(axis=1)  # (N,) beam index of the nearest reading
        d_obs = ranges[np.arange(len(ranges)), nearest]
        # the nearest reading's bearing, robot frame -> world frame
        away = obs.scan_angles[nearest] + obs.scan_pose[:, 2] + np.pi
        push = np.clip((self.reach - d_obs) / self.reach, 0.0, 1.0)  # 0 far, 1 touching
        heading = np.arctan2(
            to_target[:, 1] + push * np.sin(away), to_target[:, 0] + push * np.cos(away)
        )
        error = (heading - theta + np.pi) % (2 * np.pi) - np.pi
        omega = np.clip(2.0 * error, -self.omega_max, self.omega_max)
        v = np.minimum(self.v_max, 0.8 * d_tar) * np.maximum(np.cos(error), 0.0)
        return Command(v, omega, {"d_tar": d_tar, "d_obs": d_obs})


def _build(experiment: Experiment, scene: Scene) -> GoToTarget:
    """The factory: one controller for the whole team, from the experiment's settings."""
    robot, own = experiment.robot, settings_of(experiment, make)
    return GoToTarget(robot.v_max, robot.omega_max, own.avoid_distance)


# what `--controllers fis,examples.my_controller:make` names: the factory, the label reports
# use, the Command.diagnostics it logs as trace columns and the settings it reads
make = ControllerEntry(
    _build, label="go-to-target", diagnostics=("d_tar", "d_obs"), settings=Settings
)
