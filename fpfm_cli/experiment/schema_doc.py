"""The schema reference, read from the pydantic models: every YAML key with its type, default,
units and description (``fpfm schema``, ``docs/experiments.md``), and the schema's shape at a
validation error's location (what loading needs for "did you mean" and its wording).

A field's units are the trailing ``[unit]`` of its description (``"time step [s]"``).
"""

from __future__ import annotations

import difflib
import re
import textwrap
import types
from dataclasses import dataclass
from typing import Annotated, Any, Literal, Union, get_args, get_origin

from pydantic import BaseModel
from pydantic.fields import FieldInfo
from pydantic_core import PydanticUndefined

from fpfm_cli.config.experiment import ControllerSpec, Experiment, Formation, PotentialField
from fpfm_cli.config.occupancy import MapFile
from fpfm_cli.runtime.text import escape

NAME = "<name>"  # a mapping key the user chooses (a FIS variable, a set)
_UNITS = re.compile(r"\s*\[([^\[\],]+)\]$")


@dataclass(frozen=True)
class Key:
    """One YAML key: its path (``world.obstacles[].radius``), for a member of a tagged list the
    ``type`` it belongs to, for a controller's setting the ``kind``s it belongs to, and what
    the reference prints about it."""

    path: str
    variant: str
    type: str
    default: str
    units: str
    description: str
    kinds: str = ""  # under controller: the controllers whose setting it is ("fis, fixed")

    @property
    def belongs(self) -> str:
        """`` (type: circle)``, `` (kind: fis, fixed)`` or nothing."""
        if self.variant:
            return f" (type: {self.variant})"
        return f" (kind: {self.kinds})" if self.kinds else ""

    @property
    def parts(self) -> tuple[str, ...]:
        """The path's keys without list markers (``('world', 'obstacles', 'radius')``)."""
        return tuple(self.path.replace("[]", "").split("."))


# --- types as text ------------------------------------------------------------------------------


def _unwrap(tp: Any) -> tuple[Any, list[Any]]:
    """``tp`` without ``Annotated``, and the constraints it carried."""
    meta: list[Any] = []
    while get_origin(tp) is Annotated:
        tp, *extra = get_args(tp)
        for item in extra:
            meta += item.metadata if isinstance(item, FieldInfo) else [item]
    return tp, meta


def _members(tp: Any) -> list[Any] | None:
    """The members of a union (``None`` left out), or None if ``tp`` is no union."""
    if get_origin(tp) in (Union, types.UnionType):
        return [a for a in get_args(tp) if a is not type(None)]
    return None


def _bounds(meta: list[Any]) -> str:
    ops = (("gt", ">"), ("ge", ">="), ("lt", "<"), ("le", "<="))
    found = [f"{sign} {getattr(m, op):g}" for m in meta for op, sign in ops if hasattr(m, op)]
    return (" " + " and ".join(found)) if found else ""


def _length(meta: list[Any]) -> str:
    low = [m.min_length for m in meta if getattr(m, "min_length", None)]
    return f" (at least {low[0]})" if low else ""


def tag(model: Any) -> str | None:
    """The ``type`` tag of a member of a tagged union (``Circle`` -> ``circle``)."""
    if isinstance(model, type) and issubclass(model, BaseModel) and "type" in model.model_fields:
        args = get_args(model.model_fields["type"].annotation)
        return str(args[0]) if args else None
    return None


def _bare(text: str) -> str:
    return text.removeprefix("a ").removeprefix("an ")


