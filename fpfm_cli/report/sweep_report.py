"""A sweep's results: the --vary axes as data, the per-run rows, the per-cell summary with
95 % intervals, sweep.md and the heat maps.

Definitions (``sweep_runs.csv``, ``sweep.csv``, ``sweep.md``):

- A run's value of a statistic is :func:`.statistics.run_statistics`' (its robots reduced by
  the statistic's record: the mean of averages and fractions, the max of maxima, the min of
  minima, …; robots for which it is undefined skipped). (compare.md takes a run's worst robot
  instead.)
- ``sweep_runs.csv``: one row per cell × controller × run: the axis values, controller, run,
  seed, the cell's settings hash (``cells/<settings>.yaml`` is its YAML), then every
  statistic.
- ``sweep.csv``: one row per cell × controller × statistic: the mean over runs with its 95 %
  interval (:mod:`fpfm_cli.analysis.stats`: BCa bootstrap; Wilson for the 0/1 statistics),
  and whether the cell *holds* (every robot-run arrived, no run stalled).
- Figures: with one axis a line per controller; with two a heat map per controller; each
  further axis multiplies the panels (one per value combination, titled by it), up to
  :data:`MAX_PANELS`; beyond that the figure is left out and sweep.md's tables carry the
  values. When an axis varies ``controller.kind`` the controller is that axis, not a panel.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from fpfm_cli.analysis import compare, stats
from fpfm_cli.config import Experiment
from fpfm_cli.experiment.grid import KIND, Axis, Cell, Value, cell_text, kind_axis
from fpfm_cli.experiment.schema_doc import lookup
from fpfm_cli.report.markdown import frame_label, markdown_table
from fpfm_cli.results.statistics import by_name, run_statistics, swept
from fpfm_cli.runtime.files import atomic_savefig, atomic_write, atomic_write_text
from fpfm_cli.runtime.text import counted, number


@dataclass(frozen=True)
class Worlds:
    """A sweep over a family's worlds: the family, how many worlds, the claim it tests."""

    family: str
    count: int
    claim: str


MAX_PANELS = 24  # heat maps in one figure; more is unreadable (sweep.md's tables instead)
ANY = "every value\n(identical)"  # the one tick of an axis a controller ignores
ANNOTATE_UP_TO = 12  # values written into heat-map cells up to this many rows and columns


Group = tuple[Cell, str, list[dict[str, Any]]]  # a cell, a controller, its runs' entries


def run_rows(axes: list[Axis], groups: list[Group]) -> pd.DataFrame:
    """``sweep_runs.csv``: one row per cell × controller × run (and its ``world`` in a suite's
    sweep, its run number the (world, seed) pair's)."""
    rows = [
        dict(zip((a.label for a in axes), cell.values, strict=True))
        | {"controller": c, "run": run["run"], "seed": run["seed"], "settings": cell.settings}
        | ({"world": run["world"]} if "world" in run else {})
        | run_statistics(run)
        for cell, c, runs in groups
        for run in runs
    ]
    return pd.DataFrame(rows)


def cell_summary(axes: list[Axis], groups: list[Group], rows: pd.DataFrame) -> pd.DataFrame:
    """``sweep.csv``: per cell × controller × statistic the mean over runs, its 95 % interval,
    and whether the cell holds."""
    out, start = [], 0
    for cell, c, runs in groups:
        part = rows.iloc[start : start + len(runs)]
        start += len(runs)
        head = dict(zip((a.label for a in axes), cell.values, strict=True)) | {
            "controller": c,
            "gains": compare.about(runs),
            "runs": len(runs),
            "holds": bool((part["success"] == 1).all() and (part["stall"] == 0).all()),
        }
        for statistic in swept():
            values = part[statistic.name].to_numpy(dtype=float)
            ci = stats.run_interval(values, zero_one=statistic.zero_one)
            out.append(
                head
                | {
                    "measure": statistic.name,
                    "n": ci.n,
                    "mean": ci.mean,
                    "ci_low": ci.low,
                    "ci_high": ci.high,
                    "label": runs[0].get("label") or c,
                }
            )
    return pd.DataFrame(out)


