"""The experiment schema: one YAML file describes one experiment.

Every setting the paper leaves open has a documented default here; the README lists
them. Loading turns any problem into one line per problem naming the file, the YAML
path of the field, what was expected and what was found (:class:`FpfmError`).
"""

from __future__ import annotations

import math
import reprlib
from pathlib import Path
from typing import Annotated, Any, Literal

import yaml
from pydantic import (
    BaseModel,
    ConfigDict,
    Field,
    PrivateAttr,
    ValidationError,
    field_validator,
    model_validator,
)

from fpfm_cli.analysis.metrics import MetricSettings
from fpfm_cli.control.fis import FisSpec, resolve_fis
from fpfm_cli.errors import FpfmError, problem

PositiveFloat = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegFloat = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]
Point = tuple[Finite, Finite]


class Strict(BaseModel):
    """Base model: unknown keys are errors, values are validated on assignment."""

    model_config = ConfigDict(extra="forbid", validate_assignment=True)


# --- robots -------------------------------------------------------------------------------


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

    xy: NonNegFloat = 0.02
    theta: NonNegFloat = 0.05


class RobotStart(Strict):
    """One robot's start pose [x, y, theta] and optional own jitter."""

    pose: tuple[Finite, Finite, Finite]
    jitter: Jitter | None = None


class Robots(Strict):
    """How many robots and where they start.

    Either ``starts`` (explicit poses) or ``count``; without ``starts`` each robot
    starts ``start_behind`` metres behind its formation slot at the path's start.
    """

    count: Annotated[int, Field(ge=1, strict=True)] | None = None
    start_behind: NonNegFloat = Field(0.7, description="start offset behind the target [m]")
    jitter: Jitter = Jitter()
    starts: list[RobotStart] | None = None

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


# --- world --------------------------------------------------------------------------------


class Circle(Strict):
    """A round post: centre and radius [m]."""

    type: Literal["circle"]
    center: Point
    radius: PositiveFloat


class Wall(Strict):
    """A wall from ``start`` to ``end``; zero thickness is a line the LiDAR sees."""

    type: Literal["wall"]
    start: Point
    end: Point
    thickness: NonNegFloat = 0.0

    @model_validator(mode="after")
    def _has_length(self) -> Wall:
        if self.start == self.end:
            raise ValueError("start and end must differ")
        return self


class Box(Strict):
    """A rectangle: centre, size [width, height] and rotation angle [rad]."""

    type: Literal["box"]
    center: Point
    size: tuple[PositiveFloat, PositiveFloat]
    angle: Finite = 0.0


class Polygon(Strict):
    """A simple polygon given by its vertices (closed automatically; a last vertex that
    repeats the first is the same polygon written closed)."""

    type: Literal["polygon"]
    points: list[Point] = Field(min_length=3)

    @field_validator("points")
    @classmethod
    def _open(cls, points: list[tuple[float, float]]) -> list[tuple[float, float]]:
        if len(points) > 3 and points[-1] == points[0]:
            return points[:-1]
        return points


Obstacle = Annotated[Circle | Wall | Box | Polygon, Field(discriminator="type")]


class World(Strict):
    """Obstacles and optional arena bounds [xmin, ymin, xmax, ymax] (drawn as walls)."""

    bounds: tuple[Finite, Finite, Finite, Finite] | None = None
    obstacles: list[Obstacle] = []

    @field_validator("bounds")
    @classmethod
    def _bounds_ordered(cls, v: tuple[float, ...] | None) -> tuple[float, ...] | None:
        if v is not None and not (v[0] < v[2] and v[1] < v[3]):
            raise ValueError(
                "bounds must be [xmin, ymin, xmax, ymax] with xmin < xmax, ymin < ymax"
            )
        return v


# --- sensing and communication ------------------------------------------------------------


