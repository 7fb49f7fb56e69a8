"""Loading an experiment: read the YAML, validate it, resolve defaults, check the scene."""

from __future__ import annotations

import math
import reprlib
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from fpfm_cli import controllers, limits
from fpfm_cli.catalog import resolve_experiment
from fpfm_cli.config.experiment import Experiment, PathSpec, union_tags
from fpfm_cli.config.fis import resolve_fis
from fpfm_cli.config.world import Obstacle
from fpfm_cli.errors import FpfmError, problem
from fpfm_cli.scene import check_scene
from fpfm_cli.sim.reference import SINE_SAMPLES_PER_METRE, ReferencePath

OBSTACLE_TAGS, PATH_TAGS = union_tags(Obstacle), union_tags(PathSpec)
_UNION_TAGS = frozenset(OBSTACLE_TAGS + PATH_TAGS)


def format_loc(loc: tuple[int | str, ...]) -> str:
    """``('robots', 'starts', 2, 'pose')`` -> ``robots.starts[2].pose`` (union tags dropped)."""
    out = ""
    for i, part in enumerate(loc):
        if isinstance(part, int):
            out += f"[{part}]"
        elif (
            (
                part in _UNION_TAGS
                and i > 0
                and (isinstance(loc[i - 1], int) or loc[i - 1] == "path")
            )
            or part.startswith("function-")
            or part in ("tagged-union",)
        ):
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
            tags = ", ".join(PATH_TAGS if "path" in loc else OBSTACLE_TAGS)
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
                        None,
                        None,
                        f"duplicate key {key!r} (first on line {seen[key]})",
                        key_node.start_mark,
                    )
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
        children = (
            [c for pair in node.value for c in pair]
            if isinstance(node, yaml.MappingNode)
            else node.value
            if isinstance(node, yaml.SequenceNode)
            else []
        )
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
            raise ValueError(
                f"{size:,} values once its aliases are expanded; at most {MAX_YAML_NODES:,}"
            )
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
    controllers.resolve(exp.controller.kind, f"{source}: controller.kind")
    _bound(exp, source)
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
        pairs = [
            (f"{where}.{k}" if where else str(k), v, resolved[k])
            for k, v in raw.items()
            if k in resolved
        ]
    elif isinstance(raw, list) and isinstance(resolved, list | tuple):
        pairs = [
            (f"{where}[{i}]", v, r) for i, (v, r) in enumerate(zip(raw, resolved, strict=False))
        ]
    return [line for w, v, r in pairs for line in _bool_problems(v, r, w)]


def _finite_problems(resolved: Any, where: str = "") -> list[str]:
    """Where a resolved setting is not a finite number (e.g. a metrics window of .inf)."""
    if isinstance(resolved, float):
        return (
            []
            if math.isfinite(resolved)
            else [problem(where, "", "a finite number", resolved).removeprefix(": ")]
        )
    items = (
        resolved.items()
        if isinstance(resolved, dict)
        else enumerate(resolved)
        if isinstance(resolved, list)
        else ()
    )
    return [
        line
        for k, v in items
        for line in _finite_problems(
            v, f"{where}[{k}]" if isinstance(k, int) else f"{where}.{k}" if where else k
        )
    ]


def _bound(exp: Experiment, source: str) -> None:
    """Fill the default duration and check every derived count before anything allocates it:
    duration/dt, 1/(rate dt), delay/dt, path samples, and one run's memory."""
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
        raise FpfmError(
            problem(
                source,
                "lidar.rate",
                f"at least one scan per run (>= 1 / duration = {1 / exp.duration:.3g} Hz)",
                exp.lidar.rate,
            )
        )
    delay = (
        exp.comms.delay_steps if exp.comms.delay_steps is not None else (exp.comms.delay / exp.dt)
    )
    if not delay <= steps:
        raise FpfmError(
            problem(
                source,
                "comms.delay",
                f"at most the duration ({exp.duration:g} s = {steps:.0f} steps)",
                exp.comms.delay_steps or exp.comms.delay,
            )
        )
    limits.check_run(source, exp)


def load_experiment(name_or_path: str | Path) -> Experiment:
    """Load and validate an experiment YAML (a path, or a bundled experiment's name)."""
    path = resolve_experiment(str(name_or_path))
    return parse_experiment(read_yaml(path), str(path))


def resolved_dict(exp: Experiment) -> dict[str, Any]:
    """The experiment with every default filled in, JSON/YAML-ready, except the FIS: its sets
    derive from r_form, r_tar and r_obs, so ``controller.fis`` holds only the YAML's own
    override (None if none) and editing those ranges in the output still moves the sets."""
    data = exp.model_dump(mode="json", by_alias=True)
    data["controller"]["fis"] = exp._fis_override
    return data
