"""Formation shapes: per-robot slot offsets in the path frame (x forward, y left)."""

from __future__ import annotations

import math

import numpy as np

NEIGHBOUR_TOLERANCE = 1.05  # slots within 5 % of r_form are formation neighbours


def formation_offsets(
    shape: str, n: int, r_form: float, offsets: list[tuple[float, float]] | None = None
) -> np.ndarray:
    """Slot offsets (n, 2): named shapes centred on their centroid with adjacent slots
    ``r_form`` apart; ``custom`` offsets are used as given (the reference point is their
    origin, e.g. a leader's slot)."""
    s = r_form
    if shape == "custom":
        return np.array(offsets, dtype=float)
    if shape == "triangle":
        if n != 3:
            raise ValueError(f"shape 'triangle' needs exactly 3 robots, not {n}")
        h = s * math.sqrt(3) / 2
        pts = np.array([[2 * h / 3, 0.0], [-h / 3, s / 2], [-h / 3, -s / 2]])
    elif shape == "line":
        pts = np.column_stack([np.zeros(n), ((n - 1) / 2 - np.arange(n)) * s])
    elif shape == "wedge":
        k = np.arange(n)
        rank = (k + 1) // 2
        side = np.where(k % 2 == 1, 1.0, -1.0)
        pts = np.column_stack([-rank * s * math.cos(math.pi / 6), side * rank * s / 2])
    elif shape == "grid":
        cols = math.ceil(math.sqrt(n))
        k = np.arange(n)
        pts = np.column_stack([-(k // cols) * s, (k % cols) * s]).astype(float)
    elif shape == "circle":
        if n == 1:
            pts = np.zeros((1, 2))
        else:
            radius = s / (2 * math.sin(math.pi / n))
            a = [2 * math.pi * k / n for k in range(n)]
            pts = radius * np.array([[math.cos(ak), math.sin(ak)] for ak in a])
    else:
        raise ValueError(f"unknown formation shape {shape!r}")
    return pts - pts.mean(axis=0)


def formation_pairs(offsets: np.ndarray, r_form: float, mode: str) -> np.ndarray:
    """Formation neighbour pairs (P, 3) rows [i, j, d*_ij] with i < j (0-based).

    ``formation``: slots within 5 % of ``r_form``; ``all``: every pair at its slot distance.
    """
    n = len(offsets)
    i, j = np.triu_indices(n, k=1)
    dx, dy = (offsets[i] - offsets[j]).T
    d = np.sqrt(dx * dx + dy * dy)
    keep = np.ones_like(d, dtype=bool) if mode == "all" else d <= NEIGHBOUR_TOLERANCE * r_form
    return np.column_stack([i[keep], j[keep], d[keep]])
