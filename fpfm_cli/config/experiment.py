"""The experiment schema: one YAML file describes one experiment.

Every setting the paper leaves open has a documented default here; the README lists
them. Loading turns any problem into one line per problem naming the file, the YAML
path of the field, what was expected and what was found (:class:`FpfmError`).
"""

from __future__ import annotations

import re
from typing import Annotated, Any, Literal, TypeVar, get_args

from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationInfo,
    field_validator,
    model_validator,
)

from fpfm_cli.config.base import (
    Coordinate,
    Extent,
    Finite,
    NonNegFloat,
    Point,
    PositiveFloat,
    Strict,
)
from fpfm_cli.config.fis import FisSpec
from fpfm_cli.config.metrics import MetricSettings
from fpfm_cli.config.occupancy import OccupancyGrid
from fpfm_cli.config.odometry import Odometry
from fpfm_cli.config.world import World

NAME = re.compile(r"^[A-Za-z_]\w*$")  # a registered controller, a diagnostic column
SPEC = re.compile(r"^[A-Za-z_][\w.]*:[A-Za-z_][\w.]*$")  # package.module:attr
MAX_NAME = 100  # characters of an experiment's name: it names files (.NAME.staging-PID, ...)
MAX_SEED = 2**62 - 1  # a base seed: the store's int64 with room for the seeds derived from it


class RobotModel(Strict):
    """TurtleBot3 Burger limits (ROBOTIS e-Manual); all overridable."""

    saturation: Literal["wheels", "box"] = Field(
        "wheels",
        description="wheels: each wheel's speed |v +- omega L/2| <= v_max, scaling (v, omega)"
        " together (keeps the curvature); box: |v| <= v_max and |omega| <= omega_max only",
    )
    v_max: PositiveFloat = Field(0.22, description="max |v| [m/s]")
    omega_max: PositiveFloat = Field(2.84, description="max |omega| [rad/s]")
    radius: PositiveFloat = Field(0.105, description="body radius [m]")
    wheel_separation: PositiveFloat = Field(0.160, description="wheel separation [m]")
    contact: bool = Field(
        True,
        description="true: a body stops at contact with an obstacle or another robot (the"
        " velocity component into it is removed); false: bodies pass through (contacts are"
        " recorded either way)",
    )


class Jitter(Strict):
    """Uniform start-pose jitter: x and y in [-xy, xy] m, theta in [-theta, theta] rad."""

    xy: NonNegFloat = Field(0.02, description="x and y each drawn from [-xy, xy] [m]")
    theta: NonNegFloat = Field(0.05, description="heading drawn from [-theta, theta] [rad]")


class RobotStart(Strict):
    """One robot's start pose [x, y, theta] and optional own jitter."""

    pose: tuple[Finite, Finite, Finite] = Field(description="x, y (m) and heading theta (rad)")
    jitter: Jitter | None = Field(None, description="this robot's jitter; none: robots.jitter")


class Robots(Strict):
    """How many robots and where they start.

    Either ``starts`` (explicit poses) or ``count``; without ``starts`` each robot
    starts ``start_behind`` metres behind its formation slot at the path's start.
    """

    count: Annotated[int, Field(ge=1, strict=True)] | None = Field(
        None, description="number of robots (without starts); `robots: 5` is short for it"
    )
    start_behind: NonNegFloat = Field(0.7, description="start offset behind the target [m]")
    jitter: Jitter = Field(Jitter(), description="start-pose jitter of every robot")
    starts: list[RobotStart] | None = Field(
        None, description="explicit start poses, one per robot (instead of start_behind)"
    )

    @model_validator(mode="after")
    def _count_matches_starts(self) -> Robots:
        if self.starts is not None:
            if not self.starts:
                raise ValueError("starts must list at least one robot")
            if self.count is not None and self.count != len(self.starts):
                raise ValueError(
                    f"count ({self.count}) must equal the number of starts ({len(self.starts)})"
                )
        return self


# --- sensing and communication ------------------------------------------------------------


