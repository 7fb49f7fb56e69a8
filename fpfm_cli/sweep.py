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
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from fpfm_cli.analysis import compare
from fpfm_cli.analysis.report import markdown_table
from fpfm_cli.config import Experiment, parse_experiment, resolved_dict
from fpfm_cli.control.fis import spec_to_dict
from fpfm_cli.errors import FpfmError
from fpfm_cli.io import atomic_savefig, atomic_write, atomic_write_json, atomic_write_text
from fpfm_cli.limits import MAX_AXIS_VALUES
from fpfm_cli.provenance import provenance
from fpfm_cli.runner import RunJob, fixed_gains

MAX_AXES = 2
RESERVED = {"runs": "--runs", "seed": "--seed"}
_NAME = r"[A-Za-z_][A-Za-z0-9_]*"
_PATH = re.compile(rf"^{_NAME}(\[\d+\])*(\.{_NAME}(\[\d+\])*)*$")
_PART = re.compile(rf"({_NAME})|\[(\d+)\]")
_LABEL = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")

KeyPath = tuple[str | int, ...]


@dataclass(frozen=True)
class Target:
    """One YAML path an axis sets, negated or not."""

    path: KeyPath
    text: str  # the path as written, without the sign
    negate: bool = False


@dataclass(frozen=True)
class Axis:
    """One --vary argument: a label, the paths it sets and its values."""

    argument: str
    label: str
    targets: tuple[Target, ...]
    values: tuple[float, ...]

    def describe(self) -> str:
        """``label`` = path = −path ∈ {values}."""
        paths = " = ".join(("−" if t.negate else "") + t.text for t in self.targets)
        name = f"`{self.label}` = {paths}" if paths != self.label else f"`{paths}`"
        return f"{name} ∈ {{{', '.join(map(fmt, self.values))}}}"


def fmt(value: float) -> str:
    """A value as short as it is exact: 0.55, 1, 1e-05."""
    return f"{value:.12g}"


def parse_path(text: str) -> KeyPath:
    """``world.obstacles[0].center[1]`` → ``('world', 'obstacles', 0, 'center', 1)``."""
    if not _PATH.match(text):
        raise ValueError(f"expected a dotted YAML path like lidar.sigma or "
                         f"world.obstacles[0].center[1], found {text!r}")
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
        raise ValueError(f"values: {int(count):,} values on one axis; at most "
                         f"{MAX_AXIS_VALUES:,} (each cell is validated, ~5 ms each)") from None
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


def _where(path: KeyPath) -> str:
    return "".join(f"[{p}]" if isinstance(p, int) else f".{p}" for p in path).lstrip(".")


def _check_target(target: Target, resolved: dict[str, Any]) -> str | None:
    """Why ``target`` is not a number of the resolved experiment (None if it is)."""
    if target.path[0] in RESERVED:
        return f"{target.text}: set it with {RESERVED[target.path[0]]}, not --vary"
    node: Any = resolved
    for k, part in enumerate(target.path):
        here = _where(target.path[:k]) or "the experiment"
        if isinstance(part, int):
            if not isinstance(node, list):
                return f"{_where(target.path[:k + 1])}: {here} is not a list"
            if part >= len(node):
                return f"{_where(target.path[:k + 1])}: {here} has {len(node)} entries"
        elif not isinstance(node, dict) or part not in node:
            keys = ", ".join(node) if isinstance(node, dict) else "none"
            return f"{_where(target.path[:k + 1])}: not a setting ({here} has: {keys})"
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
        raise FpfmError(f"--vary: at most {MAX_AXES} axes (a heat map has two), found "
                        f"{len(axes)}; tie paths that move together with &")
    labels = [axis.label for axis in axes]
    if len(set(labels)) < len(labels):
        raise FpfmError(f"--vary: two axes are both named {labels[0]!r}")
    seen: set[KeyPath] = set()
    for axis in axes:
        for target in axis.targets:
            why = _check_target(target, resolved)
            if target.path[:2] == ("controller", "fis"):
                why = (f"{target.text}: FIS settings cannot be swept (an override replaces a "
                       "whole variable); copy the experiment and edit controller.fis instead")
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
                raise FpfmError(f"{_where(path[:k + 1])}: the YAML gives {node!r} here; write it "
                                f"as a mapping to vary {_where(path)}")
        node[path[-1]] = value
    except (KeyError, IndexError, TypeError):
        raise FpfmError(f"{_where(path)}: the YAML has no such place to set") from None


@dataclass(frozen=True)
class Cell:
    """One grid point: its axis values and its validated experiment."""

    values: tuple[float, ...]
    experiment: Experiment