class Lidar(Strict):
    """LDS-01: 360 beams at 1 deg, 0.12-3.5 m, 5 Hz (ROBOTIS Gazebo model: Gaussian 0.01 m)."""

    beams: Annotated[int, Field(ge=4, strict=True)] = 360
    range_min: PositiveFloat = 0.12
    range_max: PositiveFloat = 3.5
    noise: Literal["none", "gaussian", "lds01"] = "gaussian"
    sigma: NonNegFloat = 0.01
    rate: PositiveFloat = Field(5.0, description="scan rate [Hz]; held between scans")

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

    delay: NonNegFloat = Field(0.0, description="broadcast delay [s], rounded to whole steps")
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
    start: Point
    end: Point

    @model_validator(mode="after")
    def _has_length(self) -> LinePath:
        if self.start == self.end:
            raise ValueError("start and end must differ")
        return self


class SinePath(Strict):
    """y = y0 + amplitude * sin(2 pi (x - x0) / wavelength) for x in [x0, x0 + length]."""

    type: Literal["sine"]
    start: Point = (0.0, 0.0)
    length: PositiveFloat
    amplitude: Finite
    wavelength: PositiveFloat


class WaypointPath(Strict):
    """A polyline through the given points."""

    type: Literal["waypoints"]
    points: list[Point] = Field(min_length=2)

    @model_validator(mode="after")
    def _has_length(self) -> WaypointPath:
        if all(p == self.points[0] for p in self.points):
            raise ValueError("points must not all coincide (the path needs a length)")
        return self


PathSpec = Annotated[LinePath | SinePath | WaypointPath, Field(discriminator="type")]


class Reference(Strict):
    """The moving target: a point travelling along ``path`` at ``speed``."""

    path: PathSpec
    speed: PositiveFloat = Field(0.05, description="reference speed [m/s]")


class Formation(Strict):
    """Formation slots in the path frame (x forward, y left), centred on the reference point."""

    shape: Literal["triangle", "line", "wedge", "grid", "circle", "custom"] = "triangle"
    r_form: PositiveFloat = Field(0.5, description="formation range r^F of Eq. (3) [m]")
    offsets: list[Point] | None = Field(None, description="per-robot offsets for shape: custom")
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

    k_tar: NonNegFloat
    k_obs: NonNegFloat
    k_form: NonNegFloat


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


class ControllerSpec(Strict):
    """The FIS-PFM controller (paper Section 3) or the fixed-gain baseline."""

    kind: Literal["fis", "fixed"] = "fis"
    r_tar: PositiveFloat = Field(0.3, description="target tracking range r^T of Eq. (1) [m]")
    r_obs: PositiveFloat = Field(0.3, description="obstacle detecting range r^O of Eq. (2) [m]")
    k_v: PositiveFloat = Field(2.0, description="v = min(v_max, k_v |u|) max(cos e, 0)")
    k_omega: PositiveFloat = Field(3.0, description="omega = sat(k_omega e)")
    epsilon: PositiveFloat = Field(1e-3, description="distance floor of Eqs. (2)-(3) [m]")
    force_clip: PositiveFloat = Field(50.0, description="max magnitude of any one force")
    blend: NonNegFloat = Field(
        0.0, description="width of a continuous blend of Eq. (3) above r_form [m]; 0 = paper"
    )
    gains: Gains | Literal["fis_free_space"] = Field(
        "fis_free_space",
        description="fixed gains, or the FIS output in formation in free space (d_tar = 0,"
        " d_obs = inf, neighbours at r_form)",
    )
    perception: Perception = Perception()
    fis: FisSpec | None = Field(None, description="membership functions and rules (Figure 4)")


# --- experiment ---------------------------------------------------------------------------


