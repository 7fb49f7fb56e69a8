"""Figures like the paper's: trajectories (Figures 7, 10, 13, 14), E_t(t) (Figure 8), pairwise
distances (Figures 9, 11) and the FIS gains over time.

Figures are built on :class:`matplotlib.figure.Figure` directly (no pyplot, no global state), so
they render with the Agg canvas whatever the environment; callers save them with
:func:`fpfm_cli.runtime.files.atomic_savefig`. Robot i has the same colour in every figure.
"""

from __future__ import annotations

import math
from typing import Any

import matplotlib as mpl
import numpy as np
import pandas as pd
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch, Polygon

from fpfm_cli.config.fis import INPUT_NAMES, OUTPUT_NAMES, FisSpec
from fpfm_cli.results.metrics import error_series, formation_pairs, pairwise_distances

_ROBOT_COLOURS = mpl.colormaps["tab10"]
_PAIR_COLOURS = mpl.colormaps["Dark2"]
_OBSTACLE: dict[str, Any] = {"facecolor": "0.6", "edgecolor": "0.25", "linewidth": 1.0, "zorder": 1}
_CONTACT: dict[str, Any] = {"marker": "x", "color": "red", "s": 18, "lw": 1.0, "zorder": 6}
_CONTACT_KEY: dict[str, Any] = {"marker": "x", "color": "red", "markersize": 5}
_GAINS = {
    "k_tar": r"$k_{tar}$ (target) [–]",
    "k_obs": r"$k_{obs}$ (obstacle) [–]",
    "k_form": r"$k_{form}$ (formation) [–]",
}


def robot_colour(robot: int) -> tuple[float, float, float, float]:
    """The colour of robot ``robot`` (1-based) in every figure."""
    return _ROBOT_COLOURS((int(robot) - 1) % _ROBOT_COLOURS.N)


def _figure(rows: int = 1, height: float = 4.0) -> tuple[Figure, list[Axes]]:
    fig = Figure(figsize=(9.0, height), layout="constrained")
    axes = fig.subplots(rows, 1, sharex=True, squeeze=False)[:, 0]
    return fig, list(axes)


def _finish(ax: Axes, ylabel: str, title: str = "", xlabel: str = "t [s]") -> None:
    ax.set(xlabel=xlabel, ylabel=ylabel, title=title)
    ax.grid(alpha=0.3)
    handles, _ = ax.get_legend_handles_labels()
    ax.legend(
        loc="upper left",
        bbox_to_anchor=(1.01, 1.0),
        fontsize="small",
        frameon=False,
        ncols=1 + len(handles) // 16,
    )


def _robot_lines(ax: Axes, frame: pd.DataFrame, value: str) -> None:
    """One line of ``value`` over ``t`` per robot of a long table, in the robot's colour."""
    for robot, group in frame.groupby("robot"):
        ax.plot(group["t"], group[value], color=robot_colour(robot), lw=1.3, label=f"R{robot}")


def _draw_obstacles(ax: Axes, obstacles: dict[str, Any]) -> None:
    for cx, cy, r in obstacles.get("circles", []):
        ax.add_patch(Circle((cx, cy), r, **_OBSTACLE))
    for corners in obstacles.get("polygons", []):
        ax.add_patch(Polygon(np.asarray(corners, dtype=float), closed=True, **_OBSTACLE))
    for x1, y1, x2, y2 in obstacles.get("segments", []):
        ax.plot([x1, x2], [y1, y2], color=_OBSTACLE["edgecolor"], lw=2.5, zorder=1)


def _obstacles_top(obstacles: dict[str, Any]) -> float:
    """The highest y of any obstacle (-inf in an empty world)."""
    tops = [cy + r for _, cy, r in obstacles.get("circles", [])]
    tops += [max(y for _, y in corners) for corners in obstacles.get("polygons", [])]
    tops += [max(y1, y2) for _, y1, _, y2 in obstacles.get("segments", [])]
    return max(tops, default=-math.inf)