def type_text(tp: Any, meta: list[Any] | None = None) -> str:
    """What a value of type ``tp`` must be, in words (``a number > 0``, ``one of line, sine``)."""
    tp, more = _unwrap(tp)
    meta = [*(meta or []), *more]
    members = _members(tp)
    if members is not None:
        tags = [tag(m) for m in members]
        if all(tags) and len(members) > 1:
            return f"a mapping with type: {' | '.join(str(t) for t in tags)}"
        return " or ".join(type_text(m) for m in members)
    origin = get_origin(tp)
    if origin is Literal:
        values = [str(a) for a in get_args(tp)]
        return f"'{values[0]}'" if len(values) == 1 else f"one of {', '.join(values)}"
    if tp is bool:
        return "true or false"
    if tp is int:
        return f"a whole number{_bounds(meta)}"
    if tp is float:
        return f"a number{_bounds(meta)}"
    if tp is str:
        pattern = [m.pattern for m in meta if getattr(m, "pattern", None)]
        return f"text matching {pattern[0]}" if pattern else "text"
    if origin is tuple:
        return "[" + ", ".join(_bare(type_text(a)) for a in get_args(tp)) + "]"
    if origin is list:
        item = _bare(type_text(get_args(tp)[0])).replace("mapping", "mappings", 1)
        return f"a list of {item}{_length(meta)}"
    if origin is dict:
        key, value = get_args(tp)
        return f"a mapping of {_bare(type_text(key))} to {_bare(type_text(value))}{_length(meta)}"
    if tp is ControllerSpec:
        return "a mapping (kind and the settings of the controllers that run)"
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return f"a mapping ({', '.join(field_names(tp))})"
    return getattr(tp, "__name__", str(tp))


def field_names(model: type[BaseModel]) -> list[str]:
    """The keys a model accepts in YAML (aliases where given)."""
    return [f.alias or name for name, f in model.model_fields.items()]


# --- the reference ------------------------------------------------------------------------------


def _default(field: FieldInfo) -> str:
    if field.default_factory is not None:
        value: Any = field.default_factory()  # type: ignore[call-arg]
    elif field.default is PydanticUndefined:
        return "required"
    else:
        value = field.default
    if isinstance(value, BaseModel):
        return "(section)"
    if value is None:
        return "none"
    if isinstance(value, bool):
        return str(value).lower()
    if value == "":
        return '""'
    if isinstance(value, tuple | list):
        return str(list(value))
    return f"{value:g}" if isinstance(value, float) else str(value)


def _sections(tp: Any) -> list[tuple[str, type[BaseModel]]]:
    """The models below a field's type, each with the path suffix that leads into it
    (``''`` a section, ``'[]'`` a list item, ``'.<name>'`` a mapping value)."""
    tp, _ = _unwrap(tp)
    members = _members(tp)
    if members is not None:
        return [s for m in members for s in _sections(m)]
    origin = get_origin(tp)
    if origin is list:
        return [("[]" + s, m) for s, m in _sections(get_args(tp)[0])]
    if origin is dict:
        return [(f".{NAME}" + s, m) for s, m in _sections(get_args(tp)[1])]
    if isinstance(tp, type) and issubclass(tp, BaseModel):
        return [("", tp)]
    return []


def controller_settings() -> dict[type[BaseModel], list[str]]:
    """The settings models of the built-in controllers, each with the names of its kinds."""
    from fpfm_cli.experiment import controllers

    out: dict[type[BaseModel], list[str]] = {}
    for name, entry in controllers.CONTROLLERS.items():
        out.setdefault(controllers.settings_model(entry), []).append(name)
    return out


def every_key(
    model: type[BaseModel] = Experiment, prefix: str = "", variant: str = "", kinds: str = ""
) -> list[Key]:
    """Every key of ``model`` and of the sections below it, in the models' order; under
    ``controller`` the keys of each built-in controller's settings."""
    out: list[Key] = []
    for name, field in model.model_fields.items():
        key = field.alias or name
        sections = _sections(field.annotation)
        own = field.description or (sections[0][1].__doc__ or "" if sections else "")
        own = own.split("\n\n")[0]
        description = " ".join(own.split())
        units = _UNITS.search(description)
        path = f"{prefix}.{key}" if prefix else key
        out.append(
            Key(
                path,
                variant,
                type_text(field.annotation, list(field.metadata)),
                _default(field),
                units.group(1) if units else "",
                _UNITS.sub("", description),
                kinds,
            )
        )
        for suffix, sub in sections:
            out += every_key(sub, path + suffix, tag(sub) or "", kinds)
    if model is ControllerSpec:
        for settings, names in controller_settings().items():
            out += every_key(settings, prefix, variant, ", ".join(names))
    return out