def of_measure(summary: pd.DataFrame, name: str) -> pd.DataFrame:
    """The summary's rows of one statistic: one row per cell × controller."""
    return summary[summary["measure"] == name].reset_index(drop=True)


# --- panels: controllers and axes beyond the second ---------------------------------------


def panels(table: pd.DataFrame, axes: list[Axis]) -> list[tuple[str, pd.DataFrame]]:
    """(title, rows) per panel: one per controller (unless an axis varies it) × value
    combination of the axes beyond the second, in table order."""
    keys = ([] if kind_axis(axes) else ["controller"]) + [a.label for a in axes[2:]]
    if not keys:
        return [("", table)]
    out = []
    for key, rows in table.groupby(keys, sort=False):
        parts = key if isinstance(key, tuple) else (key,)
        names = [frame_label(table, str(parts[0]))] if keys[0] == "controller" else []
        extra = parts[len(names) :]
        names += [f"{a.label} = {number(v)}" for a, v in zip(axes[2:], extra, strict=True)]
        out.append((", ".join(names), rows))
    return out


def _grid(rows: pd.DataFrame, axes: list[Axis], column: str) -> pd.DataFrame:
    """``column`` per cell: rows the second axis, columns the first."""
    grid = rows.pivot(index=axes[1].label, columns=axes[0].label, values=column)
    return grid.reindex(index=list(axes[1].values), columns=list(axes[0].values))


def _text_grid(rows: pd.DataFrame, axes: list[Axis], column: str) -> pd.DataFrame:
    """A grid of ``column`` for markdown (two axes or more): highest second-axis value on top."""
    grid = _grid(rows, axes, column).iloc[::-1]
    grid.index = [f"{axes[1].label} = {number(v)}" for v in grid.index]
    grid.columns = [f"{axes[0].label} = {number(v)}" for v in grid.columns]
    return grid


def _tables(table: pd.DataFrame, axes: list[Axis], column: str, caption: str) -> list[str]:
    """``column`` per cell as markdown: a grid per panel headed by its title; with one axis one
    table, a row per panel (named by its title, else by ``caption``)."""
    groups = panels(table, axes)
    if len(axes) == 1:
        grid = pd.DataFrame(
            [list(rows[column]) for _, rows in groups],
            index=[title or caption for title, _ in groups],
            columns=[f"{axes[0].label} = {number(v)}" for v in axes[0].values],
        )
        return [markdown_table(grid)]
    lines = []
    for title, rows in groups:
        lines += [f"{title}:", ""] if title else []
        lines.append(markdown_table(_text_grid(rows, axes, column)))
    return lines


# --- where the claim holds -------------------------------------------------------------------


def _spans(values: list[Value], chosen: set[Value]) -> str:
    """The chosen values as ranges of consecutive axis values: "0.5–0.6, 0.7"; names one by
    one: "line, wedge"; "none"."""
    if not all(isinstance(v, float) for v in values):
        return ", ".join(number(v) for v in values if v in chosen) or "none"
    spans = []
    for inside, group in itertools.groupby(values, key=lambda v: v in chosen):
        run = list(group)
        if inside:
            spans.append(number(run[0]) if len(run) == 1 else f"{number(run[0])}–{number(run[-1])}")
    return ", ".join(spans) or "none"


def _row_text(row: pd.Series, axes: list[Axis]) -> str:
    return cell_text(axes, (row[a.label] for a in axes))


