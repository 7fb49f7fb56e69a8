"""Loading an experiment: read the YAML, validate it, resolve defaults, check the scene."""

from __future__ import annotations

import copy
import hashlib
import json
import math
import re
import reprlib
from collections.abc import Sequence
from pathlib import Path
from typing import TYPE_CHECKING, Any, get_args

import yaml
from pydantic import BaseModel, ValidationError
from pydantic_core.core_schema import ErrorType

from fpfm_cli.config.experiment import (
    ControllerSpec,
    Experiment,
    PathSpec,
    PotentialField,
    union_tags,
)
from fpfm_cli.config.fis import resolve_fis, spec_to_dict
from fpfm_cli.config.occupancy import MapFile, OccupancyGrid
from fpfm_cli.config.world import Obstacle
from fpfm_cli.experiment import controllers, limits
from fpfm_cli.experiment.catalog import resolve_experiment
from fpfm_cli.experiment.occupancy import read_grid
from fpfm_cli.experiment.scene import check_scene
from fpfm_cli.runtime.errors import FpfmError, problem, yaml_path
from fpfm_cli.runtime.files import read_text
from fpfm_cli.runtime.provenance import provenance
from fpfm_cli.sim.target_path import SINE_SAMPLES_PER_METRE, ReferencePath

if TYPE_CHECKING:  # the schema reference words the errors: imported when there are some
    from fpfm_cli.experiment import schema_doc
OBSTACLE_TAGS, PATH_TAGS = union_tags(Obstacle), union_tags(PathSpec)
_BUILT_IN_ERRORS = frozenset(get_args(ErrorType))  # pydantic's own error types; others are ours

Loc = tuple[str | int, ...]
Marks = dict[Loc, tuple[int, int]]  # YAML path -> (line, column), 1-based


def validation_lines(
    source: str,
    exc: ValidationError,
    prefix: Loc = (),
    marks: YamlMarks | None = None,
    settings: type[BaseModel] = PotentialField,
    model: type[BaseModel] = Experiment,
) -> list[str]:
    """One line per problem: file, field path, what was expected, what was found, and where
    the field stands in the file. A value no member of a plain union accepts is one line.
    ``settings``: the controller settings model the keys under ``controller`` belong to;
    ``model``: the file's schema (an experiment; a map file)."""
    from fpfm_cli.experiment import schema_doc

    errors = exc.errors(include_url=False)
    places = [schema_doc.place(prefix + tuple(err["loc"]), model, settings) for err in errors]
    # errors below a union member's root: the input was meant for that member
    meant = {at.union for at in places if at.union is not None and len(at.loc) > len(at.union)}
    lines: list[str] = []
    for err, at in zip(errors, places, strict=True):
        if at.union is not None and len(at.loc) == len(at.union):
            if at.union in meant:
                continue
            text = _expected(schema_doc.place(at.union, model, settings), err)
        else:
            text = _message(err, at, settings, model)
        line = located(source, text, marks)
        if line not in lines:
            lines.append(line)
    return lines


def _expected(at: schema_doc.Place, err: Any, expected: str | None = None) -> str:
    """``field: expected …, found …`` (``expected``: the schema's type at ``at``)."""
    text = f"{yaml_path(at.loc)}: expected {expected or at.expected()}"
    return text + (f", found {_found(err['input'])}" if "input" in err else "")