class Lidar(Strict):
    """LDS-01: 360 beams at 1 deg, 0.12-3.5 m, 5 Hz (ROBOTIS Gazebo model: Gaussian 0.01 m)."""

    beams: Annotated[int, Field(ge=4, strict=True)] = Field(
        360, description="beams per scan, evenly spaced over the full turn"
    )
    range_min: PositiveFloat = Field(0.12, description="closer readings are -inf (REP 117) [m]")
    range_max: PositiveFloat = Field(3.5, description="farther readings are +inf [m]")
    noise: Literal["none", "gaussian", "lds01"] = Field(
        "gaussian",
        description="range noise: none; gaussian with sigma; lds01, ROBOTIS' range-dependent"
        " error bands",
    )
    sigma: NonNegFloat = Field(0.01, description="standard deviation of gaussian noise [m]")
    rate: PositiveFloat = Field(5.0, description="scans per second, each held until the next [Hz]")

    @property
    def noisy(self) -> bool:
        """Whether scans get noise (``lds01`` is range-dependent; ``gaussian`` needs sigma > 0)."""
        return self.noise == "lds01" or (self.noise == "gaussian" and self.sigma > 0)

    @model_validator(mode="after")
    def _range_order(self) -> Lidar:
        if self.range_min >= self.range_max:
            raise ValueError(
                f"range_min ({self.range_min}) must be smaller than range_max ({self.range_max})"
            )
        return self


class Comms(Strict):
    """Position broadcasts over WLAN (paper Section 4.2): delay and loss."""

    delay: NonNegFloat = Field(
        0.0, description="broadcast delay, a whole number of steps of dt [s]"
    )
    delay_steps: Annotated[int, Field(ge=0)] | None = Field(
        None, description="broadcast delay in steps (instead of seconds)"
    )
    drop: Annotated[float, Field(ge=0, lt=1)] = Field(
        0.0, description="probability that one message to one robot is lost"
    )

    @model_validator(mode="after")
    def _one_delay(self) -> Comms:
        if self.delay_steps is not None and self.delay > 0:
            raise ValueError("give delay (seconds) or delay_steps, not both")
        return self


# --- reference path and formation ---------------------------------------------------------


class LinePath(Strict):
    """A straight line from ``start`` to ``end``."""

    type: Literal["line"]
    start: Point = Field(description="first point (x, y) [m]")
    end: Point = Field(description="last point (x, y) [m]")

    @model_validator(mode="after")
    def _has_length(self) -> LinePath:
        if self.start == self.end:
            raise ValueError("start and end must differ")
        return self


class SinePath(Strict):
    """y = y0 + amplitude * sin(2 pi (x - x0) / wavelength) for x in [x0, x0 + length]."""

    type: Literal["sine"]
    start: Point = Field((0.0, 0.0), description="(x0, y0) [m]")
    length: Extent = Field(description="extent along x [m]")
    amplitude: Coordinate = Field(description="peak offset in y [m]")
    wavelength: PositiveFloat = Field(description="period along x [m]")


class WaypointPath(Strict):
    """A polyline through the given points."""

    type: Literal["waypoints"]
    points: list[Point] = Field(min_length=2, description="the corners (x, y) in order [m]")

    @model_validator(mode="after")
    def _has_length(self) -> WaypointPath:
        if all(p == self.points[0] for p in self.points):
            raise ValueError("points must not all coincide (the path needs a length)")
        return self


PathSpec = Annotated[LinePath | SinePath | WaypointPath, Field(discriminator="type")]


def union_tags(union: Any) -> tuple[str, ...]:
    """The ``type`` tags of a discriminated union (``Obstacle``, ``PathSpec``), in order."""
    members = get_args(get_args(union)[0])
    return tuple(get_args(m.model_fields["type"].annotation)[0] for m in members)


class Reference(Strict):
    """The moving target: a point travelling along ``path`` at ``speed``."""

    path: PathSpec = Field(description="the path: a mapping whose type is line, sine or waypoints")
    speed: PositiveFloat = Field(0.05, description="reference speed [m/s]")


class Formation(Strict):
    """Formation slots in the path frame (x forward, y left), centred on the reference point."""

    shape: Literal["triangle", "line", "wedge", "grid", "circle", "custom"] = Field(
        "triangle",
        description="triangle: 3 robots, equilateral, apex ahead; line: abreast, across the"
        " path; wedge: a V behind a leader, arms at 30 deg to the path; grid: rows of"
        " ceil(sqrt N) across the path; circle: a regular polygon; custom: the slots"
        " of formation.offsets, as given",
    )
    r_form: PositiveFloat = Field(0.5, description="formation range r^F of Eq. (3) [m]")
    offsets: list[Point] | None = Field(
        None, description="per-robot slot (x forward, y left) for shape: custom [m]"
    )
    count: Annotated[int, Field(ge=1)] | None = Field(
        None, description="number of robots, when robots gives none"
    )
    neighbours: Literal["formation", "all"] = Field(
        "formation",
        description="formation: pairs whose slots are r_form apart (within 5 %); all: every pair",
    )

    @model_validator(mode="after")
    def _offsets_iff_custom(self) -> Formation:
        if (self.shape == "custom") != (self.offsets is not None):
            raise ValueError("offsets are required for shape 'custom' and only for it")
        return self