def holds_summary(table: pd.DataFrame, axes: list[Axis], controller: str) -> str:
    """Where the claim holds for one controller, in words (``table``: one row per cell ×
    controller with ``holds``). With an axis over ``controller.kind`` the controller is that
    axis's value: the words are about the other axes."""
    if kind_axis(axes):
        axes = [a for a in axes if all(t.path != KIND for t in a.targets)]
    rows = table[table["controller"] == controller]
    held = rows[rows["holds"].astype(bool)]
    name = frame_label(table, controller)
    n = len(rows)
    if n == 1:
        verb = "holds" if len(held) else "does not hold"
        where = f" ({_row_text(rows.iloc[0], axes)})" if axes else ""
        return f"**{name}**: {verb} in the only cell{where}: one geometry, no range."
    text = f"**{name}**: holds in {len(held)} of {n} cells"
    if held.empty:
        return text + "."
    if len(held) == 1:
        return text + f", only at {_row_text(held.iloc[0], axes)}: one geometry, not a range."
    if len(axes) == 1:
        (axis,) = axes
        return text + f": {axis.label} = {_spans(list(axis.values), set(held[axis.label]))}."
    parts = []
    for axis in axes:
        by_value = rows.groupby(axis.label, sort=False)["holds"]
        every = {v for v, h in by_value.all().items() if h}
        some = {v for v, h in by_value.any().items() if h}
        others = ", ".join(f"`{o.label}`" for o in axes if o is not axis)
        parts.append(
            f"`{axis.label}` = {_spans(list(axis.values), every)} for every "
            f"{others}, {_spans(list(axis.values), some)} for some"
        )
    return text + "; " + "; ".join(parts) + "."


def _contrast(table: pd.DataFrame, axes: list[Axis]) -> list[str]:
    """Mean success of the first two controllers, and the cells where they differ."""
    present = list(dict.fromkeys(table["controller"]))
    if kind_axis(axes) or len(present) < 2:
        return []
    first, second = present[:2]
    keys = [axis.label for axis in axes]
    holds = table.pivot_table(index=keys, columns="controller", values="holds", aggfunc="first")
    rate = table.pivot_table(index=keys, columns="controller", values="mean")
    means = ", ".join(
        f"{frame_label(table, c)} {100 * rate[c].mean():.1f} %" for c in (first, second)
    )
    out = [
        f"Mean success rate over the grid: {means}; cells where {frame_label(table, first)}'s "
        f"success rate is higher: {int((rate[first] > rate[second]).sum())}, lower: "
        f"{int((rate[first] < rate[second]).sum())}."
    ]
    for better, worse in ((first, second), (second, first)):
        only = holds[holds[better].astype(bool) & ~holds[worse].astype(bool)]
        cells = [
            "(" + ", ".join(map(number, k if isinstance(k, tuple) else (k,))) + ")"
            for k in only.index
        ]
        out.append(
            f"Cells where the claim holds for {frame_label(table, better)} but not for "
            f"{frame_label(table, worse)}: {len(cells)}"
            + (f" — ({', '.join(keys)}) = {', '.join(cells)}" if cells else "")
            + "."
        )
    return out


# --- sweep.md --------------------------------------------------------------------------------


def _ci_text(rows: pd.DataFrame, decimals: int) -> list[str]:
    """Each row's "mean [low, high]"."""
    return [
        stats.Interval(int(n), m, lo, hi).text(decimals)
        for n, m, lo, hi in zip(
            rows["n"], rows["mean"], rows["ci_low"], rows["ci_high"], strict=True
        )
    ]


def _metric_section(summary: pd.DataFrame, axes: list[Axis], name: str, drawn: bool) -> list[str]:
    stat = by_name()[name]
    table = of_measure(summary, name)
    lines = [f"## {stat.heading} (`{name}`)", "", "Mean over runs [95 % interval] per cell.", ""]
    lines += _tables(table.assign(text=_ci_text(table, stat.decimals)), axes, "text", name)
    if drawn:
        lines += [f"![{stat.label}](sweep_{name}.png)", ""]
    else:
        lines += [f"(No figure: more than {MAX_PANELS} panels.)", ""]
    return lines