def _draw_bodies(ax: Axes, trace: pd.DataFrame, radius: float, label_y: float) -> None:
    """Robot bodies to scale with a heading tick at start, ~1/3, ~2/3 and end; each instant's
    time written at ``label_y`` (above everything drawn) with a thin leader to its bodies."""
    times = np.unique(trace["t"].to_numpy())
    for t in times[np.unique(np.linspace(0, len(times) - 1, 4).round().astype(int))]:
        step = trace[trace["t"] == t]
        for row in step.itertuples():
            colour = robot_colour(row.robot)
            ax.add_patch(
                Circle(
                    (row.x, row.y),
                    radius,
                    facecolor=colour,
                    edgecolor=colour,
                    alpha=0.35,
                    lw=1.0,
                    zorder=3,
                )
            )
            tick = 1.4 * radius * np.array([np.cos(row.theta), np.sin(row.theta)])
            ax.plot(
                [row.x, row.x + tick[0]], [row.y, row.y + tick[1]], color=colour, lw=1.5, zorder=4
            )
        ax.annotate(
            f"t = {t:.0f} s",
            xy=(step["x"].mean(), step["y"].max() + radius),
            xytext=(step["x"].mean(), label_y),
            ha="center",
            va="bottom",
            fontsize="small",
            zorder=5,
            arrowprops={"arrowstyle": "-", "color": "0.55", "lw": 0.6, "shrinkA": 0},
        )


def plot_trajectories(
    traces: dict[str, pd.DataFrame] | pd.DataFrame, geometry: dict[str, Any], title: str
) -> Figure:
    """The x–y plane (Figures 7, 10, 13, 14): obstacles to scale, reference path dashed, targets'
    paths thin, each robot's path and body at four instants. With several traces (label → trace)
    the first is drawn in full and the others as thin paths."""
    fig, (ax,) = _figure(height=6.0)
    draw_trajectories(ax, traces, geometry, title)
    return fig


def draw_trajectories(
    ax: Axes,
    traces: dict[str, pd.DataFrame] | pd.DataFrame,
    geometry: dict[str, Any],
    title: str,
    legend: bool = True,
) -> None:
    """Draw :func:`plot_trajectories`' content into ``ax`` (the legend only if ``legend``)."""
    runs = {"": traces} if isinstance(traces, pd.DataFrame) else dict(traces)
    (_, primary), *others = runs.items()
    _draw_obstacles(ax, geometry["obstacles"])
    reference = np.asarray(geometry["reference_polyline"], dtype=float)
    ax.plot(reference[:, 0], reference[:, 1], "k--", lw=0.9, label="reference path", zorder=3.5)
    for _, trace in others:
        for robot, path in trace.groupby("robot"):
            ax.plot(path["x"], path["y"], color=robot_colour(robot), lw=0.6, alpha=0.35, zorder=2)
    for robot, path in primary.groupby("robot"):
        colour = robot_colour(robot)
        ax.plot(path["target_x"], path["target_y"], color=colour, lw=0.7, ls=":", zorder=2)
        ax.plot(path["x"], path["y"], color=colour, lw=1.8, label=f"R{robot}", zorder=3)
    radius = float(geometry["robot_radius"])
    highest = max(
        float(primary["y"].max()),
        float(primary["target_y"].max()),
        float(reference[:, 1].max()),
        _obstacles_top(geometry["obstacles"]),
    )
    _draw_bodies(ax, primary, radius, highest + 3 * radius)
    touching = primary[primary["collided"] > 0]
    ax.scatter(touching["x"], touching["y"], **_CONTACT)
    extra = [
        Line2D([], [], color="0.3", lw=0.7, ls=":", label="targets"),
        Patch(label="obstacles", **{k: v for k, v in _OBSTACLE.items() if k != "zorder"}),
    ]
    if len(touching):
        extra.append(
            Line2D([], [], ls="", label=f"contact ({len(touching)} robot-steps)", **_CONTACT_KEY)
        )
    if others:
        extra.append(
            Line2D([], [], color="0.3", lw=0.6, alpha=0.35, label=f"other runs ({len(others)})")
        )
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    if legend:
        handles, _ = ax.get_legend_handles_labels()
        ax.legend(
            handles=handles + extra,
            loc="upper left",
            bbox_to_anchor=(1.01, 1.0),
            fontsize="small",
            frameon=False,
        )
    ax.set(xlabel="x [m]", ylabel="y [m]", title=title)
    ax.grid(alpha=0.3)


