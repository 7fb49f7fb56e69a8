"""The ``odometry:`` section: the robots' dead-reckoned pose estimate (wheel encoders and a
gyro, TurtleBot3 Burger figures; docs/reconstruction.md, "Odometry")."""

from __future__ import annotations

import math
from typing import Annotated

from pydantic import Field

from fpfm_cli.config.base import NonNegFloat, PositiveFloat, Strict

DEG = math.pi / 180  # rad per degree


class Odometry(Strict):
    """Wheel encoders and a gyro with seeded drift; the wheel separation is
    ``robot.wheel_separation``. Given (``odometry: {}`` for the defaults), the controller's own
    pose and the broadcasts to the neighbours are each robot's estimate."""

    ticks_per_rev: Annotated[int, Field(ge=1, strict=True)] = Field(
        4096, description="encoder ticks per wheel revolution (DYNAMIXEL XL430-W250-T)"
    )
    wheel_radius: PositiveFloat = Field(0.033, description="wheel radius [m]")
    gyro_noise: NonNegFloat = Field(
        0.01 * DEG, description="gyro white-noise density (0.01 deg/s/sqrt(Hz)) [rad/s/sqrt(Hz)]"
    )
    gyro_bias: NonNegFloat = Field(
        0.01 * DEG,
        description="standard deviation of each robot's gyro bias left after start-up"
        " calibration, drawn once per run (0.01 deg/s) [rad/s]",
    )
