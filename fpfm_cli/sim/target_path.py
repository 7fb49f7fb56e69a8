"""The moving target: a point travelling along a polyline at constant speed.

Only IEEE-exact numpy arithmetic (``+ - * /``, ``sqrt``) and libm's scalar ``math``
functions are used, so the path, its headings and the slots are the same bits on any CPU.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

SINE_SAMPLES_PER_METRE = 200  # a sine path is sampled as a polyline at 5 mm in x


def _lengths(seg: np.ndarray) -> np.ndarray:
    """Euclidean lengths of the rows of ``seg`` (K, 2), correctly rounded on any CPU."""
    return np.sqrt(seg[:, 0] * seg[:, 0] + seg[:, 1] * seg[:, 1])


@dataclass(frozen=True)
class ReferencePath:
    """A polyline parametrised by arc length (repeated points are dropped)."""

    points: np.ndarray  # (P, 2)
    _cum: np.ndarray = field(init=False, repr=False)  # (P,) arc length at each point
    _heading: np.ndarray = field(init=False, repr=False)  # (P - 1,) segment headings [rad]
    _tangent: np.ndarray = field(init=False, repr=False)  # (P - 1, 2) unit [cos, sin]

    def __post_init__(self) -> None:
        pts = np.asarray(self.points, dtype=float)
        keep = np.concatenate([[True], _lengths(np.diff(pts, axis=0)) > 0])
        pts = pts[keep]
        seg = np.diff(pts, axis=0)
        lengths = _lengths(seg)
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "_cum", np.concatenate([[0.0], np.cumsum(lengths)]))
        headings = [math.atan2(dy, dx) for dx, dy in seg.tolist()]
        object.__setattr__(self, "_heading", np.array(headings))
        object.__setattr__(self, "_tangent", seg / lengths[:, None])

    @classmethod
    def from_spec(cls, spec: Any) -> ReferencePath:
        """Build from a config path spec (``line``, ``sine`` or ``waypoints``)."""
        if spec.type == "line":
            pts = np.array([spec.start, spec.end], dtype=float)
        elif spec.type == "waypoints":
            pts = np.array(spec.points, dtype=float)
        else:
            n = max(2, int(np.ceil(spec.length * SINE_SAMPLES_PER_METRE)) + 1)
            x = np.linspace(0.0, spec.length, n)
            phase = (2 * math.pi / spec.wavelength) * x
            y = spec.amplitude * np.array([math.sin(p) for p in phase.tolist()])
            pts = np.column_stack([x + spec.start[0], y + spec.start[1]])
        return cls(pts)

    @property
    def length(self) -> float:
        """Total arc length L [m] (the L of the accuracy definition)."""
        return float(self._cum[-1])

    def _segment(self, s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        arc = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        i = np.clip(np.searchsorted(self._cum, arc, side="right") - 1, 0, len(self._heading) - 1)
        return arc, i

    def at(self, s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Position (..., 2), tangent heading (...) [rad] and unit tangent (..., 2)
        [cos, sin] at arc length ``s`` (clipped to [0, L])."""
        s, i = self._segment(s)
        frac = (s - self._cum[i])[..., None]
        seg = self.points[i + 1] - self.points[i]
        seg_len = (self._cum[i + 1] - self._cum[i])[..., None]
        return self.points[i] + seg * frac / seg_len, self._heading[i], self._tangent[i]


def slot_positions(centre: np.ndarray, tangent: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """Formation slots (..., N, 2): path-frame ``offsets`` (N, 2) rotated by the unit
    ``tangent`` (..., 2) [cos, sin] about ``centre`` (..., 2), element by element."""
    c, s = tangent[..., None, 0], tangent[..., None, 1]
    cx, cy = centre[..., None, 0], centre[..., None, 1]
    ox, oy = offsets[:, 0], offsets[:, 1]
    return np.stack([cx + (ox * c - oy * s), cy + (ox * s + oy * c)], axis=-1)
