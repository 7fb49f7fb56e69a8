"""The ``metrics:`` section: thresholds of the statistics the paper does not define."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from fpfm_cli.config.base import Point, PositiveFloat, Strict

FormationError = Literal["nearest", "assigned", "mean", "sum", "max"]
Pose = Literal["truth", "estimate"]
Window = Literal["whole_run", "path_end"]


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
    window: Window = Field(
        "whole_run",
        description="the steps E_t and E_f are summarised over (Tables 1-2: min, max, avg, "
        "accuracy): whole_run, to the end of the run as the paper's robots ran to t_max, or "
        "path_end, to the step at which the reference reaches the end of its path",
    )
    near_region: list[Point] | None = Field(
        None,
        min_length=3,
        description="a polygon [[x1, y1], [x2, y2], ...] within which a robot is near "
        "obstacles for the rates per metre (reversals_near_per_m, turning_near_per_m); none: "
        "while d_obs < r_obs, in metres",
    )
    near_floor: PositiveFloat = Field(
        0.1,
        description="the least distance the rates per metre near obstacles divide by, so that "
        "a robot stalled near an obstacle is not calm for travelling ~0 m [m]",
    )