class Experiment(Strict):
    """One experiment: world, robots, reference, controller and seeds."""

    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]*$")]
    description: str = ""
    paper: dict[str, str] = Field({}, description="paper section, figures, tables (free text)")
    dt: PositiveFloat = Field(0.1, description="time step [s]")
    duration: PositiveFloat | None = Field(
        None, description="simulated time [s]; default: path length / speed + 20 s"
    )
    runs: Annotated[int, Field(ge=1, strict=True)] = 5
    seed: Annotated[int, Field(ge=0, strict=True)] = 0
    robots: Robots = Robots()
    robot: RobotModel = RobotModel()
    world: World = World()
    lidar: Lidar = Lidar()
    reference: Reference
    formation: Formation = Formation()
    comms: Comms = Comms()
    controller: ControllerSpec = ControllerSpec()
    metrics: MetricSettings = MetricSettings()
    _fis_override: dict[str, Any] | None = PrivateAttr(None)  # the YAML's controller.fis

    @model_validator(mode="before")
    @classmethod
    def _robots_shorthand(cls, data: Any) -> Any:
        if isinstance(data, dict) and isinstance(data.get("robots"), int):
            data = {**data, "robots": {"count": data["robots"]}}
        return data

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
    def fis(self) -> FisSpec:
        """The FIS in force (resolved at load time)."""
        assert self.controller.fis is not None
        return self.controller.fis


# --- loading ------------------------------------------------------------------------------

_UNION_TAGS = {"circle", "wall", "box", "polygon", "line", "sine", "waypoints"}


def format_loc(loc: tuple[int | str, ...]) -> str:
    """``('robots', 'starts', 2, 'pose')`` -> ``robots.starts[2].pose`` (union tags dropped)."""
    out = ""
    for i, part in enumerate(loc):
        if isinstance(part, int):
            out += f"[{part}]"
        elif (
            part in _UNION_TAGS and i > 0 and (isinstance(loc[i - 1], int) or loc[i - 1] == "path")
        ) or part.startswith("function-") or part in ("tagged-union",):
            continue
        else:
            out += f".{part}" if out else part
    return out


def validation_lines(source: str, exc: ValidationError, prefix: tuple = ()) -> list[str]:
    """One line per pydantic error: file, field path, what was expected, what was found."""
    lines = []
    for err in exc.errors(include_url=False):
        loc, kind, msg = prefix + tuple(err["loc"]), err["type"], err["msg"]
        where = format_loc(loc)
        if kind == "extra_forbidden":
            lines.append(f"{source}: {where}: unknown key (see fpfm validate FILE --resolved)")
        elif kind == "missing" and isinstance(loc[-1], int):
            parent = format_loc(loc[:-1])
            lines.append(f"{source}: {parent}: too few items (item {loc[-1]} missing)")
        elif kind == "missing":
            lines.append(f"{source}: {where}: required field is missing")
        elif kind.startswith("union_tag"):
            tags = "line, sine, waypoints" if "path" in loc else "circle, wall, box, polygon"
            found = err["input"].get("type") if isinstance(err["input"], dict) else err["input"]
            lines.append(problem(source, where, f"a 'type' key, one of {tags}", found))
        elif kind == "value_error":
            text = msg.removeprefix("Value error, ")
            lines.append(f"{source}: {where}: {text}, found {_short(err.get('input'))!r}")
        else:
            text = msg.removeprefix("Input should be ").removeprefix("Input ")
            expected = text[0].lower() + text[1:]
            lines.append(problem(source, where, expected, _short(err.get("input"))))
    return lines


_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxlist, _REPR.maxdict, _REPR.maxstring = 3, 6, 6, 40


def _short(value: Any) -> Any:
    """``value``, or its repr cut to about 60 characters (never the repr of a huge value)."""
    if isinstance(value, str | int | float | bool) and len(repr(value)) <= 60:
        return value
    text = _REPR.repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


MAX_YAML_NODES = 1_000_000  # values in a file once its aliases are expanded


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader that refuses duplicate keys."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        seen: dict[Any, int] = {}
        for key_node, _ in node.value:
            if key_node.tag == "tag:yaml.org,2002:merge":
                continue
            key = self.construct_object(key_node, deep=deep)
            try:
                if key in seen:
                    raise yaml.constructor.ConstructorError(
                        None, None, f"duplicate key {key!r} (first on line {seen[key]})",
                        key_node.start_mark)
                seen[key] = key_node.start_mark.line + 1
            except TypeError:  # an unhashable key: the base class says so
                break
        return super().construct_mapping(node, deep=deep)


