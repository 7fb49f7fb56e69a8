"""The ``odometry:`` section: the robots' dead-reckoned pose estimate (wheel encoders and a
gyro, TurtleBot3 Burger figures; docs/reconstruction.md, "Odometry")."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from fpfm_cli.config.base import NonNegFloat, PositiveFloat, Strict


class Odometry(Strict):
    """Wheel encoders and a gyro with seeded drift; the wheel separation is
    ``robot.wheel_separation``. Given (``odometry: {}`` for the defaults), the controller's own
    pose and the broadcasts to the neighbours are each robot's estimate. The gyro's figures are
    in degrees, as the MPU9250 data sheet gives them (the simulator's are in radians:
    :class:`fpfm_cli.sim.odometry.OdometryModel`)."""

    ticks_per_rev: Annotated[int, Field(ge=1, strict=True)] = Field(
        4096, description="encoder ticks per wheel revolution (DYNAMIXEL XL430-W250-T)"
    )
    wheel_radius: PositiveFloat = Field(0.033, description="wheel radius [m]")
    gyro_noise: NonNegFloat = Field(
        0.01, description="gyro white-noise density, as data sheets give it [deg/s/sqrt(Hz)]"
    )
    gyro_bias: NonNegFloat = Field(
        0.01,
        description="standard deviation of each robot's gyro bias left after start-up"
        " calibration, drawn once per run, as data sheets give it [deg/s]",
    )
