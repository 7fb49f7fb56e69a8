"""Scenario families: a small YAML spec of distributions and bounds, and the seeded worlds it
generates (``fpfm worlds``, docs/worlds.md).

A family names a ``base`` experiment (robots, formation, reference, controller, ...) and draws
the world around its reference path: a ``passage`` between two walls, a ``pair`` of posts with
a gap, ``posts`` on the path, ``clutter`` beside it, the ``path``'s shape and the ``start``
spread. World k of a family draws from ``SeedSequence(seed, spawn_key=(k,))``, so it is the
same world whatever the number of worlds generated; a draw that is not feasible (a start
inside an obstacle, a post past the path's end, a narrowest gap below the body diameter +
``margin``) is redrawn from the same stream, at most :data:`MAX_DRAWS` times; clutter is only
placed clear of the path, the starts and the other obstacles.
Every world is validated by :func:`.loading.parse_experiment`, as a user's file is.
"""

from __future__ import annotations

import copy
import difflib
import math
import re
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any

import numpy as np
from pydantic import Field, PlainValidator, ValidationError

from fpfm_cli.config import Experiment
from fpfm_cli.config.base import NonNegFloat, PositiveFloat, Strict
from fpfm_cli.config.experiment import MAX_SEED, Reference
from fpfm_cli.experiment.catalog import resolve_experiment
from fpfm_cli.experiment.difficulty import polyline
from fpfm_cli.experiment.loading import YamlMapping, located, parse_experiment, read_yaml
from fpfm_cli.experiment.scene import build_scene
from fpfm_cli.runtime.errors import FpfmError, yaml_path
from fpfm_cli.runtime.kernels import interpreted
from fpfm_cli.sim.geometry import Shapes, distance_to_shapes
from fpfm_cli.sim.target_path import ReferencePath

BUNDLED = Path(__file__).resolve().parent.parent / "data" / "worlds"
MAX_DRAWS = 200  # draws of one world before the family is refused as infeasible
MAX_WORLDS = 5_000  # a suite's or generate's worlds: ~0.1 s each to draw and check
MAX_CLUTTER = 200  # clutter posts of one world
PLACE_TRIES = 50  # positions tried for one clutter post
END_MARGIN = 0.3  # posts stand at least this far before the path's end [m]
FORMS = (
    "a number, {uniform: [low, high]}, {normal: [mean, sd], bounds: [low, high]} or {choice: [...]}"
)
INTEGER_FORMS = "a whole number, {uniform: [low, high]} or {choice: [...]}"


# --- distributions ----------------------------------------------------------------------------


@dataclass(frozen=True)
class Draw:
    """One parameter's distribution: ``fixed`` (a number), ``uniform`` on [low, high], ``normal``
    (mean, sd) truncated to ``bounds`` (redrawn until inside), or a ``choice`` of values."""

    form: str
    args: tuple[float, ...]
    bounds: tuple[float, float]

    def sample(self, rng: np.random.Generator) -> float:
        """One value from ``rng``."""
        if self.form == "fixed":
            return self.args[0]
        if self.form == "uniform":
            return float(rng.uniform(self.args[0], self.args[1]))
        if self.form == "choice":
            return self.args[int(rng.integers(len(self.args)))]
        while True:  # truncated normal: bounds hold the mean, so a draw lands inside soon
            value = float(rng.normal(self.args[0], self.args[1]))
            if self.bounds[0] <= value <= self.bounds[1]:
                return value

    def count(self, rng: np.random.Generator) -> int:
        """A whole number (a post count): uniform draws on integers, inclusive."""
        if self.form == "uniform":
            return int(rng.integers(round(self.args[0]), round(self.args[1]) + 1))
        return round(self.sample(rng))


def _numbers(value: Any, size: int | None, what: str) -> tuple[float, ...]:
    ok = isinstance(value, list) and (size is None or len(value) == size) and value
    if not ok or not all(
        isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in value
    ):
        raise ValueError(f"expected {what}, found {value!r}")
    return tuple(float(v) for v in value)