def sweep_markdown(
    exp: Experiment,
    source: str,
    axes: list[Axis],
    cells: list[Cell],
    summary: pd.DataFrame,
    metrics: list[str],
    drawn: set[str],
    worlds: Worlds | None = None,
) -> str:
    """``sweep.md``: the grid, where the claim holds per controller, the chosen metrics per
    cell with their intervals, the figures; with ``worlds``, each cell over the worlds."""
    success = of_measure(summary, "success")
    controllers = list(dict.fromkeys(success["controller"]))
    runs = int(success["runs"].sum())
    claim = compare.claim_of(exp.name if worlds is None else worlds.claim)
    per_cell = (
        "each cell's own `controller.kind`"
        if kind_axis(axes)
        else f"{counted(len(controllers), 'controller')} ({', '.join(controllers)})"
    )
    numbered = "run 1" if exp.runs == 1 else f"runs 1–{exp.runs}"
    seeds = (
        f"{counted(exp.runs, 'run')} (base seed {exp.seed}, {numbered}, the same noise streams "
        "in every cell)"
    )
    if worlds is not None:
        seeds = (
            f"{counted(worlds.count, 'world')} of the family "
            f"`{worlds.family}` × {counted(exp.runs, 'seed')} each (base seed "
            f"{exp.seed}, {numbered}; every cell in every world, on the same noise streams; "
            "its statistics over the (world, seed) runs, docs/worlds.md)"
        )
    title = exp.name if worlds is None else f"{worlds.family} worlds"
    lines = [
        f"# {title}: sweep",
        "",
        f"Source `{source}`. Grid: "
        + " × ".join(str(len(a.values)) for a in axes)
        + f" = {counted(len(cells), 'cell')} × {seeds} × {per_cell} = "
        f"{counted(runs, 'run')}.",
        "",
        "Axes:",
        "",
        *(f"- {a.describe()}" for a in axes),
        "",
    ]
    if cells[0].notes:
        lines += [
            "Written out in each cell before its values were set (the first cell's shown; "
            "each cell's YAML, `cells/<settings>.yaml`, has its own):",
            "",
            *(f"- {note}" for note in cells[0].notes),
            "",
        ]
    lines += [
        f"Claim tested: the robots {claim.text}. A cell **holds** for a controller when all "
        "its robot-runs arrive in time without collision and no run stalls (a stuck "
        f"episode over {compare.STALL:g} s). {compare.JITTER_NOTE}",
        "",
        "## Where the claim holds",
        "",
    ]
    lines += [f"- {holds_summary(success, axes, c)}" for c in controllers]
    lines += ["", *_contrast(success, axes), ""]
    marks = [
        ("✓ " if h else "✗ ") + f"{100 * s:.0f} %"
        for h, s in zip(success["holds"], success["mean"], strict=True)
    ]
    lines += ["Success rate per cell (✓ holds):", ""]
    lines += _tables(success.assign(mark=marks), axes, "mark", "success")
    for name in metrics:
        lines += _metric_section(summary, axes, name, name in drawn)
    lines += [
        "## Files",
        "",
        "- `sweep_runs.csv`: one row per cell × controller × run, every statistic (a run's "
        "value: the mean over its robots for averages, the max of maxima, the min of minima; "
        "docs/sweeps.md).",
        "- `sweep.csv`: one row per cell × controller × statistic: mean, 95 % interval, holds.",
        "- `cells/<settings>.yaml`: each cell's resolved experiment (`fpfm run` takes it); "
        "`cells/<key>.json` its runs.",
        "",
    ]
    return "\n".join(lines)


# --- figures ---------------------------------------------------------------------------------