# --- controller ---------------------------------------------------------------------------


class Gains(Strict):
    """Constant potential-field gains of Eq. (4) (the fixed-gain baseline)."""

    k_tar: NonNegFloat = Field(description="target gain of Eq. (4)")
    k_obs: NonNegFloat = Field(description="obstacle gain of Eq. (4)")
    k_form: NonNegFloat = Field(description="formation gain of Eq. (4)")


class Perception(Strict):
    """How a scan becomes the M obstacles of Eq. (4)."""

    model: Literal["grouped", "per_beam"] = Field(
        "per_beam",
        description="per_beam: every reading within r_obs is an obstacle of Eq. (2)'s sum (the"
        " paper's up to 360); grouped: the nearest point of each contiguous beam group",
    )
    jump: PositiveFloat = Field(0.15, description="range jump that splits a group [m]")
    neighbour_margin: NonNegFloat = Field(
        0.05, description="beams within body radius + margin of a neighbour are dropped [m]"
    )


class PotentialField(Strict):
    """The settings of the potential-field controllers ``fis`` and ``fixed`` (paper Section 3):
    the FIS-PFM and the fixed-gain baseline of Eq. (4)."""

    r_tar: PositiveFloat = Field(0.3, description="target tracking range r^T of Eq. (1) [m]")
    r_obs: PositiveFloat = Field(0.3, description="obstacle detecting range r^O of Eq. (2) [m]")
    k_v: PositiveFloat = Field(
        2.0, description="speed gain: v = min(v_max, k_v |u|) max(cos e, 0) [1/s]"
    )
    k_omega: PositiveFloat = Field(
        3.0, description="turn gain: omega = sat(k_omega e), e the heading error [1/s]"
    )
    epsilon: PositiveFloat = Field(1e-3, description="distance floor of Eqs. (2)-(3) [m]")
    force_clip: PositiveFloat = Field(
        50.0, description="max magnitude of any one force of Eqs. (1)-(3) (never inf)"
    )
    blend: NonNegFloat = Field(
        0.0, description="width of a continuous blend of Eq. (3) above r_form; 0: the paper's [m]"
    )
    gains: Gains | Literal["fis_free_space"] = Field(
        "fis_free_space",
        description="fixed gains, or the FIS output in formation in free space (d_tar = 0,"
        " d_obs = inf, neighbours at r_form)",
    )
    perception: Perception = Field(Perception(), description="scan -> obstacles of Eq. (2)")
    fis: FisSpec | None = Field(
        None,
        description="membership functions and rules (Figure 4); none: derived from r_form,"
        " r_tar, r_obs. A variable given here replaces that variable whole, rules the rule"
        " list (fpfm fis show prints the FIS in force)",
    )


Settings = TypeVar("Settings", bound=BaseModel)


class ControllerSpec(Strict):
    """Which controller every robot runs, and the settings of the controllers that run.

    Beside ``kind``, the keys are the settings of the controllers in force, each controller's
    own model (a registry entry's ``settings``: the potential-field ones for ``fis`` and
    ``fixed``) validating its keys when the experiment is loaded
    (:func:`fpfm_cli.experiment.loading.parse_experiment`, which fills in their defaults;
    ``fis``, the PFM's FIS override, is kept apart); :meth:`settings` reads them.
    """

    model_config = ConfigDict(extra="allow")

    kind: str = Field(
        "fis",
        description="a registered controller (fis, fixed) or package.module:attr naming a"
        " ControllerEntry or factory (docs/controllers.md); the other keys of this section"
        " are the settings of the controllers that run (below: those of fis and fixed)",
    )

    @field_validator("kind")
    @classmethod
    def _kind_form(cls, kind: str) -> str:
        # the registry (fpfm_cli.experiment.controllers) is checked when the experiment is loaded
        if not (NAME.match(kind) or SPEC.match(kind)):
            raise ValueError(f"expected a controller name or package.module:attr, found {kind!r}")
        return kind

    def settings(self, model: type[Settings]) -> Settings:
        """The settings ``model`` declares, from this section's keys (its defaults for the keys
        the YAML leaves out); pydantic's ValidationError if a value is not valid."""
        given = self.model_extra or {}
        return model.model_validate({k: v for k, v in given.items() if k in model.model_fields})