def parse_draw(
    value: Any, low: float | None = None, positive: bool = False, integer: bool = False
) -> Draw:
    """A :class:`Draw` from its YAML form (:data:`FORMS`): every value it can take >= ``low``
    (if given), > 0 if ``positive`` (a size), a whole number if ``integer``."""
    if isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value):
        draw = fixed(float(value))
    elif isinstance(value, dict) and len(value) == 1 and "uniform" in value:
        lo, hi = _numbers(value["uniform"], 2, "uniform: [low, high]")
        if lo > hi:
            raise ValueError(f"expected uniform: [low, high] with low <= high, found {[lo, hi]}")
        draw = Draw("uniform", (lo, hi), (lo, hi))
    elif isinstance(value, dict) and set(value) == {"normal", "bounds"} and not integer:
        mean, sd = _numbers(value["normal"], 2, "normal: [mean, sd]")
        lo, hi = _numbers(value["bounds"], 2, "bounds: [low, high]")
        if not (sd > 0 and lo <= mean <= hi):
            raise ValueError(f"expected sd > 0 and low <= mean <= high, found {value!r}")
        draw = Draw("normal", (mean, sd), (lo, hi))
    elif isinstance(value, dict) and len(value) == 1 and "choice" in value:
        options = _numbers(value["choice"], None, "choice: [a list of numbers]")
        draw = Draw("choice", options, (min(options), max(options)))
    else:
        raise ValueError(f"expected {INTEGER_FORMS if integer else FORMS}, found {value!r}")
    values = (*draw.bounds, *(draw.args if draw.form == "choice" else ()))
    if integer and any(v != round(v) for v in values):
        raise ValueError(f"expected whole numbers, found {value!r}")
    if positive and any(v <= 0 for v in values):
        raise ValueError(f"expected values > 0, found {value!r}")
    if low is not None and any(v < low for v in values):
        raise ValueError(f"expected values >= {low:g}, found {value!r}")
    return draw


def _parsed_as(low: float | None = None, positive: bool = False, integer: bool = False) -> Any:
    """The validator of a distribution field (:func:`parse_draw`)."""
    return PlainValidator(lambda v: parse_draw(v, low, positive, integer))


def fixed(value: float) -> Draw:
    """The draw that always gives ``value`` (a default)."""
    return Draw("fixed", (value,), (value, value))


Size = Annotated[Draw, _parsed_as(positive=True), Field(description="a length > 0 [m]")]
Offset = Annotated[Draw, _parsed_as(), Field(description="an offset, left of the path > 0 [m]")]
Along = Annotated[Draw, _parsed_as(low=0.0), Field(description="an arc length along the path [m]")]
Count = Annotated[Draw, _parsed_as(low=0.0, integer=True), Field(description="a whole number")]
Amount = Annotated[Draw, _parsed_as(low=0.0), Field(description="a number >= 0")]


# --- the spec -------------------------------------------------------------------------------


class PathDraw(Strict):
    """The base reference path's shape, redrawn: ``length`` (a line: from its start along its
    direction; a sine: its extent in x), ``amplitude`` and ``wavelength`` (a sine)."""

    length: Size | None = None
    amplitude: Offset | None = None
    wavelength: Size | None = None


class Passage(Strict):
    """Two walls (boxes) across the path leaving a passage (paper Section 5.1)."""

    at: Along = Field(description="the passage's centre along the path [m]")
    width: Size = Field(description="the free width between the walls [m]")
    length: Size = Field(description="the walls' extent along the path [m]")
    offset: Offset = Field(fixed(0.0), description="the passage centre's offset from the path [m]")
    wall: Size = Field(fixed(0.5), description="each wall's extent across the path [m]")


class Pair(Strict):
    """Two round posts across the path with a gap between their surfaces (Section 5.2); the
    gap is a ``metrics.gates`` segment a robot must cross."""

    at: Along = Field(description="the posts' position along the path [m]")
    radius: Size = Field(description="each post's radius [m]")
    gap: Size = Field(description="between the posts' surfaces [m]")
    offset: Offset = Field(fixed(0.0), description="the gap centre's offset from the path [m]")


class Posts(Strict):
    """Round posts on the path (Section 5.3: local minima), one after another."""

    count: Count = Field(description="how many posts")
    at: Along = Field(description="the first post along the path [m]")
    spacing: Size = Field(fixed(1.0), description="along the path from one post to the next [m]")
    radius: Size = Field(description="each post's radius [m]")
    offset: Offset = Field(fixed(0.0), description="each post's offset from the path [m]")


