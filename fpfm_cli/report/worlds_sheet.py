"""Figures of a scenario family: a sheet of sample worlds (``fpfm worlds show``) and success
and stuck time against a difficulty descriptor per controller (``fpfm worlds compare``).

Inputs are plain numbers (each world's :func:`.scene.geometry_record`, start poses and gates;
a suite's frame), so this module needs neither the simulator nor the loading of a family.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.patches import Circle

from fpfm_cli.report.plots import _draw_obstacles, robot_colour

_GATE = "tab:purple"


@dataclass(frozen=True)
class Sample:
    """One world as the sheet draws it."""

    title: str
    geometry: dict[str, Any]
    starts: np.ndarray  # (N, 3)
    gates: Sequence[Any]


def worlds_sheet(samples: Sequence[Sample], title: str, columns: int = 3) -> Figure:
    """The worlds to scale, ``columns`` to a row, on shared axes limits: obstacles, the
    reference path, the start bodies and the gates."""
    rows = math.ceil(len(samples) / columns)
    fig = Figure(figsize=(4.2 * columns, 2.4 * rows + 0.6), layout="constrained")
    FigureCanvasAgg(fig)
    axes = np.atleast_1d(fig.subplots(rows, columns, sharex=True, sharey=True)).ravel()
    for ax, sample in zip(axes, samples, strict=False):
        geometry = sample.geometry
        _draw_obstacles(ax, geometry["obstacles"])
        path = np.asarray(geometry["reference_polyline"], dtype=float)
        ax.plot(path[:, 0], path[:, 1], "k--", lw=0.8, zorder=2)
        radius = float(geometry["robot_radius"])
        for k, (x, y, _) in enumerate(sample.starts, start=1):
            ax.add_patch(Circle((x, y), radius, facecolor=robot_colour(k), alpha=0.5, lw=0))
        for (x1, y1), (x2, y2) in sample.gates:
            ax.plot([x1, x2], [y1, y2], color=_GATE, lw=1.5, zorder=2.5)
        ax.set_title(sample.title, fontsize="small")
        ax.set_aspect("equal", adjustable="box")
        ax.grid(alpha=0.3)
    for ax in axes[len(samples) :]:
        ax.set_visible(False)
    fig.suptitle(title)
    return fig


def difficulty_figure(frame: pd.DataFrame, descriptor: str, label: str, title: str) -> Figure:
    """Success (fraction of a run's robots) and stuck time (worst robot) of each world against
    ``descriptor``, one colour per controller, with each controller's mean over the worlds of
    each quartile of the descriptor as a line."""
    fig = Figure(figsize=(10.0, 4.0), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(1, 2, sharex=True)
    per_world = frame.groupby(["controller", "world"], sort=False).agg(
        x=(descriptor, "first"), success=("success", "mean"), stuck=("stuck_time", "mean")
    )
    edges = np.unique(np.quantile(frame[descriptor].astype(float), np.linspace(0, 1, 5)))
    for c, (controller, part) in enumerate(per_world.groupby(level=0, sort=False)):
        colour = f"C{c}"
        for ax, column in zip(axes, ("success", "stuck"), strict=True):
            ax.scatter(part["x"], part[column], s=14, alpha=0.6, color=colour, label=controller)
            if len(edges) > 2:
                bins = pd.cut(part["x"], edges, include_lowest=True)
                means = part.groupby(bins, observed=True).agg(x=("x", "mean"), y=(column, "mean"))
                ax.plot(means["x"], means["y"], color=colour, lw=1.5)
    axes[0].set(xlabel=label, ylabel="success (fraction of robots)", ylim=(-0.05, 1.05))
    axes[1].set(xlabel=label, ylabel="stuck time, worst robot [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize="small")
    fig.suptitle(title)
    return fig
