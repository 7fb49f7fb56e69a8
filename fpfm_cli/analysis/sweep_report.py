"""A sweep's results: the --vary axes as data, sweep.csv/.md and the heat maps."""

from __future__ import annotations

import itertools
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from fpfm_cli.analysis import compare
from fpfm_cli.analysis.markdown import markdown_table
from fpfm_cli.config import Experiment
from fpfm_cli.io import atomic_savefig, atomic_write, atomic_write_text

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


@dataclass(frozen=True)
class Cell:
    """One grid point: its axis values, its validated experiment and the baseline's gains."""

    values: tuple[float, ...]
    experiment: Experiment
    fixed_gains: dict[str, float]  # k_tar, k_obs, k_form of the fixed-gain controller


def cell_text(axes: list[Axis], values: Iterable[float]) -> str:
    """``gap = 0.3, lidar.sigma = 0``."""
    return ", ".join(f"{a.label} = {fmt(v)}" for a, v in zip(axes, values, strict=True))


_COLUMNS = (
    "runs",
    "success_rate",
    "longest_stuck_mean",
    "longest_stuck_worst",
    "stuck_time_mean",
    "omega_reversals_per_s_mean",
    "collision_runs",
    "avg_E_t_mean",
    "holds",
)


def sweep_table(
    axes: list[Axis], cells: list[Cell], controllers: list[str], results: list[dict[str, Any]]
) -> pd.DataFrame:
    """One row per cell × controller: axis values, gains, then :data:`_COLUMNS`
    (aggregated as in :func:`fpfm_cli.analysis.compare.controller_row`)."""
    rows, k = [], 0
    for cell in cells:
        for c in controllers:
            runs = results[k : k + cell.experiment.runs]
            k += cell.experiment.runs
            stats = compare.controller_row(runs)
            rows.append(
                dict(zip((a.label for a in axes), cell.values, strict=True))
                | {"controller": c, "gains": compare.about(runs)}
                | {name: stats[name] for name in _COLUMNS}
                | {"label": runs[0].get("label") or c}
            )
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
    name = _label(table, controller)
    n = len(rows)
    if n == 1:
        verb = "holds" if len(held) else "does not hold"
        return (
            f"**{name}**: {verb} in the only cell ({_row_text(rows.iloc[0], axes)}): one "
            "geometry, no range."
        )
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
        parts.append(
            f"`{axis.label}` = {_spans(list(axis.values), every)} for every "
            f"`{other.label}`, {_spans(list(axis.values), some)} for some"
        )
    return text + "; " + "; ".join(parts) + "."


def _pass_grid(table: pd.DataFrame, axes: list[Axis], controller: str) -> pd.DataFrame:
    """Success rate per cell, ✓ holds / ✗; rows the second axis (if any), columns the first."""
    rows = table[table["controller"] == controller]
    mark = [
        ("✓ " if h else "✗ ") + f"{100 * s:.0f} %"
        for h, s in zip(rows["holds"], rows["success_rate"], strict=True)
    ]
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


def _label(table: pd.DataFrame, controller: str) -> str:
    return str(table.loc[table["controller"] == controller, "label"].iloc[0])


def _contrast(table: pd.DataFrame, axes: list[Axis]) -> list[str]:
    """Mean success of the first two controllers, and the cells where they differ."""
    present = list(dict.fromkeys(table["controller"]))
    if len(present) < 2:
        return []
    first, second = present[:2]
    keys = [axis.label for axis in axes]
    holds = table.pivot_table(index=keys, columns="controller", values="holds", aggfunc="first")
    rate = table.pivot_table(index=keys, columns="controller", values="success_rate")
    means = ", ".join(f"{_label(table, c)} {100 * rate[c].mean():.1f} %" for c in (first, second))
    out = [
        f"Mean success rate over the grid: {means}; cells where {_label(table, first)}'s "
        f"success rate is higher: {int((rate[first] > rate[second]).sum())}, lower: "
        f"{int((rate[first] < rate[second]).sum())}."
    ]
    for better, worse in ((first, second), (second, first)):
        only = holds[holds[better].astype(bool) & ~holds[worse].astype(bool)]
        cells = [
            "(" + ", ".join(map(fmt, k if isinstance(k, tuple) else (k,))) + ")" for k in only.index
        ]
        out.append(
            f"Cells where the claim holds for {_label(table, better)} but not for "
            f"{_label(table, worse)}: {len(cells)}"
            + (f" — ({', '.join(keys)}) = {', '.join(cells)}" if cells else "")
            + "."
        )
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
    lines = [
        f"# {exp.name}: robustness sweep",
        "",
        f"Source `{source}`. Grid: "
        + " × ".join(str(len(a.values)) for a in axes)
        + f" = {n_cells} cells × {exp.runs} "
        f"runs (base seed {exp.seed}, runs 1–{exp.runs}, the same noise streams in every "
        f"cell) × {len(controllers)} controllers = {n_cells * exp.runs * len(controllers)} "
        "runs.",
        "",
        "Axes:",
        "",
        *(f"- {a.describe()}" for a in axes),
        "",
        f"Claim tested: the robots {claim.text}. A cell **holds** for a controller when all "
        "its robot-runs arrive in time without collision and no run stalls (a stuck "
        f"episode over {compare.STALL:g} s). Oscillation (ω reversals) is in the table but "
        f"has no pass mark. {compare.JITTER_NOTE}",
        "",
        "## Where the claim holds",
        "",
    ]
    lines += [f"- {holds_summary(table, axes, c)}" for c in controllers]
    lines += ["", *_contrast(table, axes), ""]
    for c in controllers:
        lines += [
            f"Success rate per cell, {_label(table, c)} (✓ holds):",
            "",
            markdown_table(_pass_grid(table, axes, c)),
        ]
    lines += [
        "## Table",
        "",
        "Per cell × controller; a run's value is its worst robot, _mean over "
        "runs, _worst the worst run.",
        "",
        markdown_table(_display(table, axes), 3, index=False),
        "## Figures",
        "",
        "![success rate](sweep_success.png)",
        "",
        "![stuck time](sweep_stuck.png)",
        "",
    ]
    return "\n".join(lines)