class Clutter(Strict):
    """Round posts scattered beside the path, clear of it, of the starts and of each other."""

    density: Amount = Field(description="posts per m² of the band clear..within of the path")
    radius: Size = Field(description="each post's radius [m]")
    clear: NonNegFloat = Field(0.4, description="least distance path to a post's surface [m]")
    within: PositiveFloat = Field(1.2, description="greatest distance path to a post's centre [m]")


class Start(Strict):
    """The start spread: robots.jitter (``spread``: x and y, ``turn``: heading) and
    robots.start_behind (``behind``; for a base without explicit starts)."""

    spread: Amount | None = None
    turn: Amount | None = None
    behind: Amount | None = None


class Family(Strict):
    """A scenario family: a base experiment and the distributions its worlds are drawn from."""

    name: Annotated[str, Field(pattern=r"^[A-Za-z0-9][A-Za-z0-9_.-]*$", max_length=80)] = Field(
        description="names the worlds (<name>-007)"
    )
    description: str = Field("", description="free text")
    base: str = Field(
        description="a bundled experiment's name or a YAML path (from the spec's folder)"
    )
    claim: str | None = Field(
        None, description="the paper experiment whose claim a suite decides; none: the base's name"
    )
    seed: Annotated[int, Field(ge=0, le=MAX_SEED, strict=True)] = Field(
        0, description="world k draws from SeedSequence(seed, spawn_key=(k,))"
    )
    margin: NonNegFloat = Field(
        0.05, description="feasible: narrowest gap >= body diameter + margin, starts this clear [m]"
    )
    path: PathDraw | None = None
    passage: Passage | None = None
    pair: Pair | None = None
    posts: Posts | None = None
    clutter: Clutter | None = None
    start: Start | None = None


def spec_lines(source: str, exc: ValidationError, marks: Any) -> list[str]:
    """One line per problem of a family spec: file, field, what was expected (line, column)."""
    lines: list[str] = []
    for err in exc.errors(include_url=False):
        loc, kind = tuple(err["loc"]), err["type"]
        where = yaml_path(loc)
        if kind == "extra_forbidden":
            names = _fields_at(loc[:-1])
            near = difflib.get_close_matches(str(loc[-1]), names, n=1)
            hint = (
                f", did you mean {near[0]!r}?" if near else f" (expected one of {', '.join(names)})"
            )
            text = f"{where}: unknown key{hint}"
        elif kind == "missing":
            text = f"{where}: required field is missing"
        elif kind == "value_error":
            text = f"{where}: {err['ctx']['error']}"
        else:
            text = f"{where}: {err['msg'].lower()}, found {err.get('input')!r}"
        line = located(source, text, marks)
        if line not in lines:
            lines.append(line)
    return lines


def _fields_at(loc: tuple[Any, ...]) -> list[str]:
    model: Any = Family
    for part in loc:
        annotation = model.model_fields[part].annotation
        model = next(
            a for a in getattr(annotation, "__args__", (annotation,)) if a is not type(None)
        )
    return list(model.model_fields)


def resolve_family(name_or_path: str) -> Path:
    """A family spec: an existing path, else a bundled family's name."""
    path = Path(name_or_path)
    if path.exists():
        return path
    shipped = bundled_families()
    name = path.name.removesuffix(".yaml")
    if name in shipped and path.parent == Path("."):
        return shipped[name]
    near = difflib.get_close_matches(name, list(shipped), n=1)
    hint = f" (did you mean {near[0]!r}?)" if near else ""
    raise FpfmError(
        f"{name_or_path}: no family spec file or bundled family of that name{hint}; "
        f"bundled: {', '.join(shipped)}"
    )


def bundled_families() -> dict[str, Path]:
    """The bundled families (fpfm_cli/data/worlds), by name."""
    return {p.stem: p for p in sorted(BUNDLED.glob("*.yaml"))}


@dataclass(frozen=True)
class Spec:
    """A family read from its file: the model, where it came from and its base's settings."""

    family: Family
    source: str
    base: dict[str, Any]
    base_source: str

    @property
    def claim(self) -> str:
        """The experiment name whose claim a suite of this family decides."""
        return self.family.claim or str(self.base["name"])


