"""The ``metrics:`` section: thresholds of the statistics the paper does not define."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from fpfm_cli.config.base import Point, PositiveFloat, Strict

FormationError = Literal["nearest", "assigned", "mean", "sum", "max"]
Pose = Literal["truth", "estimate"]


class MetricSettings(Strict):
    """Thresholds of the statistics the paper does not define (stuck, oscillation, success)."""

    stuck_e_t: PositiveFloat = Field(
        0.25,
        description="a robot is 'stuck' when its tracking error E_t exceeds this while it "
        "barely moves [m]",
    )
    stuck_speed: PositiveFloat = Field(
        0.02,
        description="the speed |v| below which a robot far from its target is stuck [m/s]",
    )
    stuck_window: PositiveFloat = Field(
        2.0,
        description="the trailing window over which net displacement below stuck_speed × "
        "window also counts as barely moving [s]",
    )
    omega_deadband: PositiveFloat = Field(
        0.05,
        description="ω sign changes count only between samples with |ω| above this [rad/s]",
    )
    success_tolerance: PositiveFloat = Field(
        0.2, description="how close a robot must come to its final target to arrive [m]"
    )
    success_grace: PositiveFloat = Field(
        20.0,
        description="the arrival deadline after the reference reaches the end of its path [s]",
    )
    regain_tolerance: PositiveFloat = Field(
        0.05,
        description="the formation is regained once every robot's E_f stays below this [m]",
    )
    gates: list[tuple[Point, Point]] = Field(
        [],
        description="segments [[x1, y1], [x2, y2]] every robot's path must cross to succeed "
        "(e.g. the gap between two posts), in metres",
    )
    formation_error: FormationError = Field(
        "nearest",
        description="E_f of robot i: |d_ij - d*_ij| for its nearest formation neighbour j "
        "(nearest, the FIS's d_neb1), for the next robot (assigned: R1->R2, ..., RN->R1), or the "
        "mean, sum or max over its formation neighbours",
    )
    pose: Pose = Field(
        "truth",
        description="the positions E_t and E_f (and their Table 1-2 statistics) are computed "
        "from: truth, the simulated pose; estimate, the robots' odometry as the paper's robots "
        "measured them (needs odometry:). Stuck time, arrival and contact use the truth either "
        "way",
    )