def _message(
    err: Any, at: schema_doc.Place, settings: type[BaseModel], model: type[BaseModel]
) -> str:
    """The problem of one pydantic error in fpfm's words (never pydantic's)."""
    from fpfm_cli.experiment import schema_doc

    kind, where, ctx = err["type"], yaml_path(at.loc), err.get("ctx") or {}
    if kind == "extra_forbidden":
        parent = schema_doc.place(at.raw[:-1], model, settings).model
        names = schema_doc.field_names(parent) if parent else []
        hint = schema_doc.suggest(str(at.loc[-1]), names)
        text = f"{where}: unknown key"
        if hint:
            return f"{text}, did you mean {hint!r}?"
        return f"{text} (expected one of {', '.join(names)})" if names else text
    if kind == "missing" and isinstance(at.loc[-1], int):
        parent = schema_doc.place(at.raw[:-1], model, settings)
        return f"{yaml_path(parent.loc)}: expected {parent.expected()}, found too few items"
    if kind == "missing":
        return f"{where}: required field is missing (expected {at.expected()})"
    if kind.startswith("union_tag"):
        tags = ", ".join(PATH_TAGS if "path" in at.loc else OBSTACLE_TAGS)
        expected = f"a 'type' key, one of {tags}"
        if kind == "union_tag_not_found":
            return _expected(at, {}, expected)
        found = err["input"].get("type") if isinstance(err["input"], dict) else err["input"]
        return _expected(at, {"input": found}, expected)
    if kind in ("value_error", "assertion_error"):
        return f"{where}: {ctx.get('error', '')}, found {_found(err.get('input'))}"
    if kind in ("too_short", "too_long"):
        count = ctx.get("actual_length")
        if ctx.get("field_type") == "Tuple":
            return f"{where}: expected {at.expected()}, found {count} items"
        bound = "at least" if kind == "too_short" else "at most"
        limit = ctx.get("min_length" if kind == "too_short" else "max_length")
        return f"{where}: expected {bound} {limit} item{'s' * (limit != 1)}, found {count}"
    if kind == "string_too_long":  # a name that names files
        found = len(err["input"])
        return f"{where}: expected at most {ctx.get('max_length')} characters, found {found}"
    if kind == "less_than_equal" and isinstance(ctx.get("le"), int):  # a seed: every digit
        return f"{where}: expected a whole number <= {ctx['le']}, found {err['input']}"
    if kind not in _BUILT_IN_ERRORS:  # fpfm's own validators word their message themselves
        return _expected(at, err, err["msg"])
    return _expected(at, err, None if at.type is not None else "a valid setting")


_FIELD = re.compile(r"[A-Za-z_]\w*(?:\.[A-Za-z_]\w*|\[\d+\])*")


def located(source: str, text: str, marks: YamlMarks | None) -> str:
    """``source: text``, with the line and column of the field ``text`` starts with (a YAML
    path such as ``world.obstacles[0].radius``) when the file's marks know it."""
    where = text.split(": ", 1)[0]
    if marks is None or not _FIELD.fullmatch(where):
        return f"{source}: {text}"
    loc: Loc = tuple(
        int(p[1:-1]) if p.startswith("[") else p for p in re.findall(r"\[\d+\]|\w+", where)
    )
    mark = marks.at(loc, key="unknown key" in text)
    return f"{source}: {text}" + (f" (line {mark[0]}, column {mark[1]})" if mark else "")


_REPR = reprlib.Repr()
_REPR.maxlevel, _REPR.maxlist, _REPR.maxdict, _REPR.maxstring = 3, 6, 6, 40


def _found(value: Any) -> str:
    """``value`` as the message shows it: its repr cut to about 60 characters (never the repr
    of a huge value); YAML's ``null`` for None."""
    if value is None:
        return "null"
    text = repr(value) if isinstance(value, str | int | float | bool) else _REPR.repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


MAP_CONTENT = "a map_server map (image, resolution, origin, ...)"  # what a map file holds
MAX_YAML_NODES = 1_000_000  # values in a file once its aliases are expanded
MAX_YAML_TEXT_NODES = 100_000  # values written in a file (composing one takes ~30 µs)
MAX_YAML_BYTES = 1 << 20  # 1 MiB: a bundled experiment is ~2 KB


class _Loader(yaml.SafeLoader):
    """PyYAML's safe loader that refuses duplicate keys and stops composing past
    :data:`MAX_YAML_TEXT_NODES` values."""

    def __init__(self, stream: str) -> None:
        super().__init__(stream)
        self.composed = 0

    def compose_node(self, parent: yaml.Node | None, index: int) -> yaml.Node | None:
        self.composed += 1
        if self.composed > MAX_YAML_TEXT_NODES:
            raise ValueError(f"more than {MAX_YAML_TEXT_NODES:,} values written in it")
        return super().compose_node(parent, index)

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


def _sexagesimal_as_text(loader: _Loader, node: yaml.ScalarNode) -> Any:
    """YAML 1.1's base-60 numbers (``1:30`` = 90) read as the text written, as YAML 1.2 reads
    them: a time written ``1:30`` is then refused as not a number, not taken as 90 s."""
    if ":" in str(node.value):
        return loader.construct_scalar(node)
    if node.tag.endswith(":int"):
        return loader.construct_yaml_int(node)
    return loader.construct_yaml_float(node)