def cell_text(axes: list[Axis], values: Iterable[float]) -> str:
    """``gap = 0.3, lidar.sigma = 0``."""
    return ", ".join(f"{a.label} = {fmt(v)}" for a, v in zip(axes, values, strict=True))


def _lookup(resolved: dict[str, Any], path: KeyPath) -> Any:
    node: Any = resolved
    for part in path:
        node = node[part]
    return node


def build_cells(raw: dict[str, Any], axes: list[Axis], source: str) -> list[Cell]:
    """Every grid point's experiment (first axis slowest), each validated like a user's file
    (a value goes in as a whole number where the base experiment has an integer)."""
    resolved = resolved_dict(parse_experiment(copy.deepcopy(raw), source))
    whole = {t.path for a in axes for t in a.targets
             if type(_lookup(resolved, t.path)) is int}  # fmt: skip
    cells = []
    for values in itertools.product(*(axis.values for axis in axes)):
        data = copy.deepcopy(raw)
        try:
            for axis, value in zip(axes, values, strict=True):
                for target in axis.targets:
                    v = -value if target.negate else value
                    set_value(data, target.path, int(v) if target.path in whole and
                              float(v).is_integer() else v)  # fmt: skip
            experiment = parse_experiment(data, source)
        except FpfmError as exc:
            problems = "; ".join(line.removeprefix(f"{source}: ") for line in exc.lines)
            arguments = " ".join(f"--vary {a.argument!r}" for a in axes)
            raise FpfmError(f"{arguments}: cell {cell_text(axes, values)}: {problems}") from None
        cells.append(Cell(values, experiment))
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
        self._jobs = [(g, RunJob(cell.experiment, c, k, None))
                      for g, (cell, c) in enumerate(self.groups) if g not in self.done
                      for k in range(1, cell.experiment.runs + 1)]  # fmt: skip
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
            atomic_write_json(self.folder / f"{self.keys[g]}.json", {
                "controller": controller, "values": list(cell.values), "runs": self.done[g]})
            del self._partial[g]
            self.kept += 1

    def results(self) -> list[dict[str, Any]]:
        """Every run's summary entry: cells × controllers × runs 1..K."""
        return [run for g in range(len(self.groups)) for run in self.done[g]]


_COLUMNS = ("runs", "success_rate", "longest_stuck_mean", "longest_stuck_worst",
            "stuck_time_mean", "omega_reversals_per_s_mean", "collision_runs", "avg_E_t_mean",
            "holds")  # fmt: skip


def sweep_table(
    axes: list[Axis], cells: list[Cell], controllers: list[str], results: list[dict[str, Any]]
) -> pd.DataFrame:
    """One row per cell × controller: axis values, gains, then :data:`_COLUMNS`
    (aggregated as in :func:`fpfm_cli.analysis.compare.controller_row`)."""
    rows, k = [], 0
    for cell in cells:
        fixed = fixed_gains(cell.experiment).model_dump()
        for c in controllers:
            runs = results[k : k + cell.experiment.runs]
            k += cell.experiment.runs
            stats = compare.controller_row(runs)
            rows.append(dict(zip((a.label for a in axes), cell.values, strict=True))
                        | {"controller": c, "gains": compare.gains_text(c, fixed)}
                        | {name: stats[name] for name in _COLUMNS})  # fmt: skip
    return pd.DataFrame(rows)


# --- where the claim holds -------------------------------------------------------------------


def _spans(values: list[float], chosen: set[float]) -> str:
    """The chosen values as ranges of consecutive axis values: "0.5–0.6, 0.7"; "none"."""
    spans = []
    for inside, group in itertools.groupby(values, key=lambda v: v in chosen):
        run = list(group)
        if inside:
            spans.append(fmt(run[0]) if len(run) == 1 else f"{fmt(run[0])}–{fmt(run[-1])}")
    return ", ".join(spans) or "none"


def _row_text(row: pd.Series, axes: list[Axis]) -> str:
    return cell_text(axes, (row[a.label] for a in axes))