def axis_heading(axis: Axis) -> str:
    """An axis's label with the unit of the key it sets (``gap [m]``); ``[–]`` for a number
    without one (a gain), none for names (``formation.shape``)."""
    if not all(isinstance(v, float) for v in axis.values):
        return axis.label
    path = axis.targets[0].text
    keys = lookup(path)
    unit = keys[0].units if keys else ""
    if not unit and ".fis.inputs." in f".{path}":  # a FIS input's breakpoints: a distance
        unit = "m"
    return f"{axis.label} [{unit or '–'}]"


def ignored_axes(summary: pd.DataFrame, axes: list[Axis]) -> dict[str, set[str]]:
    """Per controller, the axes along which every statistic of its cells is the same: it
    does not read what they set (a FIS-only axis for the fixed gains), so its cells there
    are one cell drawn once, not repeated."""
    out: dict[str, set[str]] = {}
    for controller, rows in summary.groupby("controller", sort=False):
        out[str(controller)] = set()
        for axis in axes:
            if len(axis.values) < 2 or any(t.path == KIND for t in axis.targets):
                continue
            others = [a.label for a in axes if a is not axis] + ["measure"]
            spread = rows.groupby(others, sort=False, dropna=False)["mean"].nunique(dropna=False)
            if (spread <= 1).all():
                out[str(controller)].add(axis.label)
    return out


def _heat_panel(
    ax: Axes,
    grid: pd.DataFrame,
    axes: list[Axis],
    limits: tuple[float, float],
    cmap: str,
    digits: int,
) -> Any:
    """One heat map: columns the first axis, rows the second, ``grid``'s index and columns
    their values (:data:`ANY` for an axis the controller ignores); values written in small grids."""
    values = grid.to_numpy(dtype=float)
    image = ax.imshow(
        values, origin="lower", cmap=cmap, vmin=limits[0], vmax=limits[1], aspect="auto"
    )
    if max(values.shape) <= ANNOTATE_UP_TO:
        for (i, j), value in np.ndenumerate(values):
            if math.isnan(value):
                continue
            r, g, b, _ = image.cmap(image.norm(value))
            ax.text(
                j,
                i,
                f"{value:.{digits}f}",
                ha="center",
                va="center",
                fontsize="small",
                color="black" if 0.299 * r + 0.587 * g + 0.114 * b > 0.5 else "white",
            )
    ax.set_xticks(range(len(grid.columns)), [number(v) for v in grid.columns])
    ax.set_yticks(range(len(grid.index)), [number(v) for v in grid.index])
    ax.set(xlabel=axis_heading(axes[0]), ylabel=axis_heading(axes[1]))
    return image


def _limits(values: pd.Series) -> tuple[float, float]:
    finite = values[np.isfinite(values.astype(float))]
    if finite.empty:
        return 0.0, 1.0
    low, high = float(finite.min()), float(finite.max())
    return (low, high) if high > low else (low - 0.5, high + 0.5)


def _collapsed(grid: pd.DataFrame, axes: list[Axis], ignored: set[str]) -> pd.DataFrame:
    """``grid`` with an ignored first or second axis as one column or row, :data:`ANY`."""
    if axes[0].label in ignored:
        grid = grid.iloc[:, :1].set_axis([ANY], axis=1)
    if axes[1].label in ignored:
        grid = grid.iloc[:1].set_axis([ANY], axis=0)
    return grid