# --- experiment ---------------------------------------------------------------------------


class Experiment(Strict):
    """One experiment: world, robots, reference, controller and seeds."""

    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]*$", max_length=MAX_NAME)] = (
        Field(
            description="letters, digits, _ . - (first a letter or digit; at most 100); names the"
            " output folder"
        )
    )
    description: str = Field("", description="free text (fpfm list shows it)")
    paper: dict[str, str] = Field({}, description="paper section, figures, tables (free text)")
    dt: PositiveFloat = Field(0.1, description="time step [s]")
    duration: PositiveFloat | None = Field(
        None, description="simulated time; none: path length / speed + 20 s [s]"
    )
    runs: Annotated[int, Field(ge=1, strict=True)] = Field(5, description="seeded runs")
    seed: Annotated[int, Field(ge=0, le=MAX_SEED, strict=True)] = Field(
        0, description="base seed: run k draws from SeedSequence(seed, spawn_key=(k,))"
    )
    robots: Robots = Field(Robots(), description="how many robots and where they start")
    robot: RobotModel = Field(RobotModel(), description="the TurtleBot3 Burger's limits")
    world: World = Field(World(), description="obstacles, an occupancy-grid map and arena bounds")
    lidar: Lidar = Field(Lidar(), description="the LDS-01 LiDAR of every robot")
    reference: Reference = Field(description="the moving reference point the formation follows")
    formation: Formation = Field(Formation(), description="the formation's slots and neighbours")
    comms: Comms = Field(Comms(), description="position broadcasts between robots")
    odometry: Odometry | None = Field(
        None,
        description="each robot's dead-reckoned pose, what its controller and its broadcasts"
        " use (odometry: {} for the TurtleBot3 Burger's figures); none: the true pose",
    )
    controller: ControllerSpec = Field(
        ControllerSpec(), description="the controller of every robot"
    )
    metrics: MetricSettings = Field(
        MetricSettings(), description="thresholds of the statistics the paper leaves open"
    )
    _fis_override: dict[str, Any] | None = PrivateAttr(None)  # the YAML's controller.fis
    _fis: FisSpec | None = PrivateAttr(None)  # the FIS in force (resolved at load time)
    _in_force: tuple[str, ...] = PrivateAttr(())  # the controllers that run (set at load time)
    _occupancy: OccupancyGrid | None = PrivateAttr(None)  # world.map, read at load time

    @model_validator(mode="before")
    @classmethod
    def _robots_shorthand(cls, data: Any) -> Any:
        if isinstance(data, dict) and isinstance(data.get("robots"), int):
            data = {**data, "robots": {"count": data["robots"]}}
        return data

    @field_validator("metrics")
    @classmethod
    def _estimate_needs_odometry(
        cls, metrics: MetricSettings, info: ValidationInfo
    ) -> MetricSettings:
        # odometry is validated first; missing from info.data, it failed (its own error)
        if metrics.pose == "estimate" and "odometry" in info.data and not info.data["odometry"]:
            raise ValueError("pose: estimate needs an odometry: section (odometry: {})")
        return metrics

    @property
    def n_robots(self) -> int:
        """Number of robots: explicit starts, else robots.count, else formation, else 3."""
        if self.robots.starts is not None:
            return len(self.robots.starts)
        if self.robots.count is not None:
            return self.robots.count
        if self.formation.offsets is not None:
            return len(self.formation.offsets)
        return self.formation.count or 3

    @property
    def steps(self) -> int:
        """Number of simulation steps."""
        assert self.duration is not None
        return round(self.duration / self.dt)

    @property
    def in_force(self) -> tuple[str, ...]:
        """The controllers whose settings this experiment's runs use: those the command runs
        (``--controller``, ``--controllers``), else ``controller.kind``."""
        return self._in_force or (self.controller.kind,)

    @property
    def fis(self) -> FisSpec:
        """The FIS in force (resolved at load time)."""
        assert self._fis is not None
        return self._fis

    @property
    def occupancy(self) -> OccupancyGrid | None:
        """The grid of ``world.map`` (read at load time), None without a map."""
        if self.world.map is not None and self._occupancy is None:
            raise ValueError("world.map: not read yet (load the experiment with load_experiment)")
        return self._occupancy