def holds_summary(table: pd.DataFrame, axes: list[Axis], controller: str) -> str:
    """Where the claim holds for one controller, in words."""
    rows = table[table["controller"] == controller]
    held = rows[rows["holds"].astype(bool)]
    name = compare.NAMES.get(controller, controller)
    n = len(rows)
    if n == 1:
        verb = "holds" if len(held) else "does not hold"
        return (f"**{name}**: {verb} in the only cell ({_row_text(rows.iloc[0], axes)}): one "
                "geometry, no range.")
    text = f"**{name}**: holds in {len(held)} of {n} cells"
    if held.empty:
        return text + "."
    if len(held) == 1:
        return text + f", only at {_row_text(held.iloc[0], axes)}: one geometry, not a range."
    if len(axes) == 1:
        (axis,) = axes
        return text + f": {axis.label} = {_spans(list(axis.values), set(held[axis.label]))}."
    parts = []
    for axis, other in zip(axes, axes[::-1], strict=True):
        by_value = rows.groupby(axis.label)["holds"]
        every = {v for v, h in by_value.all().items() if h}
        some = {v for v, h in by_value.any().items() if h}
        parts.append(f"`{axis.label}` = {_spans(list(axis.values), every)} for every "
                     f"`{other.label}`, {_spans(list(axis.values), some)} for some")
    return text + "; " + "; ".join(parts) + "."


def _pass_grid(table: pd.DataFrame, axes: list[Axis], controller: str) -> pd.DataFrame:
    """Success rate per cell, ✓ holds / ✗; rows the second axis (if any), columns the first."""
    rows = table[table["controller"] == controller]
    mark = [("✓ " if h else "✗ ") + f"{100 * s:.0f} %"
            for h, s in zip(rows["holds"], rows["success_rate"], strict=True)]
    first = axes[0].label
    if len(axes) == 1:
        grid = pd.DataFrame([mark], columns=[fmt(v) for v in rows[first]], index=["success"])
    else:
        second = axes[1].label
        grid = rows.assign(mark=mark).pivot(index=second, columns=first, values="mark")
        grid = grid.reindex(index=list(axes[1].values)[::-1], columns=list(axes[0].values))
        grid.index = [f"{second} = {fmt(v)}" for v in grid.index]
        grid.columns = [f"{first} = {fmt(v)}" for v in grid.columns]
    return grid


def _contrast(table: pd.DataFrame, axes: list[Axis]) -> list[str]:
    """Mean success of each controller, and the cells where FIS and fixed gains differ."""
    if not {"fis", "fixed"} <= set(table["controller"]):
        return []
    keys = [a.label for a in axes]
    holds = table.pivot_table(index=keys, columns="controller", values="holds", aggfunc="first")
    rate = table.pivot_table(index=keys, columns="controller", values="success_rate")
    means = ", ".join(f"{compare.NAMES[c]} {100 * rate[c].mean():.1f} %" for c in compare.NAMES)
    out = [f"Mean success rate over the grid: {means}; cells where the FIS's success rate is "
           f"higher: {int((rate['fis'] > rate['fixed']).sum())}, lower: "
           f"{int((rate['fis'] < rate['fixed']).sum())}."]
    for better, worse in (("fis", "fixed"), ("fixed", "fis")):
        only = holds[holds[better].astype(bool) & ~holds[worse].astype(bool)]
        cells = ["(" + ", ".join(map(fmt, k if isinstance(k, tuple) else (k,))) + ")"
                 for k in only.index]
        out.append(f"Cells where the claim holds for {compare.NAMES[better]} but not for "
                   f"{compare.NAMES[worse]}: {len(cells)}"
                   + (f" — ({', '.join(keys)}) = {', '.join(cells)}" if cells else "") + ".")
    return out


def _display(table: pd.DataFrame, axes: list[Axis]) -> pd.DataFrame:
    """The table for markdown: axis values exact, success rate in %."""
    shown = table.assign(success_rate=[f"{100 * v:.0f}" for v in table["success_rate"]])
    shown = shown.rename(columns={"success_rate": "success [%]"})
    return shown.assign(**{a.label: shown[a.label].map(fmt) for a in axes})


def sweep_markdown(exp: Experiment, source: str, axes: list[Axis], table: pd.DataFrame) -> str:
    """``sweep.md``: the grid, where the claim holds per controller, the table, the figures."""
    controllers = list(dict.fromkeys(table["controller"]))
    n_cells = len(table) // len(controllers)
    claim = compare.claim_of(exp.name)
    lines = [f"# {exp.name}: robustness sweep", "", f"Source `{source}`. Grid: "
             + " × ".join(str(len(a.values)) for a in axes) + f" = {n_cells} cells × {exp.runs} "
             f"runs (base seed {exp.seed}, runs 1–{exp.runs}, the same noise streams in every "
             f"cell) × {len(controllers)} controllers = {n_cells * exp.runs * len(controllers)} "
             "runs.", "", "Axes:", "", *(f"- {a.describe()}" for a in axes), "",
             f"Claim tested: the robots {claim.text}. A cell **holds** for a controller when all "
             "its robot-runs arrive in time without collision and no run stalls (a stuck "
             f"episode over {compare.STALL:g} s). Oscillation (ω reversals) is in the table but "
             f"has no pass mark. {compare.JITTER_NOTE}", "", "## Where the claim holds", ""]
    lines += [f"- {holds_summary(table, axes, c)}" for c in controllers]
    lines += ["", *_contrast(table, axes), ""]
    for c in controllers:
        lines += [f"Success rate per cell, {compare.NAMES.get(c, c)} (✓ holds):", "",
                  markdown_table(_pass_grid(table, axes, c))]
    lines += ["## Table", "", "Per cell × controller; a run's value is its worst robot, _mean over "
              "runs, _worst the worst run.", "",
              markdown_table(_display(table, axes), 3, index=False),
              "## Figures", "", "![success rate](sweep_success.png)", "",
              "![stuck time](sweep_stuck.png)", ""]
    return "\n".join(lines)