_Loader.add_constructor("tag:yaml.org,2002:int", _sexagesimal_as_text)
_Loader.add_constructor("tag:yaml.org,2002:float", _sexagesimal_as_text)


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


class YamlMarks:
    """Where each value and each mapping key of a YAML document stands (line, column)."""

    def __init__(self, loader: yaml.SafeLoader, root: yaml.Node) -> None:
        self.values: Marks = {}
        self.keys: Marks = {}
        stack: list[tuple[Loc, yaml.Node]] = [((), root)]
        while stack:
            loc, node = stack.pop()
            self.values[loc] = (node.start_mark.line + 1, node.start_mark.column + 1)
            if isinstance(node, yaml.SequenceNode):
                stack += [((*loc, i), item) for i, item in enumerate(node.value)]
            elif isinstance(node, yaml.MappingNode):
                for key_node, value in node.value:
                    if not isinstance(key_node, yaml.ScalarNode) or key_node.tag.endswith("merge"):
                        continue
                    key = (*loc, loader.construct_object(key_node))
                    self.keys[key] = (key_node.start_mark.line + 1, key_node.start_mark.column + 1)
                    stack.append((key, value))

    def at(self, loc: Loc, key: bool = False) -> tuple[int, int] | None:
        """The line and column of ``loc`` (of its key if ``key``), else of its nearest
        ancestor the file has."""
        if key and loc in self.keys:
            return self.keys[loc]
        while loc:
            if loc in self.values:
                return self.values[loc]
            loc = loc[:-1]
        return None


class YamlMapping(dict[str, Any]):
    """A YAML file's top-level mapping and the file positions of its values (``marks``).
    ``mapping | {...}`` keeps them; a deep copy is for editing, so it is a plain dict."""

    def __init__(self, data: dict[str, Any], marks: YamlMarks | None) -> None:
        super().__init__(data)
        self.marks = marks

    def __or__(self, other: Any) -> YamlMapping:  # type: ignore[override]
        return YamlMapping({**self, **other}, self.marks)

    def __deepcopy__(self, memo: dict[int, Any]) -> dict[str, Any]:
        return copy.deepcopy(dict(self), memo)


def _parse_yaml(text: str) -> tuple[Any, YamlMarks | None]:
    """``yaml.safe_load`` without duplicate keys, recursive aliases or alias bombs, and where
    each value stands in the text."""
    loader = _Loader(text)
    try:
        node = loader.get_single_node()
        if node is None:
            return None, None
        size = _expanded_size(node)
        if size > MAX_YAML_NODES:
            raise ValueError(
                f"{size:,} values once its aliases are expanded; at most {MAX_YAML_NODES:,}"
            )
        return loader.construct_document(node), YamlMarks(loader, node)
    finally:
        loader.dispose()


def read_yaml(
    path: Path, content: str = "an experiment mapping (name, reference, ...)"
) -> YamlMapping:
    """Read a YAML mapping, turning every I/O and syntax problem into an FpfmError
    (``content``: what an empty file should have held)."""
    source = str(path)
    try:
        text = read_text(path, MAX_YAML_BYTES).decode("utf-8")
    except UnicodeDecodeError as exc:
        raise FpfmError(f"{source}: cannot read file ({exc.__class__.__name__}: {exc})") from None
    try:
        data, marks = _parse_yaml(text)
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
        raise FpfmError(f"{source}: file is empty: expected {content}")
    if not isinstance(data, dict):
        raise FpfmError(
            problem(source, "", "a mapping of settings at the top level", type(data).__name__)
        )
    return YamlMapping(data, marks)