def plot_metric(
    summary: pd.DataFrame, axes: list[Axis], name: str, experiment: str = ""
) -> Figure | None:
    """The mean of statistic ``name`` per cell: a heat map per panel (one axis: a line per
    controller with its 95 % interval), titled by ``experiment``, the statistic and the runs
    per cell; None beyond :data:`MAX_PANELS` panels."""
    stat = by_name()[name]
    table = of_measure(summary, name)
    groups = panels(table, axes)
    if len(groups) > MAX_PANELS:
        return None
    runs = sorted(set(table["runs"])) if "runs" in table else []
    per_cell = "" if not runs else f"{'/'.join(map(str, runs))} runs per cell"
    if len(runs) == 1:
        per_cell = f"{counted(runs[0], 'run')} per cell"
    what = stat.label
    if name == "success":  # what a robot needs for it
        what += " (" + stat.description.replace("`", "").replace(", through", ",") + ")"
    title = ", ".join(t for t in (f"{experiment}: {what}" if experiment else what, per_cell) if t)
    if len(axes) == 1:
        fig = Figure(figsize=(7.0, 4.0), layout="constrained")
        ax = fig.subplots()
        x = np.arange(len(axes[0].values))
        for label, rows in groups:
            rows = rows.set_index(axes[0].label).reindex(list(axes[0].values))
            mean = rows["mean"].to_numpy(dtype=float)
            err = np.abs(rows[["ci_low", "ci_high"]].to_numpy(dtype=float).T - mean)
            ax.errorbar(x, mean, yerr=np.nan_to_num(err), fmt="o-", capsize=3, label=label)
        ax.set_xticks(x, [number(v) for v in axes[0].values])
        ax.set(xlabel=axis_heading(axes[0]), ylabel=stat.heading)
        ax.set_title(title, fontsize="medium", wrap=True)
        ax.grid(alpha=0.3)
        if any(label for label, _ in groups):
            ax.legend(frameon=False)
        return fig
    columns = min(len(groups), 4)
    if not kind_axis(axes) and len(axes) > 2:
        columns = min(table["controller"].nunique(), 4)
    rows_n = math.ceil(len(groups) / columns)
    fig = Figure(figsize=(1.5 + 5.0 * columns, 1.0 + 4.0 * rows_n), layout="constrained")
    grid_axes = fig.subplots(rows_n, columns, squeeze=False).ravel()
    limits = _limits(table["mean"])
    cmap = "RdYlGn" if stat.higher_is_better else "RdYlGn_r"
    ignored = ignored_axes(summary, axes)
    image = None
    for ax, (label, rows) in zip(grid_axes, groups, strict=False):
        same = set() if kind_axis(axes) else ignored.get(str(rows["controller"].iloc[0]), set())
        grid = _collapsed(_grid(rows, axes, "mean"), axes, same)
        image = _heat_panel(ax, grid, axes, limits, cmap, stat.decimals)
        ax.set_title(label)
    for ax in grid_axes[len(groups) :]:
        ax.set_visible(False)
    assert image is not None  # at least one panel
    fig.colorbar(image, ax=list(grid_axes[: len(groups)]), label=f"{stat.heading}, mean over runs")
    fig.suptitle(title, wrap=True)
    return fig


def write_sweep(
    out_dir: Path,
    exp: Experiment,
    source: str,
    axes: list[Axis],
    cells: list[Cell],
    groups: list[Group],
    metrics: list[str],
    worlds: Worlds | None = None,
) -> tuple[list[Path], pd.DataFrame]:
    """Write sweep_runs.csv, sweep.csv, a figure per metric and sweep.md into ``out_dir``;
    returns the paths and the summary (sweep.csv's table). With ``worlds``, ``groups`` hold
    each cell's runs over the worlds."""
    out = Path(out_dir)
    rows = run_rows(axes, groups)
    summary = cell_summary(axes, groups, rows)
    written = [
        atomic_write(out / "sweep_runs.csv", lambda fh: rows.to_csv(fh, index=False)),
        atomic_write(out / "sweep.csv", lambda fh: summary.to_csv(fh, index=False)),
    ]
    drawn = set()
    for name in metrics:
        fig = plot_metric(summary, axes, name, exp.name)
        if fig is not None:
            written.append(atomic_savefig(fig, out / f"sweep_{name}.png", dpi=130))
            drawn.add(name)
    text = sweep_markdown(exp, source, axes, cells, summary, metrics, drawn, worlds)
    written.append(atomic_write_text(out / "sweep.md", text))
    return written, summary
