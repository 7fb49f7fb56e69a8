"""Sweeps: an experiment over a grid of settings × seeds × controllers.

An axis is one ``--vary`` argument, ``[LABEL:]PATH[&PATH...]=VALUES``:

- ``PATH`` is a dotted YAML path with list indices, e.g. ``lidar.sigma``, ``formation.shape``,
  ``world.obstacles[0].center[1]``. It must name one setting (a number, a name or true/false)
  of the resolved experiment (``fpfm validate FILE --resolved`` lists them); ``runs`` and
  ``seed`` are set with ``--runs`` and ``--seed`` instead.
- Settings the YAML leaves to a derivation are paths too (:func:`expanded`):
  ``controller.fis.…`` spelled as ``controller.fis`` is written in a YAML (and as ``fpfm fis
  show FILE --json`` prints it), e.g. ``controller.fis.inputs.d_obs.sets.Danger.params[3]``;
  and ``controller.gains.k_tar`` when the gains are ``fis_free_space``. In each cell the
  derived unit — the FIS variable (``inputs.d_obs``), the rule list, or the three gains — is
  first written out as that cell derives it, then the axis value is set; the cell's YAML
  says so (:attr:`Cell.notes`). Values that leave the unit as derived leave it unwritten (one
  settings hash for the same settings).
- ``controller.fis.d_obs_sets`` (``scaled`` or ``paper_universe``: where d_obs's sets sit) is
  set in the YAML as written, and the FIS derived from it (:data:`FIS_CHOICES`).
- An optional section the YAML leaves out (:data:`SWITCHES`: ``odometry``) is the setting
  ``false``; ``odometry=true`` gives it with its defaults (``odometry: {}``).
- ``&`` ties several paths into one axis (they all take the axis value); a path prefixed with
  ``-`` takes the negated value. The narrow passage's walls move apart symmetrically with
  ``wall_y:world.obstacles[0].center[1]&-world.obstacles[1].center[1]=0.5,0.55,0.6``.
- ``LABEL`` (letters, digits, ``_``) names the axis in tables and figures; without it the
  axis is named by its paths as written.
- ``VALUES`` is comma-separated values (``0.1,0.2,0.3``; ``line,wedge``; ``true,false``) or
  ``START:STOP:COUNT``, COUNT evenly spaced numbers from START to STOP inclusive
  (``0.15:0.35:5``). A value takes the type of the setting it goes to; any other name (a
  custom ``controller.kind``) is left to the schema's validation of the cell.

Any number of axes; the grid is their product (first axis slowest), bounded by
:func:`.limits.check_grid`. Each cell's experiment is the YAML with the cell's values
set, validated like a user's file (a whole number where the setting is an integer); a cell
that fails names the axes whose paths the problem concerns. Runs keep their traces in memory;
each finished cell × controller is kept as one file in ``cells/`` (:class:`CellStore`), with
the cell's resolved YAML beside it, so an interrupted sweep resumes where it stopped. Each
sweep has its own folder (:func:`folder_name`): another grid never replaces an earlier one.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import re
import sys
import time
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import yaml

from fpfm_cli.config import Experiment
from fpfm_cli.config.fis import D_OBS_DEFAULT
from fpfm_cli.experiment.controllers import Kind, name_of
from fpfm_cli.experiment.grid import KIND, Axis, Cell, KeyPath, Target, Value, cell_text
from fpfm_cli.experiment.limits import MAX_AXIS_VALUES
from fpfm_cli.experiment.loading import (
    cell_key,
    expanded,
    parse_experiment,
    read_yaml,
    resolved_dict,
)
from fpfm_cli.results import folder as results
from fpfm_cli.results.statistics import swept
from fpfm_cli.runs import engines
from fpfm_cli.runs.engines import Engine, Progress
from fpfm_cli.runs.runner import RunJob
from fpfm_cli.runtime.errors import FpfmError, Interrupted, standing, yaml_path
from fpfm_cli.runtime.files import atomic_write_json, atomic_write_text, finite_json
from fpfm_cli.runtime.text import number

if TYPE_CHECKING:
    import pandas as pd

    from fpfm_cli.studies.suite import SuitePlan

RESERVED = {"runs": "--runs", "seed": "--seed"}
_NAME = r"[A-Za-z_][A-Za-z0-9_]*"
_PATH = re.compile(rf"^{_NAME}(\[\d+\])*(\.{_NAME}(\[\d+\])*)*$")
_PART = re.compile(rf"({_NAME})|\[(\d+)\]")
_LABEL = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")
_BOOLS = {"true": True, "false": False}
MAX_LABELS = 60  # characters of axis labels in a sweep's folder name (file names: 255 bytes)


def parse_path(text: str) -> KeyPath:
    """``world.obstacles[0].center[1]`` → ``('world', 'obstacles', 0, 'center', 1)``."""
    if not _PATH.match(text):
        raise ValueError(
            f"expected a dotted YAML path like lidar.sigma or "
            f"world.obstacles[0].center[1], found {text!r}"
        )
    return tuple(name or int(index) for name, index in _PART.findall(text))


def _token(text: str) -> Value:
    """A number where the text is one (finite), else the text itself."""
    try:
        value = float(text)
    except ValueError:
        if not text:
            raise ValueError("a value between every two commas") from None
        return text
    if not math.isfinite(value):
        raise ValueError(f"finite numbers, found {text!r}")
    return value


def _is_range(text: str) -> bool:
    """``START:STOP:COUNT`` (a number before the first colon, no comma); ``pkg.mod:factory``
    and lists are values."""
    head, colon, _ = text.partition(":")
    try:
        float(head)
    except ValueError:
        return False
    return bool(colon) and "," not in text


def parse_values(text: str) -> tuple[Value, ...]:
    """``0.1,0.2`` → (0.1, 0.2); ``line,wedge`` → ('line', 'wedge'); ``START:STOP:COUNT`` →
    COUNT numbers, both ends included. Typed against the settings by :func:`check_axes`."""
    expected = f"comma-separated values or START:STOP:COUNT (numbers, COUNT >= 2), found {text!r}"
    try:
        if _is_range(text):
            start, stop, count = text.split(":")
            if int(count) < 2:
                raise ValueError
            if int(count) > MAX_AXIS_VALUES:
                raise OverflowError
            values: list[Value] = [
                float(number(v)) for v in np.linspace(float(start), float(stop), int(count))
            ]
        elif not text.strip():  # nothing after the =
            raise ValueError
        else:
            values = [_token(v.strip()) for v in text.split(",")]
    except OverflowError:
        raise ValueError(
            f"values: {int(count):,} values on one axis; at most "
            f"{MAX_AXIS_VALUES:,} (each cell is validated, ~5 ms each)"
        ) from None
    except ValueError as exc:
        why = expected
        if str(exc).startswith(("finite", "a value between")):
            why = str(exc) if str(exc).startswith("finite") else f"{exc}, found {text!r}"
        raise ValueError(f"values: expected {why}") from None
    if not all(isinstance(v, str) or math.isfinite(v) for v in values):
        raise ValueError(f"values: expected finite numbers, found {text!r}")
    if len(set(values)) < len(values):
        raise ValueError(f"values: expected distinct values, found {text!r}")
    return tuple(values)


def parse_vary(argument: str) -> Axis:
    """One ``--vary`` argument as an :class:`Axis` (paths not yet checked against a file)."""
    try:
        keys, sep, values = argument.partition("=")
        if not sep:
            raise ValueError("expected KEY=VALUES, e.g. lidar.sigma=0,0.01,0.02")
        label, _, paths = keys.rpartition(":")
        if label and not _LABEL.match(label):
            raise ValueError(f"label: expected letters, digits and _, found {label!r}")
        targets = []
        for part in paths.split("&"):
            text = part.removeprefix("-")
            targets.append(Target(parse_path(text), text, negate=part.startswith("-")))
        if len({t.path for t in targets}) < len(targets):
            raise ValueError("a path is tied to itself")
        return Axis(argument, label or paths, tuple(targets), parse_values(values))
    except ValueError as exc:
        raise FpfmError(f"--vary {argument!r}: {exc}") from None


def parse_metrics(names: list[str]) -> list[str]:
    """``--metric`` names: distinct per-run statistics (:func:`.statistics.swept`)."""
    known = [s.name for s in swept()]
    for name in names:
        if name not in known:
            raise FpfmError(
                f"--metric {name!r}: expected a per-run statistic, one of {', '.join(known)}"
            )
    if len(set(names)) < len(names):
        raise FpfmError(f"--metric: expected distinct names, found {', '.join(names)}")
    return names


# --- settings the YAML leaves to a derivation ---------------------------------------------


FIS_CHOICES = {"d_obs_sets": D_OBS_DEFAULT}  # keys of controller.fis that choose the derivation
# (config.fis.resolve_fis) and their defaults: set in the YAML as written, never written out


def derived_unit(path: KeyPath) -> KeyPath | None:
    """The part of a derived section that a cell writes out whole before setting ``path``: a
    FIS variable (an override replaces a whole variable), the rule list, the resolution, or
    the gains; None for a setting written as it is."""
    if len(path) > 2 and path[:2] == ("controller", "gains"):
        return path[:2]
    if len(path) > 2 and path[:2] == ("controller", "fis") and path[2] not in FIS_CHOICES:
        return path[:4] if path[2] in ("inputs", "outputs") else path[:3]
    return None


SWITCHES = ("odometry",)  # optional sections: ``--vary odometry=true`` gives one its defaults


def setting_view(exp: Experiment) -> dict[str, Any]:
    """The settings ``--vary`` names: :func:`expanded` with the choices of the FIS's derivation
    in force (:data:`FIS_CHOICES`, e.g. ``controller.fis.d_obs_sets``), and each optional
    section of :data:`SWITCHES` the YAML leaves out as ``false``."""
    view = expanded(exp)
    for section in SWITCHES:
        if view.get(section) is None:
            view[section] = False
    fis = view["controller"].get("fis")
    if isinstance(fis, dict):
        given = exp._fis_override if isinstance(exp._fis_override, dict) else {}
        fis |= {key: given.get(key, default) for key, default in FIS_CHOICES.items()}
    return view


def _find(data: Any, path: KeyPath) -> tuple[bool, Any]:
    """(found, value) of ``path`` in a raw YAML mapping."""
    node = data
    for part in path:
        try:
            node = node[part]
        except (KeyError, IndexError, TypeError):
            return False, None
    return True, node


def _lookup(data: dict[str, Any], path: KeyPath) -> Any:
    return _find(data, path)[1]


# --- checking the axes against the experiment ---------------------------------------------


def _kind(node: Any) -> str:
    """What a setting holds: ``number`` (also an unset optional one), ``bool`` or ``name``."""
    if isinstance(node, bool):
        return "bool"
    if node is None or isinstance(node, int | float):
        return "number"
    return "name"


def _check_target(target: Target, view: dict[str, Any]) -> str | None:
    """Why ``target`` is not one setting of the expanded experiment (None if it is)."""
    if target.path[0] in RESERVED:
        return f"{target.text}: set it with {RESERVED[target.path[0]]}, not --vary"
    section = target.path[0]
    if len(target.path) > 1 and section in SWITCHES and view.get(section) is False:
        return (
            f"{target.text}: {section} is off in this experiment: give `{section}: {{}}` in the "
            f"YAML to vary its keys, or vary {section}=true"
        )
    node: Any = view
    for k, part in enumerate(target.path):
        here = yaml_path(target.path[:k]) or "the experiment"
        if isinstance(part, int):
            if not isinstance(node, list):
                return f"{yaml_path(target.path[: k + 1])}: {here} is not a list"
            if part >= len(node):
                return f"{yaml_path(target.path[: k + 1])}: {here} has {len(node)} entries"
        elif not isinstance(node, dict) or part not in node:
            keys = ", ".join(node) if isinstance(node, dict) else "none"
            return f"{yaml_path(target.path[: k + 1])}: not a setting ({here} has: {keys})"
        node = node[part]
    if isinstance(node, dict):
        return f"{target.text}: a mapping; vary one of its keys ({', '.join(node)})"
    if isinstance(node, list):
        return f"{target.text}: a list; vary one of its entries ({target.text}[0], …)"
    return None


def _typed(axis: Axis, kind: str) -> tuple[Value, ...]:
    """The axis's values as the setting's type (ValueError naming the first misfit)."""
    text = {v: number(v) for v in axis.values}
    if kind == "number":
        bad = [v for v in axis.values if isinstance(v, str)]
        if bad:
            raise ValueError(f"expected numbers (the setting is a number), found {bad[0]!r}")
        return axis.values
    if kind == "bool":
        misfits = [text[v] for v in axis.values if text[v].lower() not in _BOOLS]
        if misfits:
            raise ValueError(f"expected true or false, found {misfits[0]!r}")
        values = tuple(_BOOLS[text[v].lower()] for v in axis.values)
        if len(set(values)) < len(values):
            raise ValueError("expected distinct values")
        return values
    return tuple(text[v] for v in axis.values)


def check_axes(axes: list[Axis], view: dict[str, Any]) -> list[Axis]:
    """The axes typed against the expanded experiment ``view`` (:func:`expanded`): every path
    names a distinct setting, tied paths hold the same type, each value fits it."""
    if not axes:
        raise FpfmError("--vary: give at least one KEY=VALUES")
    labels = [axis.label for axis in axes]
    twice = [label for label in labels if labels.count(label) > 1]
    if twice:
        raise FpfmError(f"--vary: two axes are both named {twice[0]!r}")
    seen: set[KeyPath] = set()
    typed = []
    for axis in axes:
        kinds = set()
        for target in axis.targets:
            why = _check_target(target, view)
            if why is None and target.path in seen:
                why = f"{target.text}: already varied by another --vary"
            if why is not None:
                raise FpfmError(f"--vary {axis.argument!r}: {why}")
            seen.add(target.path)
            kinds.add(_kind(_lookup(view, target.path)))
        try:
            if len(kinds) > 1:
                raise ValueError(f"tied paths hold different types ({', '.join(sorted(kinds))})")
            values = _typed(axis, kinds.pop())
        except ValueError as exc:
            raise FpfmError(f"--vary {axis.argument!r}: {exc}") from None
        if any(t.negate for t in axis.targets) and not all(isinstance(v, float) for v in values):
            raise FpfmError(f"--vary {axis.argument!r}: only numbers can be negated (-PATH)")
        typed.append(Axis(axis.argument, axis.label, axis.targets, values))
    return typed


def sweep_id(base: Experiment, axes: list[Axis], controllers: list[str] | None) -> str:
    """8 hex digits of SHA-256 over what a sweep's results depend on: the base experiment's
    settings hash, runs and seed, each axis's paths (and signs) and values, the controllers
    (None: each cell's own ``controller.kind``). Labels and ``--metric`` only name and draw."""
    record = [
        settings_hash(base),
        base.runs,
        base.seed,
        [[[[t.text, t.negate] for t in a.targets], list(a.values)] for a in axes],
        controllers,
    ]
    return hashlib.sha256(json.dumps(record).encode()).hexdigest()[:8]


def folder_name(base: Experiment, axes: list[Axis], controllers: list[str] | None) -> str:
    """``sweep-<label>-<label>-<id>`` (:func:`sweep_id`): the same sweep run again finds its
    folder (and resumes), any other sweep gets its own. The labels are cut to
    :data:`MAX_LABELS` characters (the id keeps names apart), so the name always fits the file
    system."""
    labels = "-".join(re.sub(r"[^A-Za-z0-9_.]+", "_", a.label) for a in axes)
    return f"sweep-{labels[:MAX_LABELS].rstrip('-_.')}-{sweep_id(base, axes, controllers)}"


# --- building the cells -------------------------------------------------------------------


def set_value(data: dict[str, Any], path: KeyPath, value: Any) -> None:
    """Set ``path`` in a raw YAML mapping, creating missing mappings (defaults) on the way."""
    node: Any = data
    try:
        for k, part in enumerate(path[:-1]):
            if isinstance(part, str) and part not in node:
                node[part] = {}
            node = node[part]
            if not isinstance(node, dict | list):
                raise FpfmError(
                    f"{yaml_path(path[: k + 1])}: the YAML gives {node!r} here; write it "
                    f"as a mapping to vary {yaml_path(path)}"
                )
        node[path[-1]] = value
    except (KeyError, IndexError, TypeError):
        raise FpfmError(f"{yaml_path(path)}: the YAML has no such place to set") from None


def _concerns(line: str, axes: list[Axis], source: str) -> list[Axis]:
    """The axes whose paths a validation problem's field contains or lies in (all if none)."""
    where = line.removeprefix(f"{source}: ").split(": ", 1)[0]
    try:
        field = parse_path(where)
    except ValueError:
        return axes
    hit = [
        a
        for a in axes
        if any(t.path[: len(field)] == field or field[: len(t.path)] == t.path for t in a.targets)
    ]
    return hit or axes


def _parse_cell(
    data: dict[str, Any],
    axes: list[Axis],
    values: tuple[Value, ...],
    source: str,
    kinds: Sequence[str],
):
    try:
        return parse_experiment(copy.deepcopy(data), source, kinds)
    except FpfmError as exc:
        named = _concerns(exc.lines[0], axes, source)
        problems = "; ".join(line.removeprefix(f"{source}: ") for line in exc.lines)
        arguments = " ".join(f"--vary {a.argument!r}" for a in named)
        raise FpfmError(f"{arguments}: cell {cell_text(axes, values)}: {problems}") from None


def _set_targets(
    data: dict[str, Any], settings: list[tuple[Target, Value]], whole: set[KeyPath]
) -> None:
    for target, value in settings:
        v: Any = -float(value) if target.negate else value  # check_axes: numbers only
        if target.path in whole and isinstance(v, float) and v.is_integer():
            v = int(v)
        if len(target.path) == 1 and target.path[0] in SWITCHES and isinstance(v, bool):
            v = {} if v else None  # an optional section on (its defaults) or left out
        set_value(data, target.path, v)


def _printed(node: Any) -> Any:
    """``node`` with every float as :func:`.markdown.number` prints it (12 significant digits)."""
    if isinstance(node, dict):
        return {k: _printed(v) for k, v in node.items()}
    if isinstance(node, list):
        return [_printed(v) for v in node]
    return float(number(node)) if isinstance(node, float) else node


def _derived_note(unit: KeyPath, written: Any, raw: dict[str, Any]) -> str | None:
    """What a cell wrote out that the YAML did not give (None if the YAML gave it)."""
    found, given = _find(raw, unit)
    if found and (unit != ("controller", "gains") or isinstance(given, dict)):
        return None
    if unit == ("controller", "gains"):
        gains = ", ".join(f"{k}={number(v)}" for k, v in written.items())
        return (
            "controller.gains: fis_free_space, written out as the FIS's output in free "
            f"space ({gains})"
        )
    return f"{yaml_path(unit)}: not in the YAML, written out as derived in this cell"


def _cell(
    raw: dict[str, Any],
    axes: list[Axis],
    values: tuple[Value, ...],
    source: str,
    whole: set[KeyPath],
    kinds: Sequence[str],
) -> Cell:
    """One grid point: the YAML with its values set (derived units written out first). A unit
    the YAML does not give stays derived when the values leave it as the cell derives it (to
    the 12 digits sweep tables print), so that the same settings get one settings hash."""
    settings = [(t, v) for a, v in zip(axes, values, strict=True) for t in a.targets]
    direct = [(t, v) for t, v in settings if derived_unit(t.path) is None]
    derived = [(t, v) for t, v in settings if derived_unit(t.path) is not None]
    data = copy.deepcopy(raw)
    _set_targets(data, direct, whole)
    notes = []
    if derived:
        view = expanded(_parse_cell(data, axes, values, source, kinds))
        for unit in dict.fromkeys(derived_unit(t.path) for t, _ in derived):
            assert unit is not None
            written = copy.deepcopy(_lookup(view, unit))
            mine = [(t, v) for t, v in derived if derived_unit(t.path) == unit]
            note = _derived_note(unit, written, raw)
            if note is not None:
                trial = copy.deepcopy(view)
                _set_targets(trial, mine, whole)
                if _printed(_lookup(trial, unit)) == _printed(written):
                    continue  # the values are the derived ones: the YAML stays as it is
                notes.append(note)
            set_value(data, unit, written)
            _set_targets(data, mine, whole)
    experiment = _parse_cell(data, axes, values, source, kinds)
    text = cell_text(axes, values)
    return Cell(values, experiment, text, settings_hash(experiment), tuple(notes))


def build_cells(
    raw: dict[str, Any], axes: list[Axis], source: str, kinds: Sequence[str] = ()
) -> list[Cell]:
    """Every grid point's experiment (first axis slowest), each validated like a user's file
    for the controllers ``kinds`` (none: its own controller.kind; a value goes in as a whole
    number where the base experiment has an integer)."""
    view = setting_view(parse_experiment(copy.deepcopy(raw), source, kinds))
    whole = {t.path for a in axes for t in a.targets if type(_lookup(view, t.path)) is int}
    return [
        _cell(raw, axes, values, source, whole, kinds)
        for values in itertools.product(*(axis.values for axis in axes))
    ]


def settings_hash(exp: Experiment) -> str:
    """A cell's settings hash, the results store's (:func:`.results.settings_hash`): the
    sweep's tables, its cells/ and the store join on it."""
    return results.settings_hash(expanded(exp))


def cell_yaml(cell: Cell) -> str:
    """The cell's resolved experiment as YAML (``fpfm run`` takes it), headed by its values
    and what it wrote out that the base YAML did not give."""
    head = [f"# sweep cell {cell.text} (settings {cell.settings})"]
    head += [f"# {note}" for note in cell.notes]
    if cell.experiment._fis_override is None:
        head.append("# controller.fis: derived from formation.r_form, controller.r_tar, r_obs")
    body = yaml.safe_dump(resolved_dict(cell.experiment), sort_keys=False, allow_unicode=True)
    return "\n".join(head) + "\n" + body


class CellStore:
    """The finished cells × controllers of a sweep, one JSON file each in ``folder`` with the
    cell's YAML beside it (``<settings>.yaml``): written as each completes (never a partial
    one), reused when the same sweep runs again. ``controllers`` None: each cell runs its own
    ``controller.kind`` (an axis varies it)."""

    def __init__(self, folder: Path, cells: list[Cell], controllers: list[str] | None) -> None:
        self.folder = Path(folder)
        self.groups = [  # the table's order
            (cell, c) for cell in cells for c in (controllers or [cell.experiment.controller.kind])
        ]
        self.keys = [cell_key(cell.experiment, c) for cell, c in self.groups]
        self.done: dict[int, list[dict[str, Any]]] = {}
        for g, (cell, c) in enumerate(self.groups):
            runs = self._read(self.folder / f"{self.keys[g]}.json", cell, c)
            if runs is not None:
                self.done[g] = runs
        self._jobs = [
            (g, RunJob(cell.experiment, c, k, None))
            for g, (cell, c) in enumerate(self.groups)
            if g not in self.done
            for k in range(1, cell.experiment.runs + 1)
        ]
        self._partial: dict[int, dict[int, dict[str, Any]]] = {}

    @staticmethod
    def _read(path: Path, cell: Cell, controller: str) -> list[dict[str, Any]] | None:
        """The runs ``path`` keeps of ``cell`` × ``controller``, checked field by field and
        against its checksum; None if it is absent, or else (damaged, edited, a link) with one
        warning naming it: the cell runs again."""
        try:
            why = "a symbolic link" if path.is_symlink() else None
            record = None if why else json.loads(path.read_text(encoding="utf-8"))
        except FileNotFoundError:
            return None
        except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
            why, record = getattr(exc, "strerror", None) or str(exc), None
        why = why or _cell_problem(record, cell.experiment, name_of(controller))
        if why is None and record is not None:
            return record["runs"]
        print(
            f"warning: {path}: not a cell as fpfm wrote it ({why}); running it again",
            file=sys.stderr,
        )
        return None

    def pending_jobs(self) -> list[RunJob]:
        """The runs of the cells not kept, in table order."""
        return [job for _, job in self._jobs]

    def on_done(self, k: int, result: dict[str, Any]) -> None:
        """Job k of :meth:`pending_jobs` finished; a completed cell × controller is written."""
        g, job = self._jobs[k]
        part = self._partial.setdefault(g, {})
        part[job.run] = result
        cell, controller = self.groups[g]
        if len(part) == cell.experiment.runs:
            self.done[g] = [part[r] for r in sorted(part)]
            yaml_file = self.folder / f"{cell.settings}.yaml"
            if not yaml_file.exists():
                atomic_write_text(yaml_file, cell_yaml(cell))
            record = {
                "controller": controller,
                "values": list(cell.values),
                "settings": cell.settings,
                "runs": self.done[g],
            }
            atomic_write_json(
                self.folder / f"{self.keys[g]}.json", record | {"sha256": _checksum(record)}
            )
            del self._partial[g]

    @property
    def kept(self) -> int:
        """Cells × controllers finished: kept from an earlier run or written since."""
        return len(self.done)

    def runs(self) -> list[tuple[Cell, str, list[dict[str, Any]]]]:
        """(cell, controller, its runs' summary entries) per cell × controller, table order."""
        return [(cell, c, self.done[g]) for g, (cell, c) in enumerate(self.groups)]


CELL_FIELDS = ("controller", "values", "settings", "runs")  # a cell file's, beside its sha256


def _checksum(record: dict[str, Any]) -> str:
    """SHA-256 of a cell file's :data:`CELL_FIELDS` as strict JSON writes them."""
    clean = finite_json({k: record.get(k) for k in CELL_FIELDS})
    return hashlib.sha256(json.dumps(clean, sort_keys=True).encode()).hexdigest()


def _cell_problem(record: Any, exp: Experiment, controller: str) -> str | None:
    """Why ``record`` (a cell file's JSON) is not ``exp.runs`` finished runs of ``controller``
    as written (its runs as summary.json checks them, its checksum), or None."""
    if not isinstance(record, dict):
        return f"a JSON object, found a {type(record).__name__}"
    runs: Any = record.get("runs")
    why = results.cell_runs_problem(runs, controller, exp.seed, exp.n_robots)
    if why is None and len(runs) != exp.runs:
        why = f"{exp.runs} runs, found {len(runs)}"
    if why is None and record.get("sha256") != _checksum(record):
        why = "the checksum it was written with: it was changed since"
    return why


def cell_store(
    folder: Path, cells: list[Cell], controllers: list[str] | None, what: str = "sweep"
) -> CellStore:
    """The :class:`CellStore` of ``folder/cells``, the folder made now (before any run: one
    that cannot be made fails at once, not after the runs)."""
    try:
        (folder / "cells").mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise FpfmError(f"{folder}: cannot create the {what}'s folder ({exc.strerror})") from None
    return CellStore(folder / "cells", cells, controllers)


def run_cells(
    store: CellStore, engine: Engine | None, progress: Progress, what: str = "sweep"
) -> tuple[int, float]:
    """The runs of the cells ``store`` does not keep, on ``engine`` (default the process
    pool), each finished cell × controller kept as it completes; (runs, wall time [s]). An
    interruption says how many cells × controllers are kept for the next ``what`` to resume
    (after the runs: that all are, and the same ``what`` publishes them)."""
    job_list = store.pending_jobs()
    start = time.perf_counter()
    unit, n = "cells × controllers", len(store.groups)
    try:
        engines.run(engine or engines.Pool(), job_list, progress, on_done=store.on_done)
    except Interrupted as exc:
        exc.done, exc.total, exc.unit = store.kept, n, unit
        exc.kept = f"those kept in {store.folder}; run the same {what} to resume"
        raise
    kept = f"all kept in {store.folder}; the same {what} publishes them, running none again"
    standing(done=n, total=n, unit=unit, kept=kept)
    return len(job_list), time.perf_counter() - start


# --- the use-case ---------------------------------------------------------------------------

UNSTORED = "the results store not updated: the same sweep updates it, running no cell"


def _add_to_store(experiment_dir: Path, folder: Path, store: CellStore, source: str) -> Path:
    """Add the published sweep ``folder``'s runs to the results store (its Parquet file); one
    line, if that fails, saying that the sweep is published and the store not updated."""
    from fpfm_cli.results import store as results_store

    try:
        return results_store.append_runs(
            experiment_dir,
            [(cell.experiment, entries) for cell, _, entries in store.runs()],
            "sweep",
            source,
            sweep=folder.name,
        )
    except OSError as exc:  # a full disk
        why = f"{exc.filename or experiment_dir / results.STORE}: {exc.strerror or exc}"
        raise FpfmError(f"{folder}: published, but {why}; {UNSTORED}") from None


DEFAULT_METRICS = ("success", "stuck_time")


@dataclass(frozen=True)
class SweepPlan:
    """What a sweep is about to do: the base experiment and where it came from, the axes,
    cells and controllers (None: each cell's own ``controller.kind``), the metrics, the sweep's
    folder and its store of finished cells (:attr:`CellStore.kept` of them from an earlier
    run)."""

    base: Experiment
    source: str
    axes: list[Axis]
    cells: list[Cell]
    controllers: list[str] | None
    metrics: list[str]
    folder: Path
    store: CellStore
    suite: SuitePlan | None = None  # with --suite: its worlds, each running every cell

    @property
    def cells_by_controller(self) -> int:
        """Cells × controllers."""
        return len(self.cells) * (1 if self.controllers is None else len(self.controllers))

    @property
    def worlds(self) -> int:
        """The worlds each cell runs in: the suite's, else 1."""
        return 1 if self.suite is None else len(self.suite.worlds)


@dataclass(frozen=True)
class Swept:
    """A published sweep: its plan, the files written (the sweep's, the results store, and
    report.md when it was rebuilt), the summary table (sweep.csv: one row per cell ×
    controller × metric), the runs it ran, their wall time [s], and why report.md was not
    rebuilt (None if it was, or if there is none)."""

    plan: SweepPlan
    written: list[Path]
    table: pd.DataFrame
    ran: int
    seconds: float
    report_warning: str | None = None

    @property
    def folder(self) -> Path:
        return self.plan.folder


@dataclass(frozen=True)
class _Grid:
    """A sweep's plan before its folder is read: :class:`SweepPlan`'s fields but the store,
    and ``every``, the cells of every world (world-major; ``cells`` without a suite)."""

    base: Experiment
    source: str
    axes: list[Axis]
    cells: list[Cell]
    every: list[Cell]
    controllers: list[str] | None
    metrics: list[str]
    folder: Path
    suite: SuitePlan | None

    def plan(self, store: CellStore) -> SweepPlan:
        g = self
        return SweepPlan(
            g.base, g.source, g.axes, g.cells, g.controllers, g.metrics, g.folder, store, g.suite
        )


def base_experiment(
    experiment: str | Path | Experiment,
    runs: int | None,
    seed: int | None,
    source: str | None,
    kinds: Sequence[Kind],
) -> tuple[str, dict[str, Any], Experiment]:
    """Where the base came from, its YAML (with ``runs``, ``seed``) and its experiment, whose
    ``controller:`` may hold the settings of ``kinds``."""
    from fpfm_cli.studies.run import FROM_PYTHON

    if isinstance(experiment, Experiment):
        where, raw = source or FROM_PYTHON, resolved_dict(experiment)
    else:
        from fpfm_cli.experiment.catalog import resolve_experiment

        path = resolve_experiment(str(experiment))
        where, raw = str(path), read_yaml(path)
    raw = raw | {k: v for k, v in (("runs", runs), ("seed", seed)) if v is not None}
    return where, raw, parse_experiment(raw, where, [k for k in kinds if isinstance(k, str)])


def _plan(
    experiment: str | Path | Experiment | None,
    vary: Iterable[str],
    controllers: str | Sequence[Kind] | None,
    metrics: Iterable[str],
    runs: int | None,
    seed: int | None,
    out: Path,
    source: str | None,
    suite: str | None = None,
) -> _Grid:
    """Everything checked before the sweep's folder is touched."""
    from fpfm_cli.experiment.limits import check_command, check_counts, check_grid, run_seconds
    from fpfm_cli.studies.compare import names

    check_counts(runs, None, seed)
    chosen_metrics = parse_metrics(list(metrics))
    axes = [parse_vary(v) for v in vary]
    kinds: list[str] | None
    if any(t.path == KIND for a in axes for t in a.targets):
        if controllers is not None:
            raise FpfmError(
                "--controllers: not with --vary controller.kind=... (each cell runs its "
                "own controller.kind)"
            )
        kinds = None
    else:
        kinds = names(controllers if controllers is not None else "fis,fixed")
    if suite is not None and kinds is None:
        raise FpfmError(
            "--suite: not with --vary controller.kind=... (name the controllers with --controllers)"
        )
    from fpfm_cli.studies import suite as suites

    chosen_suite = suites.instead_of_file(experiment, suite, kinds or (), runs, seed)
    if chosen_suite is None:
        assert experiment is not None  # instead_of_file: a FILE without a suite
        where, raw, base = base_experiment(experiment, runs, seed, source, kinds or ())
        bases = [(raw, where)]
    else:
        where, base = chosen_suite.spec.source, chosen_suite.experiments[0]
        bases = list(zip(chosen_suite.raws(), chosen_suite.sources(), strict=True))
    axes = check_axes(axes, setting_view(base))
    check_grid(" ".join(f"--vary {a.argument!r}" for a in axes), [len(a.values) for a in axes])
    every = [build_cells(raw, axes, where_w, kinds or ()) for raw, where_w in bases]
    cells = [cell for world in every for cell in world]
    per_cell = 1 if kinds is None else len(kinds)
    n_cells = len(cells) * per_cell
    cell_seconds = sum(run_seconds(c.experiment) * c.experiment.runs for c in cells)
    worlds = "" if chosen_suite is None else f" × {len(bases)} worlds"
    what = f"{len(every[0]) * per_cell} cells{worlds} × {base.runs} runs"
    check_command(what, base, n_cells * base.runs, seconds=cell_seconds * per_cell)
    if chosen_suite is None:
        folder = Path(out) / base.name / folder_name(base, axes, kinds)
    else:
        family = chosen_suite.spec.family.name
        name = f"{folder_name(base, axes, kinds)}-{len(bases)}worlds"
        folder = Path(out) / "worlds" / family / name
    return _Grid(base, where, axes, every[0], cells, kinds, chosen_metrics, folder, chosen_suite)


def sweep(
    experiment: str | Path | Experiment | None,
    vary: Iterable[str],
    controllers: str | Sequence[Kind] | None = None,
    metrics: Iterable[str] = DEFAULT_METRICS,
    runs: int | None = None,
    seed: int | None = None,
    out: Path = Path("reports"),
    engine: Engine | None = None,
    progress: Progress | None = None,
    source: str | None = None,
    suite: str | None = None,
) -> Swept:
    """``fpfm sweep``: run the grid of ``vary`` (``--vary`` arguments) × seeds × controllers
    (``"fis,fixed"`` or a list; default fis and fixed, with a ``controller.kind`` axis each
    cell's own); write sweep_runs.csv, sweep.csv, sweep.md and a heat map per metric in the
    sweep's folder under ``out/<name>``, add the runs to the store, and rebuild an existing
    report.md. Finished cells are kept in ``cells/``: the same sweep again resumes.

    With ``suite`` (``SPEC[:N]``, ``experiment`` None) every cell runs in each of the
    family's first N worlds × ``runs`` seeds (default 1) and its statistics are over those
    (world, seed) runs; the sweep's folder is under ``out/worlds/<family>``, and there is no
    results store or report.md to update."""
    from fpfm_cli.report import sweep_report
    from fpfm_cli.results.folder import store_table
    from fpfm_cli.results.transaction import Staged, locked, recover

    grid = _plan(experiment, vary, controllers, metrics, runs, seed, out, source, suite)
    folder, told = grid.folder, progress or engines.Silent()
    experiment_dir = folder.parent
    with locked(experiment_dir):
        store_table(experiment_dir)  # a damaged store refused before any cell runs
        recover(folder)
        store = cell_store(folder, grid.every, grid.controllers)
        plan = grid.plan(store)
        told.planned(plan)
        ran, wall = run_cells(store, engine, told)
        groups = store.runs() if plan.suite is None else plan.suite.pooled(store.runs())
        staged = Staged(folder)
        try:
            staged.make()
            written, table = sweep_report.write_sweep(
                staged.path, plan.base, plan.source, plan.axes, plan.cells, groups,
                plan.metrics, None if plan.suite is None else plan.suite.about(),
            )  # fmt: skip
            staged.publish(UNSTORED if plan.suite is None else "nothing else was left")
        finally:
            recover(folder)
        if plan.suite is not None:  # a suite's worlds have no experiment folder or store
            return Swept(plan, [folder / p.name for p in written], table, ran, wall)
        parquet = _add_to_store(experiment_dir, folder, store, plan.source)
        written = [*(folder / p.name for p in written), parquet.parent]
        warning = None
        report_md = experiment_dir / "report.md"
        if report_md.exists():  # rebuilt from the store, as fpfm report would
            standing(after=f"publishing {folder} and the store", kept=f"{report_md} not rebuilt")
            from fpfm_cli.report.paper_report import build_report

            try:
                build_report(experiment_dir)
                written.append(report_md)
            except FpfmError as exc:  # the sweep's results stand; the old report is kept
                warning = str(exc)
    return Swept(plan, written, table, ran, wall, warning)