def parse_experiment(
    data: dict[str, Any], source: str, kinds: Sequence[str] = (), trusted: bool = True
) -> Experiment:
    """Validate a settings mapping, resolve defaults (duration, FIS) and check the scene. The
    lines of a :class:`YamlMapping` give each problem's line and column in the file.

    ``kinds``: the controllers the command runs (``--controller``, ``--controllers``; none:
    ``controller.kind``), whose settings the runs use. The keys under ``controller:`` are
    validated by the settings model of each controller that may run against this file: the
    built-in ones (so a bundled YAML serves any fpfm compare), ``controller.kind`` and
    ``kinds``; a key none of them declares is unknown.

    ``trusted=False`` (settings read from a results folder): a ``package.module:attr``
    ``controller.kind`` not in ``kinds`` is not imported (a replay runs no code a folder
    names), and the keys of its settings are kept unchecked."""
    marks = data.marks if isinstance(data, YamlMapping) else None
    data = dict(data)
    controller = data.get("controller")
    fis_override = None
    if isinstance(controller, dict) and "fis" in controller:
        controller = dict(controller)
        fis_override = controller.pop("fis")
        data["controller"] = controller
    lines: list[str] = []  # every problem of the file, reported together
    try:
        exp = Experiment.model_validate(data)
    except ValidationError as exc:
        lines = validation_lines(source, exc, marks=marks)
        repaired = _without_problems(data, exc)
        if repaired is None:
            raise FpfmError(lines) from None
        exp = repaired
    if fis_override is not None and not isinstance(fis_override, dict):
        text = f"controller.fis: expected a mapping, found {type(fis_override).__name__}"
        lines.append(located(source, text, marks))
        fis_override = None
    named = exp.controller.kind
    imported = trusted or not controllers.SPEC.match(named) or named in kinds
    entries, known = [], True
    try:
        entries = [controllers.resolve(named, "controller.kind")] if imported else []
    except FpfmError as exc:
        lines += [located(source, line, marks) for line in exc.lines]
        known = False
    models = _settings_models([*entries, *map(controllers.resolve, kinds)])
    try:
        _check_settings(exp, models, source, marks, unknown=imported)
    except FpfmError as exc:
        lines += exc.lines
        known = False
    if not known:  # the controller's settings cannot be resolved: the other sections' true/false
        plain = {k: v for k, v in data.items() if k != "controller"}
        found = _bool_problems(plain, exp.model_dump(mode="json", by_alias=True))
        raise FpfmError([*lines, *(located(source, p, marks) for p in found)])
    given = {k: v for k, v in _controller_settings(exp, models).items() if k != "fis"}
    exp.controller = ControllerSpec(**given)  # defaults filled: one experiment, one value
    try:
        c = controllers.pfm(exp)
        fis = resolve_fis(fis_override, exp.formation.r_form, c.r_tar, c.r_obs)
    except ValidationError as exc:
        lines += validation_lines(source, exc, ("controller", "fis"), marks)
        raise FpfmError(lines) from None
    exp._fis, exp._fis_override = fis, fis_override
    exp._in_force = tuple(kinds)
    resolved = resolved_dict(exp)
    resolved["controller"] |= _controller_settings(exp, models)  # every key the file gives
    lines += [located(source, p, marks) for p in _bool_problems(data, resolved)]
    if lines:
        raise FpfmError(lines)
    _bound(exp, source)
    exp._occupancy = read_map(exp.world.map, source, marks)
    _check_map_digest(exp, source, marks)
    if exp._occupancy is not None:  # runs and replays need no experiment file to find it
        exp.world.map = exp._occupancy.source
        exp.world.map_sha256 = exp._occupancy.digest  # the settings name the map's contents
    problems = check_scene(exp)
    if problems:
        raise FpfmError([located(source, p, marks) for p in problems])
    return exp


def _check_map_digest(exp: Experiment, source: str, marks: YamlMarks | None) -> None:
    """``world.map_sha256``, if given, is the digest of the map read (``OccupancyGrid.digest``):
    settings written with one map do not run, or replay, on an edited one."""
    given, grid = exp.world.map_sha256, exp._occupancy
    if given is None or (grid is not None and given == grid.digest):
        return
    if grid is None:
        text = "world.map_sha256: expected it only with world.map (the map's digest)"
    else:
        text = (
            f"world.map_sha256: expected the SHA-256 of {grid.source} and its image as read now"
            f" ({grid.digest[:12]}…), found {given[:12]}…: the map changed since these"
            " settings were written"
        )
    raise FpfmError(located(source, text, marks))


