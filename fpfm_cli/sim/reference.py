"""The moving target: a point travelling along a polyline at constant speed."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

SINE_SAMPLES_PER_METRE = 200  # a sine path is sampled as a polyline at 5 mm in x


@dataclass(frozen=True)
class ReferencePath:
    """A polyline parametrised by arc length."""

    points: np.ndarray  # (P, 2)

    def __post_init__(self) -> None:
        seg = np.diff(self.points, axis=0)
        lengths = np.hypot(seg[:, 0], seg[:, 1])
        keep = np.concatenate([[True], lengths > 0])
        pts = self.points[keep]
        seg = np.diff(pts, axis=0)
        object.__setattr__(self, "points", pts)
        object.__setattr__(self, "_cum", np.concatenate([[0.0], np.cumsum(np.hypot(*seg.T))]))
        object.__setattr__(self, "_heading", np.arctan2(seg[:, 1], seg[:, 0]))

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
            y = spec.amplitude * np.sin(2 * np.pi * x / spec.wavelength)
            pts = np.column_stack([x + spec.start[0], y + spec.start[1]])
        return cls(pts)

    @property
    def length(self) -> float:
        """Total arc length L [m] (the L of the accuracy definition)."""
        return float(self._cum[-1])

    def at(self, s: np.ndarray | float) -> tuple[np.ndarray, np.ndarray]:
        """Position (..., 2) and tangent heading (...) at arc length ``s`` (clipped to [0, L])."""
        s = np.clip(np.asarray(s, dtype=float), 0.0, self.length)
        i = np.clip(np.searchsorted(self._cum, s, side="right") - 1, 0, len(self._heading) - 1)
        frac = (s - self._cum[i])[..., None]
        seg = self.points[i + 1] - self.points[i]
        seg_len = (self._cum[i + 1] - self._cum[i])[..., None]
        return self.points[i] + seg * frac / seg_len, self._heading[i]


def slot_positions(centre: np.ndarray, heading: float, offsets: np.ndarray) -> np.ndarray:
    """Formation slots (N, 2): path-frame ``offsets`` rotated by ``heading``, about ``centre``."""
    c, s = np.cos(heading), np.sin(heading)
    rot = np.array([[c, -s], [s, c]])
    return centre + offsets @ rot.T
