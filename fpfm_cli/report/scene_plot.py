"""Pictures of an experiment before anything runs: the scene (``fpfm scene``) and the formation
shapes of ``docs/experiments.md``.

Inputs are plain numbers (the scene's :func:`.scene.geometry_record`, poses, slots),
so this module needs neither the simulator nor the schema's loading.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch

from fpfm_cli.report.plots import _OBSTACLE, _draw_obstacles, robot_colour

_GATE = "tab:purple"


def _pair_lines(ax: Axes, slots: np.ndarray, pairs: list[list[float]], **style: Any) -> None:
    """A line between the slots of every formation pair [i, j, d*] (1-based robots)."""
    for i, j, _ in pairs:
        a, b = slots[int(i) - 1], slots[int(j) - 1]
        ax.plot([a[0], b[0]], [a[1], b[1]], **style)


def _slot_marks(ax: Axes, slots: np.ndarray, radius: float, label: str = "") -> None:
    """Each robot's slot: a dashed body outline in its colour with its number."""
    for k, (x, y) in enumerate(slots, start=1):
        colour = robot_colour(k)
        ax.add_patch(
            Circle((x, y), radius, fill=False, ls="--", lw=1.0, edgecolor=colour, zorder=3)
        )
        ax.annotate(label + str(k), (x, y), ha="center", va="center", fontsize="small", zorder=4)


def plot_scene(
    geometry: dict[str, Any],
    starts: np.ndarray,
    first_slots: np.ndarray,
    last_slots: np.ndarray,
    title: str,
    gates: Sequence[tuple[tuple[float, float], tuple[float, float]]] = (),
) -> Figure:
    """The world to scale: obstacles (and bounds), the reference path, each robot's start pose
    (body and heading) joined to its first slot, the slots at the path's start and end with
    the formation pairs of Eq. (3) between them, and the ``metrics.gates`` a robot must cross
    to succeed."""
    fig = Figure(figsize=(9.0, 6.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    radius = float(geometry["robot_radius"])
    pairs = geometry["formation_pairs"]
    _draw_obstacles(ax, geometry["obstacles"])
    reference = np.asarray(geometry["reference_polyline"], dtype=float)
    ax.plot(reference[:, 0], reference[:, 1], "k--", lw=0.9, zorder=2)
    ax.plot(*reference[0], "k>", ms=6, zorder=2)
    for slots in (first_slots, last_slots):
        _pair_lines(ax, slots, pairs, color="0.5", lw=0.8, zorder=2)
        _slot_marks(ax, slots, radius)
    for (x1, y1), (x2, y2) in gates:
        ax.plot([x1, x2], [y1, y2], color=_GATE, lw=2.0, marker="|", ms=8, zorder=2.5)
    for k, (x, y, theta) in enumerate(starts, start=1):
        colour = robot_colour(k)
        ax.add_patch(Circle((x, y), radius, facecolor=colour, alpha=0.45, lw=0, zorder=3))
        tip = np.array([x, y]) + 1.4 * radius * np.array([np.cos(theta), np.sin(theta)])
        ax.plot([x, tip[0]], [y, tip[1]], color=colour, lw=1.5, zorder=4)
        slot = first_slots[k - 1]
        ax.plot([x, slot[0]], [y, slot[1]], color=colour, lw=0.8, ls=":", zorder=2)
    handles = [
        Patch(label="obstacles", **{k: v for k, v in _OBSTACLE.items() if k != "zorder"}),
        Line2D([], [], color="k", ls="--", lw=0.9, label="reference path (> its start)"),
        Patch(facecolor="0.5", alpha=0.45, label="start poses (heading tick)"),
        Line2D([], [], marker="o", ls="", mfc="none", mec="0.3", label="slots at path start, end"),
        Line2D([], [], color="0.5", lw=0.8, label="formation pairs (Eq. (3))"),
    ]
    if gates:
        gate = Line2D([], [], color=_GATE, lw=2.0, marker="|", label="gates (metrics.gates)")
        handles.append(gate)
    ax.legend(
        handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize="small"
    ).set_frame_on(False)
    ax.set_aspect("equal", adjustable="datalim")
    ax.autoscale_view()
    ax.set(xlabel="x [m]", ylabel="y [m]", title=title)
    ax.grid(alpha=0.3)
    return fig


def plot_formation(offsets: np.ndarray, pairs: np.ndarray, r_form: float, title: str) -> Figure:
    """One formation shape in the path frame (x forward, y left): the slots numbered as the
    robots, the formation pairs of Eq. (3) joined, the reference point at the origin."""
    fig = Figure(figsize=(3.2, 3.2), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.subplots()
    _pair_lines(ax, offsets, [[i + 1, j + 1, d] for i, j, d in pairs], color="0.5", lw=0.8)
    _slot_marks(ax, offsets, 0.2 * r_form)
    ax.plot(0, 0, "k+", ms=8)
    ax.annotate("", xy=(0.6 * r_form, 0), xytext=(0, 0), arrowprops={"arrowstyle": "->"})
    ax.set_aspect("equal", adjustable="box")
    span = float(np.abs(offsets).max()) + 0.4 * r_form
    ax.set(xlim=(-span, span), ylim=(-span, span), title=title, xlabel="x [m]", ylabel="y [m]")
    ax.grid(alpha=0.3)
    return fig