def read_map(name: str | None, source: str, marks: YamlMarks | None) -> OccupancyGrid | None:
    """The grid of ``world.map`` ``name`` (a path relative to the experiment file ``source``'s
    folder); None without one. Problems of the map file name it and its field."""
    if name is None:
        return None
    path = (Path(source).parent / name).absolute()
    try:
        data = read_yaml(path, MAP_CONTENT)
    except FpfmError as exc:
        raise FpfmError(located(source, f"world.map: {exc.lines[0]}", marks)) from None
    try:
        spec = MapFile.model_validate(dict(data))
    except ValidationError as exc:
        raise FpfmError(validation_lines(str(path), exc, marks=data.marks, model=MapFile)) from None
    try:
        return read_grid(spec, path)
    except FpfmError as exc:  # its lines name the map file: add where ``image`` stands in it
        lines = [
            located(str(path), line.removeprefix(f"{path}: "), data.marks) for line in exc.lines
        ]
        raise FpfmError(lines) from None


def map_files(path: Path) -> list[Path]:
    """The files the experiment file ``path``'s ``world.map`` names by relative paths (the map
    file, and its image if relative too), relative to the experiment's folder: what a copy of
    the experiment needs beside it."""
    world = read_yaml(path).get("world")
    name = world.get("map") if isinstance(world, dict) else None
    if not isinstance(name, str) or Path(name).is_absolute():
        return []
    image = read_yaml(path.parent / name, MAP_CONTENT).get("image")
    if not isinstance(image, str) or Path(image).is_absolute():
        return [Path(name)]
    return [Path(name), Path(name).parent / image]


def _without_problems(data: dict[str, Any], exc: ValidationError) -> Experiment | None:
    """The experiment of ``data`` without what ``exc`` refused (each refused key dropped, a
    refused list item dropped whole), to find the file's further problems; None if what is
    left is still refused (a required key missing)."""
    import copy

    left = copy.deepcopy(data)
    for error in exc.errors():
        loc = list(error["loc"])
        if any(isinstance(part, int) for part in loc):  # the list item the problem is in
            loc = loc[: max(i for i, part in enumerate(loc) if isinstance(part, int)) + 1]
        node: Any = left
        for part in loc[:-1]:
            inside = isinstance(node, dict) and part in node
            inside = inside or (
                isinstance(node, list) and isinstance(part, int) and part < len(node)
            )
            node = node[part] if inside else node  # a union's tag in the path: skipped
        last = loc[-1] if loc else None
        if isinstance(node, dict) and last in node:
            del node[last]
        elif isinstance(node, list) and isinstance(last, int) and last < len(node):
            node[last] = None  # dropped below, once every index is resolved
    _drop_none_items(left)
    try:
        return Experiment.model_validate(left)
    except ValidationError:
        return None


def _drop_none_items(node: Any) -> None:
    """Remove the list items :func:`_without_problems` marked, in place."""
    if isinstance(node, dict):
        for value in node.values():
            _drop_none_items(value)
    elif isinstance(node, list):
        node[:] = [item for item in node if item is not None]
        for item in node:
            _drop_none_items(item)


def _settings_models(entries: list[controllers.ControllerEntry]) -> list[type[BaseModel]]:
    """The settings models of the built-in controllers and of ``entries``, each once."""
    every = [*controllers.CONTROLLERS.values(), *entries]
    return list(dict.fromkeys(controllers.settings_model(e) for e in every))


def _check_settings(
    exp: Experiment,
    models: list[type[BaseModel]],
    source: str,
    marks: YamlMarks | None,
    unknown: bool = True,
) -> None:
    """:class:`FpfmError` for a ``controller:`` key no model declares ("did you mean"; not if
    ``unknown`` is False) and for a value a model refuses, one line each."""
    from fpfm_cli.experiment import schema_doc

    names = ["kind", *dict.fromkeys(n for m in models for n in schema_doc.field_names(m))]
    lines = []
    for key in exp.controller.model_extra or {}:
        if unknown and key not in names:
            hint = schema_doc.suggest(str(key), names)
            text = f"controller.{key}: unknown key" + (
                f", did you mean {hint!r}?" if hint else f" (expected one of {', '.join(names)})"
            )
            lines.append(located(source, text, marks))
    for model in models:
        try:
            exp.controller.settings(model)
        except ValidationError as exc:
            found = validation_lines(source, exc, ("controller",), marks, model)
            lines += [line for line in found if line not in lines]
    if lines:
        raise FpfmError(lines)


