"""The outline of an obstacle entry in plain numbers: circles, plain segments, polygons.

Each obstacle model of :mod:`fpfm_cli.config.experiment` gives its :class:`Outline`;
:func:`fpfm_cli.experiment.scene.world_shapes` turns the outlines into the simulator's shapes.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike


class Outline(NamedTuple):
    """Circles [cx, cy, r], zero-thickness segments [x1, y1, x2, y2] and polygons (K, 2)."""

    circles: list[tuple[float, float, float]]
    segments: list[tuple[float, float, float, float]]
    polygons: list[np.ndarray]


def box_polygon(center: ArrayLike, size: ArrayLike, angle: float = 0.0) -> np.ndarray:
    """(4, 2) counter-clockwise corners of a ``size`` = (width, height) box rotated by ``angle``."""
    cx, cy = np.asarray(center, dtype=np.float64)
    width, height = np.asarray(size, dtype=np.float64)
    if not (width > 0 and height > 0):
        raise ValueError(f"box size must be positive, found {(width, height)}")
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * (0.5 * width, 0.5 * height)
    c, s = math.cos(angle), math.sin(angle)
    x, y = corners[:, 0], corners[:, 1]
    return np.column_stack([x * c - y * s + cx, x * s + y * c + cy])


def wall_polygon(start: ArrayLike, end: ArrayLike, thickness: float) -> np.ndarray:
    """(4, 2) counter-clockwise rectangle of ``thickness`` centred on the segment start→end."""
    p, q = np.asarray(start, dtype=np.float64), np.asarray(end, dtype=np.float64)
    along = q - p
    length = math.hypot(*along.tolist())
    if length == 0 or not thickness > 0:
        raise ValueError("a wall needs distinct end points and a positive thickness")
    normal = np.array([-along[1], along[0]]) * (0.5 * thickness / length)
    return np.array([p - normal, q - normal, q + normal, p + normal])