def load_family(name_or_path: str | Path) -> Spec:
    """Read and check a family spec and its base experiment (:class:`FpfmError`, one line per
    problem)."""
    path = resolve_family(str(name_or_path))
    data = read_yaml(path)
    try:
        family = Family.model_validate(dict(data))
    except ValidationError as exc:
        raise FpfmError(spec_lines(str(path), exc, data.marks)) from None
    given = Path(family.base)
    base_path = (
        path.parent / given
        if given.suffix in (".yaml", ".yml") and not given.is_absolute()
        else resolve_experiment(family.base)
    )
    if not base_path.exists():
        raise FpfmError(
            located(str(path), f"base: expected an experiment, found {family.base!r}", data.marks)
        )
    base = read_yaml(base_path)
    parse_experiment(base, str(base_path))  # the base itself must be valid
    base = copy.deepcopy(base)
    world = base.get("world") or {}
    if isinstance(world.get("map"), str):  # the worlds are parsed, and written, elsewhere
        world["map"] = str((base_path.parent / world["map"]).resolve())
    spec = Spec(family, str(path), base, str(base_path))
    _check_applies(spec, data)
    return spec


def _check_applies(spec: Spec, data: YamlMapping) -> None:
    """Fields that do not apply to the base: a sine's shape on a line, start_behind with
    explicit starts."""
    kind = spec.base["reference"]["path"]["type"]
    lines = []
    draw = spec.family.path
    if draw is not None:
        allowed = {"line": {"length"}, "sine": {"length", "amplitude", "wavelength"}}.get(
            kind, set()
        )
        for key in draw.model_fields_set - allowed:
            lines.append(f"path.{key}: expected a field of a {kind} path's shape, found {key!r}")
    start = spec.family.start
    if start is not None and start.behind is not None and "starts" in spec.base.get("robots", {}):
        lines.append("start.behind: expected a base without robots.starts (it gives start poses)")
    if lines:
        raise FpfmError([located(spec.source, line, data.marks) for line in lines])


# --- generation -----------------------------------------------------------------------------


@dataclass(frozen=True)
class World:
    """World ``index`` of a family: its experiment settings (validated), the values drawn, how
    many of its obstacles the family designed (the rest is clutter), and its descriptors."""

    index: int
    experiment: dict[str, Any]
    drawn: dict[str, float]
    designed: int
    descriptors: dict[str, float]
    draws: int  # the draws it took (1: the first was feasible)

    @property
    def name(self) -> str:
        return str(self.experiment["name"])

    @property
    def file_name(self) -> str:
        return file_name(self.index)

    def parsed(self, source: str = "") -> Experiment:
        """The world's :class:`Experiment` (validated as a user's file)."""
        return parse_experiment(self.experiment, source or self.name)


def file_name(index: int) -> str:
    """World ``index``'s file: ``world-007.yaml``."""
    return f"world-{index:03d}.yaml"


class Infeasible(Exception):
    """This draw of a world is not feasible (the reason); the generator draws again."""


def _frame(path: ReferencePath, s: float) -> tuple[np.ndarray, np.ndarray, float]:
    """Point, unit normal (left) and heading [rad] at arc length ``s``."""
    point, heading, tangent = path.at(s)
    return point, np.array([-tangent[1], tangent[0]]), float(heading)


def _pt(v: np.ndarray) -> list[float]:
    return [round(float(x), 4) for x in v]