def _controller_settings(exp: Experiment, models: list[type[BaseModel]]) -> dict[str, Any]:
    """``controller.kind`` and the settings of ``models`` with their defaults filled in,
    JSON-ready; ``fis`` (the PFM's) the YAML's own override only (None if none)."""
    out: dict[str, Any] = {"kind": exp.controller.kind}
    for model in models:
        out |= exp.controller.settings(model).model_dump(mode="json", by_alias=True)
    if "fis" in out:
        out["fis"] = exp._fis_override
    return out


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


def with_controllers(exp: Experiment, kinds: Sequence[str]) -> Experiment:
    """``exp`` (an experiment already loaded) to be run by the controllers ``kinds``: their
    settings checked (the defaults for keys it lacks) and recorded as the ones in force, as
    :func:`parse_experiment` does for a file (what summary.json and the settings hash hold)."""
    for kind in kinds:
        try:
            controllers.settings_of(exp, kind)
        except ValidationError as exc:
            raise FpfmError(validation_lines(f"controller {kind}", exc, ("controller",))) from None
    copy = exp.model_copy()
    copy._in_force = tuple(kinds)
    return copy


def load_experiment(name_or_path: str | Path, kinds: Sequence[str] = ()) -> Experiment:
    """Load and validate an experiment YAML (a path, or a bundled experiment's name) for the
    controllers ``kinds`` (none: its ``controller.kind``; :func:`parse_experiment`)."""
    path = resolve_experiment(str(name_or_path))
    return parse_experiment(read_yaml(path), str(path), kinds)


def resolved_dict(exp: Experiment) -> dict[str, Any]:
    """The experiment with every default filled in, JSON/YAML-ready; under ``controller`` the
    kind and the settings of the controllers in force (:attr:`Experiment.in_force`) only. The
    FIS is the exception: its sets derive from r_form, r_tar and r_obs, so ``controller.fis``
    holds only the YAML's own override (None if none) and editing those ranges in the output
    still moves the sets; ``world.map`` and ``world.map_sha256`` only if the world has one."""
    data = exp.model_dump(mode="json", by_alias=True)
    if data["world"]["map"] is None:  # a world without a map keeps its settings hash
        del data["world"]["map"], data["world"]["map_sha256"]
    entries = list(dict.fromkeys(map(controllers.resolve, exp.in_force)))
    models = list(dict.fromkeys(map(controllers.settings_model, entries)))
    data["controller"] = _controller_settings(exp, models)
    return data


def expanded(exp: Experiment) -> dict[str, Any]:
    """The resolved experiment with its derived sections written out when a potential-field
    controller is in force: ``controller.fis`` the whole FIS in force, ``controller.gains`` the
    baseline's gains (``fis_free_space`` computed). The paths of ``--vary`` name settings of
    this mapping."""
    data = resolved_dict(exp)
    if controllers.uses_potential_field(exp.in_force):
        data["controller"]["fis"] = spec_to_dict(exp.fis)
        data["controller"]["gains"] = controllers.fixed_gains(exp).model_dump()
    return data


# What may differ between the runs of one batch (runs.runner.batch_keys): the world (obstacles,
# map, path, starts), the duration, and what reads a run but does not move a robot.
PER_RUN_SETTINGS = (
    *("name", "description", "paper", "runs", "seed", "duration"),
    *("world", "reference", "robots", "metrics"),
)


def batch_settings(exp: Experiment) -> str:
    """What the runs of one batch must share: the resolved experiment but its
    :data:`PER_RUN_SETTINGS`, with its FIS as derived and its robot count. Runs of
    experiments with equal batch settings advance together, each in its own world, for as
    long as the longest."""
    data = {k: v for k, v in resolved_dict(exp).items() if k not in PER_RUN_SETTINGS}
    return json.dumps([data, spec_to_dict(exp.fis), exp.n_robots], sort_keys=True)


def cell_key(exp: Experiment, controller: str) -> str:
    """What a cell's results depend on: the resolved experiment, its FIS as derived, the
    controller, fpfm's code and the platform's libm (:func:`.provenance`)."""
    record = [resolved_dict(exp), spec_to_dict(exp.fis), controller, provenance()]
    text = json.dumps(record, sort_keys=True)  # world.map_sha256: the map's contents
    return hashlib.sha256(text.encode()).hexdigest()[:20]