# --- heat maps -------------------------------------------------------------------------------


def _heat_panel(
    ax: Axes, grid: np.ndarray, axes: list[Axis], vmax: float, cmap: str, digits: int
) -> Any:
    """One annotated heat map: columns the first axis, rows the second."""
    image = ax.imshow(grid, origin="lower", cmap=cmap, vmin=0.0, vmax=vmax, aspect="auto")
    for (i, j), value in np.ndenumerate(grid):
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
    ax.set_xticks(range(len(axes[0].values)), [fmt(v) for v in axes[0].values])
    ax.set_yticks(range(len(axes[1].values)), [fmt(v) for v in axes[1].values])
    ax.set(xlabel=axes[0].label, ylabel=axes[1].label)
    return image


def plot_sweep(
    table: pd.DataFrame,
    axes: list[Axis],
    column: str,
    label: str,
    vmax: float,
    cmap: str,
    digits: int,
    scale: float = 1.0,
) -> Figure:
    """Heat map of ``column`` × ``scale`` per cell, a panel per controller (1-D: a line plot)."""
    controllers = list(dict.fromkeys(table["controller"]))
    if len(axes) == 1:
        fig = Figure(figsize=(7.0, 4.0), layout="constrained")
        ax = fig.subplots()
        for c in controllers:
            rows = table[table["controller"] == c]
            ax.plot(rows[axes[0].label], scale * rows[column], "o-", label=_label(table, c))
        ax.set(xlabel=axes[0].label, ylabel=label, ylim=(0, 1.05 * vmax))
        ax.grid(alpha=0.3)
        ax.legend(frameon=False)
        return fig
    fig = Figure(figsize=(1.5 + 5.0 * len(controllers), 4.5), layout="constrained")
    panels = fig.subplots(1, len(controllers), squeeze=False)[0]
    image = None
    for ax, c in zip(panels, controllers, strict=True):
        rows = table[table["controller"] == c]
        grid = scale * rows.pivot(index=axes[1].label, columns=axes[0].label, values=column)
        grid = grid.reindex(index=list(axes[1].values), columns=list(axes[0].values))
        image = _heat_panel(ax, grid.to_numpy(dtype=float), axes, vmax, cmap, digits)
        ax.set_title(_label(table, c))
    assert image is not None  # one panel per controller, at least one
    fig.colorbar(image, ax=list(panels), label=label)
    return fig


def write_sweep(
    out_dir: Path, exp: Experiment, source: str, axes: list[Axis], table: pd.DataFrame
) -> list[Path]:
    """Write sweep.csv, sweep.md, sweep_success.png and sweep_stuck.png into ``out_dir``."""
    out = Path(out_dir)
    stuck_max = max(1.0, float(table["stuck_time_mean"].max()))
    return [
        atomic_write(out / "sweep.csv", lambda fh: table.to_csv(fh, index=False)),
        atomic_savefig(
            plot_sweep(
                table, axes, "success_rate", "success rate [%]", 100.0, "RdYlGn", 0, scale=100.0
            ),
            out / "sweep_success.png",
            dpi=130,
        ),
        atomic_savefig(
            plot_sweep(
                table,
                axes,
                "stuck_time_mean",
                "stuck time, mean over runs [s]",
                stuck_max,
                "magma_r",
                1,
            ),
            out / "sweep_stuck.png",
            dpi=130,
        ),
        atomic_write_text(out / "sweep.md", sweep_markdown(exp, source, axes, table)),
    ]