def _expanded_size(root: yaml.Node) -> int:
    """Number of values ``root`` stands for with every alias expanded (memoised: a billion-
    value alias bomb is counted in a few steps); ValueError for a recursive alias."""
    sizes: dict[int, int] = {}
    stack: list[tuple[yaml.Node, bool]] = [(root, False)]
    while stack:
        node, children_done = stack.pop()
        if id(node) in sizes and sizes[id(node)] >= 0:
            continue
        children = ([c for pair in node.value for c in pair] if isinstance(node, yaml.MappingNode)
                    else node.value if isinstance(node, yaml.SequenceNode) else [])
        if children_done:
            sizes[id(node)] = 1 + sum(sizes[id(c)] for c in children)
            continue
        if sizes.get(id(node)) == -1:
            raise ValueError("a recursive alias (a value that contains itself)")
        sizes[id(node)] = -1
        stack.append((node, True))
        for child in children:
            if sizes.get(id(child)) == -1:
                raise ValueError("a recursive alias (a value that contains itself)")
            if id(child) not in sizes:
                stack.append((child, False))
    return sizes[id(root)]


def _parse_yaml(text: str) -> Any:
    """``yaml.safe_load`` without duplicate keys, recursive aliases or alias bombs."""
    loader = _Loader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None
        size = _expanded_size(node)
        if size > MAX_YAML_NODES:
            raise ValueError(f"{size:,} values once its aliases are expanded; at most "
                             f"{MAX_YAML_NODES:,}")
        return loader.construct_document(node)
    finally:
        loader.dispose()


def read_yaml(path: Path) -> dict[str, Any]:
    """Read a YAML mapping, turning every I/O and syntax problem into an FpfmError."""
    source = str(path)
    if not path.exists():
        raise FpfmError(f"{source}: file not found")
    if path.is_dir():
        raise FpfmError(f"{source}: expected a YAML file, found a directory")
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise FpfmError(f"{source}: cannot read file ({exc.__class__.__name__}: {exc})") from None
    try:
        data = _parse_yaml(text)
    except ValueError as exc:
        raise FpfmError(f"{source}: not a usable YAML file: {exc}") from None
    except RecursionError:
        raise FpfmError(f"{source}: not a usable YAML file: nested too deeply") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        at = f"line {mark.line + 1}, column {mark.column + 1}: " if mark else ""
        what = getattr(exc, "problem", None) or str(exc).splitlines()[0]
        raise FpfmError(f"{source}: not valid YAML: {at}{what}") from None
    if data is None:
        raise FpfmError(
            f"{source}: file is empty: expected an experiment mapping (name, reference, ...)"
        )
    if not isinstance(data, dict):
        raise FpfmError(
            problem(source, "", "a mapping of settings at the top level", type(data).__name__)
        )
    return data


def parse_experiment(data: dict[str, Any], source: str) -> Experiment:
    """Validate a settings mapping, resolve defaults (duration, FIS) and check the scene."""
    data = dict(data)
    controller = data.get("controller")
    fis_override = None
    if isinstance(controller, dict) and "fis" in controller:
        controller = dict(controller)
        fis_override = controller.pop("fis")
        data["controller"] = controller
    try:
        exp = Experiment.model_validate(data)
    except ValidationError as exc:
        raise FpfmError(validation_lines(source, exc)) from None
    if fis_override is not None and not isinstance(fis_override, dict):
        raise FpfmError(problem(source, "controller.fis", "a mapping", type(fis_override).__name__))
    try:
        c = exp.controller
        fis = resolve_fis(fis_override, exp.formation.r_form, c.r_tar, c.r_obs)
    except ValidationError as exc:
        raise FpfmError(validation_lines(source, exc, ("controller", "fis"))) from None
    exp.controller.fis = fis
    exp._fis_override = fis_override
    problems = _bool_problems(data, resolved_dict(exp)) + _finite_problems(resolved_dict(exp))
    if problems:
        raise FpfmError([f"{source}: {p}" for p in problems])
    _bound(exp, source)
    from fpfm_cli.scene import check_scene

    problems = check_scene(exp)
    if problems:
        raise FpfmError([f"{source}: {p}" for p in problems])
    return exp