# --- heat maps -------------------------------------------------------------------------------


def _heat_panel(ax: Axes, grid: np.ndarray, axes: list[Axis], vmax: float,
                cmap: str, digits: int) -> Any:  # fmt: skip
    """One annotated heat map: columns the first axis, rows the second."""
    image = ax.imshow(grid, origin="lower", cmap=cmap, vmin=0.0, vmax=vmax, aspect="auto")
    for (i, j), value in np.ndenumerate(grid):
        r, g, b, _ = image.cmap(image.norm(value))
        ax.text(j, i, f"{value:.{digits}f}", ha="center", va="center", fontsize="small",
                color="black" if 0.299 * r + 0.587 * g + 0.114 * b > 0.5 else "white")
    ax.set_xticks(range(len(axes[0].values)), [fmt(v) for v in axes[0].values])
    ax.set_yticks(range(len(axes[1].values)), [fmt(v) for v in axes[1].values])
    ax.set(xlabel=axes[0].label, ylabel=axes[1].label)
    return image


def plot_sweep(table: pd.DataFrame, axes: list[Axis], column: str, label: str, vmax: float,
               cmap: str, digits: int, scale: float = 1.0) -> Figure:  # fmt: skip
    """Heat map of ``column`` × ``scale`` per cell, a panel per controller (1-D: a line plot)."""
    controllers = list(dict.fromkeys(table["controller"]))
    if len(axes) == 1:
        fig = Figure(figsize=(7.0, 4.0), layout="constrained")
        ax = fig.subplots()
        for c in controllers:
            rows = table[table["controller"] == c]
            ax.plot(rows[axes[0].label], scale * rows[column], "o-",
                    label=compare.NAMES.get(c, c))
        ax.set(xlabel=axes[0].label, ylabel=label, ylim=(0, 1.05 * vmax))
        ax.grid(alpha=0.3)
        ax.legend(frameon=False)
        return fig
    fig = Figure(figsize=(1.5 + 5.0 * len(controllers), 4.5), layout="constrained")
    panels = fig.subplots(1, len(controllers), squeeze=False)[0]
    image = None
    for ax, c in zip(panels, controllers, strict=True):
        rows = table[table["controller"] == c]
        grid = (scale * rows.pivot(index=axes[1].label, columns=axes[0].label, values=column))
        grid = grid.reindex(index=list(axes[1].values), columns=list(axes[0].values))
        image = _heat_panel(ax, grid.to_numpy(dtype=float), axes, vmax, cmap, digits)
        ax.set_title(compare.NAMES.get(c, c))
    fig.colorbar(image, ax=list(panels), label=label)
    return fig


def write_sweep(out_dir: Path, exp: Experiment, source: str, axes: list[Axis],
                table: pd.DataFrame) -> list[Path]:  # fmt: skip
    """Write sweep.csv, sweep.md, sweep_success.png and sweep_stuck.png into ``out_dir``."""
    out = Path(out_dir)
    stuck_max = max(1.0, float(table["stuck_time_mean"].max()))
    return [
        atomic_write(out / "sweep.csv", lambda fh: table.to_csv(fh, index=False)),
        atomic_savefig(plot_sweep(table, axes, "success_rate", "success rate [%]", 100.0,
                                  "RdYlGn", 0, scale=100.0), out / "sweep_success.png", dpi=130),
        atomic_savefig(plot_sweep(table, axes, "stuck_time_mean",
                                  "stuck time, mean over runs [s]", stuck_max, "magma_r", 1),
                       out / "sweep_stuck.png", dpi=130),
        atomic_write_text(out / "sweep.md", sweep_markdown(exp, source, axes, table)),
    ]  # fmt: skip