class _Drawer:
    """The draws of one world attempt, recorded under their YAML paths."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self.drawn: dict[str, float] = {}

    def __call__(self, name: str, draw: Draw) -> float:
        value = round(draw.sample(self.rng), 4)
        self.drawn[name] = value
        return value

    def count(self, name: str, draw: Draw) -> int:
        value = draw.count(self.rng)
        self.drawn[name] = value
        return value


def _designed(family: Family, path: ReferencePath, d: _Drawer) -> tuple[list[dict], list[Any]]:
    """The family's passage, pair and posts along ``path``, and the pair's gate."""
    obstacles: list[dict[str, Any]] = []
    gates: list[Any] = []
    if (p := family.passage) is not None:
        s, width, length = (
            d("passage.at", p.at),
            d("passage.width", p.width),
            d("passage.length", p.length),
        )
        offset, wall = d("passage.offset", p.offset), d("passage.wall", p.wall)
        _check_along(path, s, "passage.at")
        point, normal, heading = _frame(path, s)
        for side in (1, -1):
            centre = point + normal * (offset + side * (width + wall) / 2)
            obstacles.append(
                {
                    "type": "box",
                    "center": _pt(centre),
                    "size": [length, wall],
                    "angle": round(heading, 6),
                }
            )
    if (q := family.pair) is not None:
        s, radius, gap, offset = (
            d("pair.at", q.at),
            d("pair.radius", q.radius),
            d("pair.gap", q.gap),
            d("pair.offset", q.offset),
        )
        _check_along(path, s, "pair.at")
        point, normal, _ = _frame(path, s)
        for side in (1, -1):
            centre = point + normal * (offset + side * (gap / 2 + radius))
            obstacles.append({"type": "circle", "center": _pt(centre), "radius": radius})
        gates.append(
            [_pt(point + normal * (offset - gap / 2)), _pt(point + normal * (offset + gap / 2))]
        )
    if (r := family.posts) is not None:
        s = d("posts.at", r.at)
        for k in range(d.count("posts.count", r.count)):
            if k:
                s += d(f"posts.spacing[{k}]", r.spacing)
            _check_along(path, s, f"posts[{k}]")
            point, normal, _ = _frame(path, s)
            centre = point + normal * d(f"posts.offset[{k}]", r.offset)
            obstacles.append(
                {
                    "type": "circle",
                    "center": _pt(centre),
                    "radius": d(f"posts.radius[{k}]", r.radius),
                }
            )
    return obstacles, gates


def _check_along(path: ReferencePath, s: float, what: str) -> None:
    if s > path.length - END_MARGIN:
        raise Infeasible(f"{what} beyond the path's end (at {s:.2f} m of {path.length:.2f} m)")


def _clutter(family: Family, exp: Experiment, d: _Drawer, margin: float) -> list[dict[str, Any]]:
    """Clutter posts: a Poisson number (density × the band's area), each placed uniformly in
    the band clear..within beside the path, clear of the path, of every start pose (jitter
    included) and, by a body diameter + margin, of every other obstacle."""
    c = family.clutter
    assert c is not None
    scene = build_scene(exp)
    path, radius = scene.path, exp.robot.radius
    density = d("clutter.density", c.density)
    area = 2.0 * max(c.within - c.clear, 0.0) * path.length
    count = min(int(d.rng.poisson(density * area)), MAX_CLUTTER)
    d.drawn["clutter.count"] = count
    track = polyline(path.points)
    reach = scene.jitter[:, 0] * math.sqrt(2) + radius + margin
    placed: list[dict[str, Any]] = []
    shapes = scene.shapes
    for k in range(count):
        r = d(f"clutter.radius[{k}]", c.radius)
        for _ in range(PLACE_TRIES):
            s = float(d.rng.uniform(0.0, path.length))
            side = 1.0 if d.rng.uniform() < 0.5 else -1.0
            offset = float(d.rng.uniform(c.clear + r, max(c.within, c.clear + r)))
            point, normal, _ = _frame(path, s)
            centre = point + side * offset * normal
            with interpreted():
                from_path = distance_to_shapes(centre, track)[0]
                from_obstacles = distance_to_shapes(centre, shapes)[0]
            near_start = np.hypot(*(scene.starts[:, :2] - centre).T) - reach
            if (
                from_path >= c.clear + r
                and from_obstacles - r >= 2 * radius + margin
                and near_start.min() >= r
            ):
                post = {"type": "circle", "center": _pt(centre), "radius": r}
                placed.append(post)
                shapes = Shapes.build(
                    circles=np.vstack([shapes.circles, [[*centre, r]]]),
                    segments=shapes.plain_segments,
                    polygons=shapes.polygons,
                )
                break
    return placed


def _attempt(spec: Spec, index: int, d: _Drawer) -> tuple[dict[str, Any], int]:
    """One draw of world ``index``: its settings and its number of designed obstacles."""
    family = spec.family
    data = copy.deepcopy(spec.base)
    data["name"] = f"{family.name}-{index:03d}"
    data["description"] = f"world {index} of the {family.name} family" + (
        f": {family.description}" if family.description else ""
    )
    reference = data["reference"]
    if family.path is not None:
        for key in family.path.model_fields_set:
            reference["path"][key] = d(f"path.{key}", getattr(family.path, key))
        data.pop("duration", None)  # the default: the path's length / speed + 20 s
        if reference["path"]["type"] == "line" and "length" in family.path.model_fields_set:
            start = np.asarray(reference["path"]["start"], dtype=float)
            along = np.asarray(reference["path"].pop("end"), dtype=float) - start
            length = reference["path"].pop("length")
            reference["path"]["end"] = _pt(start + along / math.hypot(*along) * length)
    path = ReferencePath.from_spec(Reference.model_validate(reference).path)
    obstacles, gates = _designed(family, path, d)
    world = data.setdefault("world", {})
    world["obstacles"] = obstacles
    metrics = data.setdefault("metrics", {})
    metrics.pop("gates", None)
    if gates:
        metrics["gates"] = gates
    if not metrics:
        data.pop("metrics")
    if (spread := family.start) is not None:
        robots = data.setdefault("robots", {})
        jitter = robots.setdefault("jitter", {})
        if spread.spread is not None:
            jitter["xy"] = d("start.spread", spread.spread)
        if spread.turn is not None:
            jitter["theta"] = d("start.turn", spread.turn)
        if spread.behind is not None:
            robots["start_behind"] = d("start.behind", spread.behind)
    exp = _parsed(data, spec, index)
    if family.clutter is not None:
        world["obstacles"] = obstacles + _clutter(family, exp, d, family.margin)
    return data, len(obstacles)


def _parsed(data: dict[str, Any], spec: Spec, index: int) -> Experiment:
    """The world's settings validated; a start a drawn obstacle covers is a redraw."""
    try:
        return parse_experiment(data, f"{spec.source} (world {index})")
    except FpfmError as exc:
        if all(
            "expected a start" in line or "expected robots to start" in line for line in exc.lines
        ):
            raise Infeasible("a start pose overlaps an obstacle") from None
        raise


def world(spec: Spec, index: int) -> World:
    """World ``index`` (>= 1) of the family: drawn, checked and redrawn until feasible."""
    from fpfm_cli.experiment.difficulty import descriptors

    rng = np.random.default_rng(np.random.SeedSequence(spec.family.seed, spawn_key=(index,)))
    reasons: Counter[str] = Counter()
    for attempt in range(1, MAX_DRAWS + 1):
        d = _Drawer(rng)
        try:
            data, designed = _attempt(spec, index, d)
            exp = _parsed(data, spec, index)
            found = descriptors(exp)
            need = 2 * exp.robot.radius + spec.family.margin
            if found["narrowest_gap"] < need:
                raise Infeasible(
                    f"narrowest gap {found['narrowest_gap']:.3f} m < body diameter + margin"
                    f" = {need:.3f} m"
                )
        except Infeasible as why:
            reasons[str(why).split(" (")[0].split(" 0")[0]] += 1
            continue
        return World(index, data, d.drawn, designed, found, attempt)
    common = "; ".join(f"{why} ({n}×)" for why, n in reasons.most_common(2))
    raise FpfmError(
        f"{spec.source}: no feasible world {index} in {MAX_DRAWS} draws ({common}); widen the"
        " family's bounds"
    )


def generate(
    spec: Spec, n: int, first: int = 1, on_world: Callable[[World], None] | None = None
) -> list[World]:
    """Worlds ``first`` .. ``first + n - 1`` of the family; ``on_world`` hears each."""
    if not 1 <= n <= MAX_WORLDS:
        raise FpfmError(f"--n: expected a whole number from 1 to {MAX_WORLDS:,}, found {n}")
    worlds = []
    for k in range(first, first + n):
        worlds.append(world(spec, k))
        if on_world is not None:
            on_world(worlds[-1])
    return worlds


def parse_suite(text: str) -> tuple[str, int | None]:
    """``SPEC[:N]`` → (SPEC, N or None)."""
    head, colon, tail = text.rpartition(":")
    if not text:
        raise FpfmError("--suite: expected SPEC[:N] (a family name or spec file), found ''")
    if colon and head and re.fullmatch(r"[-+]?\d+", tail):
        if not 1 <= int(tail) <= MAX_WORLDS:
            raise FpfmError(
                f"{text}: expected SPEC[:N] with N from 1 to {MAX_WORLDS:,}, found N = {tail}"
            )
        return head, int(tail)
    return text, None