def _matches(key: Key, parts: tuple[str, ...]) -> bool:
    own = key.parts
    return len(own) >= len(parts) and all(a in (b, NAME) for a, b in zip(own, parts, strict=False))


def lookup(path: str) -> list[Key]:
    """The entry of ``path`` (list indices and ``[]`` ignored, ``world.obstacles[0].radius``)
    and every key below it; empty if the schema has no such key."""
    parts = tuple(p for p in re.sub(r"\[[^\]]*\]", "", path).split(".") if p)
    return [k for k in every_key() if _matches(k, parts)]


def suggest(word: str, choices: list[str]) -> str | None:
    """The closest of ``choices`` to a mistyped ``word`` (difflib), or None."""
    close = difflib.get_close_matches(word, choices, n=1, cutoff=0.6)
    return close[0] if close else None


def similar_path(path: str) -> str | None:
    """The key path closest to an unknown ``path`` (for ``fpfm schema KEY``)."""
    return suggest(path.replace("[]", ""), sorted({".".join(k.parts) for k in every_key()}))


def entry_text(key: Key, width: int = 80) -> str:
    """One key as the terminal shows it: its path, then type, default, units, description."""
    head = key.path + (f" {key.belongs}" if key.belongs else "")
    lines = [head, f"  type:    {key.type}", f"  default: {key.default}"]
    if key.units:
        lines.append(f"  units:   {key.units}")
    if key.description:
        lines += textwrap.wrap(key.description, width, initial_indent="  ", subsequent_indent="  ")
    return "\n".join(lines)


# --- the schema at a location ---------------------------------------------------------------------


@dataclass(frozen=True)
class Place:
    """Where a validation error's location points in the schema: the YAML path without pydantic's
    union-member parts, the type expected there, and where a union's member was chosen."""

    loc: tuple[str | int, ...]
    type: Any
    meta: tuple[Any, ...] = ()
    union: tuple[str | int, ...] | None = None  # the YAML path of a plain (untagged) union
    raw: tuple[str | int, ...] = ()  # the location as pydantic gave it

    @property
    def model(self) -> type[BaseModel] | None:
        """The model expected here, if any."""
        tp, _ = _unwrap(self.type)
        members = _members(tp)
        tp = members[0] if members and len(members) == 1 else tp
        return tp if isinstance(tp, type) and issubclass(tp, BaseModel) else None

    def expected(self) -> str:
        """The type expected here, in words."""
        return type_text(self.type, list(self.meta))


def _member(members: list[Any], part: str) -> Any | None:
    """The union member a pydantic location part names: a tag, a class name, ``literal[...]``."""
    for m in members:
        name = getattr(m, "__name__", "")
        if part in (tag(m), name) or (get_origin(m) is Literal and part.startswith("literal[")):
            return m
    return None


def place(
    loc: tuple[str | int, ...],
    model: type[BaseModel] = Experiment,
    settings: type[BaseModel] = PotentialField,
) -> Place:
    """Follow a pydantic error location through the schema (unknown parts are kept as given);
    under ``controller`` a key not ``kind`` is one of the controller's ``settings``."""
    tp: Any = model
    meta: list[Any] = []
    kept: list[str | int] = []
    union: tuple[str | int, ...] | None = None
    for part in loc:
        tp, more = _unwrap(tp)
        meta += more
        members = _members(tp)
        if members is not None and len(members) == 1:  # an optional value
            (tp, more), members = _unwrap(members[0]), None
            meta += more
        if members is not None and isinstance(part, str) and (m := _member(members, part)):
            if not tag(m):
                union = tuple(kept)
            tp, meta = m, []
            continue
        origin = get_origin(tp)
        if tp is ControllerSpec and part not in tp.model_fields:
            tp = settings
        if isinstance(tp, type) and issubclass(tp, BaseModel) and isinstance(part, str):
            fields = {f.alias or n: f for n, f in tp.model_fields.items()}
            field = fields.get(part)
            tp, meta = (field.annotation, list(field.metadata)) if field else (None, [])
        elif origin is tuple and isinstance(part, int):
            args = get_args(tp)
            tp, meta = (args[part] if part < len(args) else None), []
        elif origin in (list, dict):
            tp, meta = get_args(tp)[-1], []
        else:
            tp, meta = None, []
        kept.append(part)
    return Place(tuple(kept), tp, tuple(meta), union, tuple(loc))


