"""Robustness sweeps: an experiment over a grid of settings × seeds × controllers.

An axis is one ``--vary`` argument, ``[LABEL:]PATH[&PATH...]=VALUES``:

- ``PATH`` is a dotted YAML path with list indices, e.g. ``lidar.sigma``, ``comms.delay``,
  ``controller.r_obs``, ``world.obstacles[0].center[1]``. It must name a number of the resolved
  experiment (``fpfm validate FILE --resolved`` lists them); ``runs`` and ``seed`` are set
  with ``--runs`` and ``--seed`` instead.
- ``&`` ties several paths into one axis (they all take the axis value); a path prefixed with
  ``-`` takes the negated value. The narrow passage's walls move apart symmetrically with
  ``wall_y:world.obstacles[0].center[1]&-world.obstacles[1].center[1]=0.5,0.55,0.6``.
- ``LABEL`` (letters, digits, ``_``) names the axis in tables and figures; without it the
  axis is named by its paths as written.
- ``VALUES`` is comma-separated numbers (``0.1,0.2,0.3``) or ``START:STOP:COUNT``, COUNT
  evenly spaced values from START to STOP inclusive (``0.15:0.35:5``).

At most two axes (a heat map has two). Each cell's experiment is the YAML with the cell's
values set, validated like a user's file (a whole number where the setting is an integer).
Runs keep their traces in memory; each finished cell × controller is kept as one file in
``cells/`` (:class:`CellStore`), so an interrupted sweep resumes where it stopped; the
table, ``sweep.md`` and the heat maps are written when every cell is done.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import re
from pathlib import Path
from typing import Any

import numpy as np

from fpfm_cli.analysis.sweep_report import Axis, Cell, KeyPath, Target, cell_text, fmt
from fpfm_cli.config import Experiment
from fpfm_cli.config.fis import spec_to_dict
from fpfm_cli.errors import FpfmError, yaml_path
from fpfm_cli.io import atomic_write_json
from fpfm_cli.limits import MAX_AXIS_VALUES
from fpfm_cli.loading import parse_experiment, resolved_dict
from fpfm_cli.provenance import provenance
from fpfm_cli.runner import RunJob, fixed_gains

MAX_AXES = 2
RESERVED = {"runs": "--runs", "seed": "--seed"}
_NAME = r"[A-Za-z_][A-Za-z0-9_]*"
_PATH = re.compile(rf"^{_NAME}(\[\d+\])*(\.{_NAME}(\[\d+\])*)*$")
_PART = re.compile(rf"({_NAME})|\[(\d+)\]")
_LABEL = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


def parse_path(text: str) -> KeyPath:
    """``world.obstacles[0].center[1]`` → ``('world', 'obstacles', 0, 'center', 1)``."""
    if not _PATH.match(text):
        raise ValueError(
            f"expected a dotted YAML path like lidar.sigma or "
            f"world.obstacles[0].center[1], found {text!r}"
        )
    return tuple(name or int(index) for name, index in _PART.findall(text))


def parse_values(text: str) -> tuple[float, ...]:
    """``0.1,0.2`` → (0.1, 0.2); ``START:STOP:COUNT`` → COUNT values, both ends included."""
    expected = f"comma-separated numbers or START:STOP:COUNT (COUNT >= 2), found {text!r}"
    try:
        if ":" in text:
            start, stop, count = text.split(":")
            if int(count) < 2:
                raise ValueError
            if int(count) > MAX_AXIS_VALUES:
                raise OverflowError
            values = [float(fmt(v)) for v in np.linspace(float(start), float(stop), int(count))]
        else:
            values = [float(v) for v in text.split(",")]
    except OverflowError:
        raise ValueError(
            f"values: {int(count):,} values on one axis; at most "
            f"{MAX_AXIS_VALUES:,} (each cell is validated, ~5 ms each)"
        ) from None
    except ValueError:
        raise ValueError(f"values: expected {expected}") from None
    if not all(math.isfinite(v) for v in values):
        raise ValueError(f"values: expected finite numbers, found {text!r}")
    if len(set(values)) < len(values):
        raise ValueError(f"values: expected distinct numbers, found {text!r}")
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


def _check_target(target: Target, resolved: dict[str, Any]) -> str | None:
    """Why ``target`` is not a number of the resolved experiment (None if it is)."""
    if target.path[0] in RESERVED:
        return f"{target.text}: set it with {RESERVED[target.path[0]]}, not --vary"
    node: Any = resolved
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
    if isinstance(node, bool) or not (node is None or isinstance(node, int | float)):
        return f"{target.text}: not a number ({node!r}); --vary sets numbers"
    return None


def folder_name(axes: list[Axis]) -> str:
    """One folder per grid: ``sweep-<label>-<label>`` (so sweeps don't overwrite each other)."""
    return "sweep-" + "-".join(re.sub(r"[^A-Za-z0-9_.]+", "_", a.label) for a in axes)


def check_axes(axes: list[Axis], resolved: dict[str, Any]) -> None:
    """Every axis's paths name distinct numbers of the experiment; at most :data:`MAX_AXES`."""
    if not axes:
        raise FpfmError("--vary: give at least one KEY=VALUES")
    if len(axes) > MAX_AXES:
        raise FpfmError(
            f"--vary: at most {MAX_AXES} axes (a heat map has two), found "
            f"{len(axes)}; tie paths that move together with &"
        )
    labels = [axis.label for axis in axes]
    if len(set(labels)) < len(labels):
        raise FpfmError(f"--vary: two axes are both named {labels[0]!r}")
    seen: set[KeyPath] = set()
    for axis in axes:
        for target in axis.targets:
            why = _check_target(target, resolved)
            if target.path[:2] == ("controller", "fis"):
                why = (
                    f"{target.text}: FIS settings cannot be swept (an override replaces a "
                    "whole variable); copy the experiment and edit controller.fis instead"
                )
            if why is None and target.path in seen:
                why = f"{target.text}: already varied by another --vary"
            if why is not None:
                raise FpfmError(f"--vary {axis.argument!r}: {why}")
            seen.add(target.path)


def set_value(data: dict[str, Any], path: KeyPath, value: float) -> None:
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


def _lookup(resolved: dict[str, Any], path: KeyPath) -> Any:
    node: Any = resolved
    for part in path:
        node = node[part]
    return node


def build_cells(raw: dict[str, Any], axes: list[Axis], source: str) -> list[Cell]:
    """Every grid point's experiment (first axis slowest), each validated like a user's file
    (a value goes in as a whole number where the base experiment has an integer)."""
    resolved = resolved_dict(parse_experiment(copy.deepcopy(raw), source))
    whole = {t.path for a in axes for t in a.targets if type(_lookup(resolved, t.path)) is int}
    cells = []
    for values in itertools.product(*(axis.values for axis in axes)):
        data = copy.deepcopy(raw)
        try:
            for axis, value in zip(axes, values, strict=True):
                for target in axis.targets:
                    v = -value if target.negate else value
                    set_value(
                        data,
                        target.path,
                        int(v) if target.path in whole and float(v).is_integer() else v,
                    )
            experiment = parse_experiment(data, source)
        except FpfmError as exc:
            problems = "; ".join(line.removeprefix(f"{source}: ") for line in exc.lines)
            arguments = " ".join(f"--vary {a.argument!r}" for a in axes)
            raise FpfmError(f"{arguments}: cell {cell_text(axes, values)}: {problems}") from None
        cells.append(Cell(values, experiment, fixed_gains(experiment).model_dump()))
    return cells


def cell_key(exp: Experiment, controller: str) -> str:
    """What a cell's results depend on: the resolved experiment, its FIS as derived, the
    controller, fpfm's code and the platform's libm (:func:`~fpfm_cli.provenance.provenance`)."""
    record = [resolved_dict(exp), spec_to_dict(exp.fis), controller, provenance()]
    text = json.dumps(record, sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


class CellStore:
    """The finished cells × controllers of a sweep, one JSON file each in ``folder``: written
    as each completes (never a partial one), reused when the same sweep runs again."""

    def __init__(self, folder: Path, cells: list[Cell], controllers: list[str]) -> None:
        self.folder = Path(folder)
        self.groups = [(cell, c) for cell in cells for c in controllers]  # the table's order
        self.keys = [cell_key(cell.experiment, c) for cell, c in self.groups]
        self.done: dict[int, list[dict[str, Any]]] = {}
        for g, (cell, _) in enumerate(self.groups):
            runs = self._read(self.folder / f"{self.keys[g]}.json")
            if runs is not None and len(runs) == cell.experiment.runs:
                self.done[g] = runs
        self.kept = len(self.done)
        self._jobs = [
            (g, RunJob(cell.experiment, c, k, None))
            for g, (cell, c) in enumerate(self.groups)
            if g not in self.done
            for k in range(1, cell.experiment.runs + 1)
        ]
        self._partial: dict[int, dict[int, dict[str, Any]]] = {}

    @staticmethod
    def _read(path: Path) -> list[dict[str, Any]] | None:
        try:
            runs = json.loads(path.read_text(encoding="utf-8"))["runs"]
        except (OSError, ValueError, KeyError, TypeError):
            return None  # absent or damaged: run the cell again
        return runs if isinstance(runs, list) else None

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
            atomic_write_json(
                self.folder / f"{self.keys[g]}.json",
                {"controller": controller, "values": list(cell.values), "runs": self.done[g]},
            )
            del self._partial[g]
            self.kept += 1

    def results(self) -> list[dict[str, Any]]:
        """Every run's summary entry: cells × controllers × runs 1..K."""
        return [run for g in range(len(self.groups)) for run in self.done[g]]