def _bool_problems(raw: Any, resolved: Any, where: str = "") -> list[str]:
    """Where the YAML gives true/false for what the schema read as a number."""
    if isinstance(raw, bool):
        if isinstance(resolved, int | float) and not isinstance(resolved, bool):
            return [problem(where, "", "a number", raw).removeprefix(": ")]
        return []
    pairs: list[tuple[str, Any, Any]] = []
    if isinstance(raw, dict) and isinstance(resolved, dict):
        pairs = [(f"{where}.{k}" if where else str(k), v, resolved[k])
                 for k, v in raw.items() if k in resolved]  # fmt: skip
    elif isinstance(raw, list) and isinstance(resolved, list | tuple):
        pairs = [(f"{where}[{i}]", v, r)
                 for i, (v, r) in enumerate(zip(raw, resolved, strict=False))]
    return [line for w, v, r in pairs for line in _bool_problems(v, r, w)]


def _finite_problems(resolved: Any, where: str = "") -> list[str]:
    """Where a resolved setting is not a finite number (e.g. a metrics window of .inf)."""
    if isinstance(resolved, float):
        return [] if math.isfinite(resolved) else [problem(where, "", "a finite number",
                                                              resolved).removeprefix(": ")]
    items = (resolved.items() if isinstance(resolved, dict)
             else enumerate(resolved) if isinstance(resolved, list) else ())
    return [line for k, v in items
            for line in _finite_problems(v, f"{where}[{k}]" if isinstance(k, int)
                                         else f"{where}.{k}" if where else k)]  # fmt: skip


def _bound(exp: Experiment, source: str) -> None:
    """Fill the default duration and check every derived count before anything allocates it:
    duration/dt, 1/(rate dt), delay/dt, path samples, and one run's memory."""
    from fpfm_cli import limits
    from fpfm_cli.sim.reference import SINE_SAMPLES_PER_METRE, ReferencePath

    path = exp.reference.path
    if path.type == "sine":
        limits.check_path_samples(source, path.length * SINE_SAMPLES_PER_METRE)
    if exp.duration is None:
        length = ReferencePath.from_spec(path).length
        exp.duration = math.ceil(length / exp.reference.speed + 20.0)
    limits.check_steps(source, exp.duration, exp.dt)
    steps = exp.duration / exp.dt
    if steps < 1:
        return  # check_scene says: at least one step
    per_scan = 1.0 / (exp.lidar.rate * exp.dt) if exp.lidar.rate * exp.dt > 0 else math.inf
    if not per_scan <= steps + 1:
        raise FpfmError(problem(source, "lidar.rate", f"at least one scan per run (>= 1 / "
                                f"duration = {1 / exp.duration:.3g} Hz)", exp.lidar.rate))
    delay = exp.comms.delay_steps if exp.comms.delay_steps is not None else (
        exp.comms.delay / exp.dt)  # fmt: skip
    if not delay <= steps:
        raise FpfmError(problem(source, "comms.delay", f"at most the duration "
                                f"({exp.duration:g} s = {steps:.0f} steps)",
                                exp.comms.delay_steps or exp.comms.delay))
    limits.check_run(source, exp)


def load_experiment(name_or_path: str | Path) -> Experiment:
    """Load and validate an experiment YAML (a path, or a bundled experiment's name)."""
    from fpfm_cli.catalog import resolve_experiment

    path = resolve_experiment(str(name_or_path))
    return parse_experiment(read_yaml(path), str(path))


def resolved_dict(exp: Experiment) -> dict[str, Any]:
    """The experiment with every default filled in, JSON/YAML-ready, except the FIS: its sets
    derive from r_form, r_tar and r_obs, so ``controller.fis`` holds only the YAML's own
    override (None if none) and editing those ranges in the output still moves the sets."""
    data = exp.model_dump(mode="json", by_alias=True)
    data["controller"]["fis"] = exp._fis_override
    return data