# --- the document -------------------------------------------------------------------------------

FORMATION_PICTURE = "img/formation-{shape}.png"
FORMATION_SHAPES: tuple[str, ...] = get_args(Formation.model_fields["shape"].annotation)
FORMATION_EXAMPLE_ROBOTS = 5  # robots in each shape's picture (the triangle has 3)
CUSTOM_EXAMPLE = ((0.0, 0.0), (-0.433, 0.25), (-0.433, -0.25), (-0.866, 0.0))  # a diamond


def formation_example(shape: str) -> tuple[int, list[tuple[float, float]] | None]:
    """The robot count (and for ``custom`` the offsets) of ``shape``'s picture."""
    if shape == "custom":
        return len(CUSTOM_EXAMPLE), list(CUSTOM_EXAMPLE)
    return (3 if shape == "triangle" else FORMATION_EXAMPLE_ROBOTS), None


def _shape_notes() -> dict[str, str]:
    """``formation.shape``'s description, ``shape: meaning; ...``, split by shape."""
    text = Formation.model_fields["shape"].description or ""
    return dict(re.findall(r"(\w+): ([^;]+)", " ".join(text.split())))


def _cell(text: str) -> str:
    return escape(text) or " "


def _table_head() -> list[str]:
    return ["| key | type | default | units | description |", "|---|---|---|---|---|"]


def _row(key: Key) -> str:
    cells = (
        f"`{key.path}`" + key.belongs,
        key.type,
        f"`{key.default}`",
        key.units,
        key.description,
    )
    return "| " + " | ".join(_cell(c) for c in cells) + " |"


def markdown() -> str:
    """``docs/experiments.md``: every key of an experiment YAML, section by section, and a
    picture of each formation shape."""
    lines = [
        "# Experiment files: every key",
        "",
        "<!-- generated from the pydantic models by `python tools/gen_experiments_doc.py`;"
        " tests/config/test_schema.py checks it is current -->",
        "",
        "An experiment is one YAML file. Only `name` and `reference.path` are required; every"
        " other key has the default below. `fpfm schema KEY` prints one key's entry"
        " (`fpfm schema world.obstacles` a whole section), `fpfm validate FILE --resolved` a"
        " file with every default filled in. `[]` marks a list's items, `<name>` a key you"
        " choose; a list of obstacles holds mappings whose `type` picks their keys.",
        "",
    ]
    heading = None
    every = every_key()
    sections = {k.parts[0] for k in every if len(k.parts) > 1}
    for key in every:
        section = key.parts[0] if key.parts[0] in sections else ""
        if section != heading:
            heading = section
            title = f"`{section}`" if section else "Top level"
            lines += ["", f"## {title}", "", *_table_head()]
        lines.append(_row(key))
    lines += ["", "## Map files (`world.map`)", ""]
    lines.append(
        "A ROS map_server map file, map_server's keys; its cells that are not free (occupied"
        " and unknown) are obstacles ([worlds-map.md](worlds-map.md))."
    )
    lines += ["", *_table_head(), *map(_row, every_key(MapFile))]
    lines += ["", "## Formation shapes", ""]
    lines.append(
        "Slots in the path frame (x forward along the path, y to its left), centred on the"
        " reference point; neighbouring slots are `formation.r_form` apart, and the lines"
        " join the formation neighbours of Eq. (3) (`formation.neighbours: formation`)."
        " `custom` uses `formation.offsets` as given."
    )
    notes = _shape_notes()
    for shape in FORMATION_SHAPES:
        n, offsets = formation_example(shape)
        picture = FORMATION_PICTURE.format(shape=shape)
        example = f" Drawn for {n} robots" + (
            f", offsets {[list(o) for o in offsets]}" if offsets else ""
        )
        note = notes.get(shape, "").strip()
        lines += ["", f"### `{shape}`", "", f"{note[:1].upper()}{note[1:]}.{example}.", ""]
        lines.append(f"![formation {shape}, {n} robots]({picture})")
    return "\n".join(lines) + "\n"