def plot_tracking_error(trace: pd.DataFrame, geometry: dict[str, Any], title: str = "") -> Figure:
    """Tracking error E_t(t) per robot, with the target range r_tar marked (Figure 8)."""
    fig, (ax,) = _figure()
    _robot_lines(ax, error_series(trace, geometry), "E_t")
    ax.axhline(geometry["r_tar"], color="0.4", ls=":", lw=1.0, label=r"$r_{tar}$")
    _finish(ax, r"$E_t$ [m]", title)
    return fig


def plot_pairwise_distance(
    trace: pd.DataFrame, geometry: dict[str, Any], title: str = ""
) -> Figure:
    """Distance d_ij(t) of every robot pair (Figs. 9, 11) with the formation pairs' desired
    distances d*_ij (dashed: one line per distinct value, in the pair's colour when one pair has
    it, grey when several share it), the contact distance of two bodies (solid red) and the
    instants of contact (red crosses)."""
    fig, (ax,) = _figure()
    desired: dict[float, list[str]] = {}
    for i, j, d in formation_pairs(geometry):
        desired.setdefault(round(float(d), 12), []).append(f"R{i}-R{j}")
    contact = 2 * float(geometry["robot_radius"])
    gap = float(geometry.get("contact_gap", 0.0))
    colours: dict[str, Any] = {}
    for k, (pair, group) in enumerate(pairwise_distances(trace).groupby("pair", sort=False)):
        colours[pair] = colour = _PAIR_COLOURS(k % _PAIR_COLOURS.N)
        ax.plot(group["t"], group["distance"], color=colour, lw=1.3, label=pair)
        touching = group[group["distance"] < contact + gap]
        ax.scatter(touching["t"], touching["distance"], **_CONTACT)
    for distance, pairs in desired.items():
        shade = colours.get(pairs[0], "grey") if len(pairs) == 1 else "grey"
        label = rf"$d^*$ = {distance:.2f} m ({', '.join(pairs)})"
        ax.axhline(distance, color=shade, ls="--", lw=1.0, label=label)
    ax.axhline(contact, color="red", lw=1.0, label=f"contact (2 × body radius = {contact:.2f} m)")
    _finish(ax, r"$d_{ij}$ [m]", title)
    return fig


def has_gains(trace: pd.DataFrame) -> bool:
    """Whether the trace's controller logs the gains k_tar, k_obs, k_form of Eq. (4): its
    columns with a value (a scored recording without a gains topic holds them empty)."""
    if not set(_GAINS) <= set(trace.columns):
        return False
    return bool(np.isfinite(trace[list(_GAINS)].to_numpy(dtype=float)).any())


def plot_gains(trace: pd.DataFrame, title: str = "") -> Figure:
    """The gains k_tar, k_obs, k_form of Eq. (4) over time per robot (three stacked panels,
    shared t), of a controller that logs them (:func:`has_gains`)."""
    fig, axes = _figure(rows=len(_GAINS), height=7.0)
    for ax, (gain, label) in zip(axes, _GAINS.items(), strict=True):
        _robot_lines(ax, trace, gain)
        ax.set_ylim(-0.03, 1.03)
        _finish(ax, label, xlabel="")
    axes[0].set_title(title)
    axes[-1].set_xlabel("t [s]")
    for ax in axes[1:]:
        legend = ax.get_legend()
        assert legend is not None  # _finish draws one
        legend.remove()
    return fig


def plot_membership(spec: FisSpec, title: str) -> Figure:
    """Membership functions of the 4 inputs and 3 outputs (the paper's Figures 2-3)."""
    fig = Figure(figsize=(16, 7), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(2, 4)
    panels = [(n, spec.inputs[n], "m") for n in INPUT_NAMES]
    panels += [(n, spec.outputs[n], "–") for n in OUTPUT_NAMES]  # gains: dimensionless
    for ax, (name, var, unit) in zip(axes.flat, panels, strict=False):
        x = var.grid(spec.resolution)
        for set_name, mf in var.sets.items():
            ax.plot(x, mf.sample(x), label=set_name)
        ax.set_xlim(*var.universe)
        ax.set_ylim(0, 1.05)
        ax.set_xlabel(f"{name} [{unit}]")
        ax.set_ylabel("membership [–]")
        # above the panel, in one row: inside it the box sat over the S set of k_tar
        ax.legend(fontsize="small", loc="lower center", bbox_to_anchor=(0.5, 1.0),
                  ncol=len(var.sets), frameon=False)  # fmt: skip
    axes.flat[-1].set_axis_off()
    fig.suptitle(title)
    return fig
