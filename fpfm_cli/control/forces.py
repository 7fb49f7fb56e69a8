"""The three potential forces of the paper, Eqs. (1)-(3), batched over robots.

Distances are floored at ``eps`` and every single force is clipped to ``clip`` in
magnitude, so that no force is ever NaN or inf (Eqs. (2)-(3) grow as 1/d^3).
"""

from __future__ import annotations

import numpy as np


def clip_norm(f: np.ndarray, clip: float) -> np.ndarray:
    """Scale vectors (..., 2) down to at most ``clip`` in magnitude."""
    norm = np.hypot(f[..., 0], f[..., 1])
    over = norm > clip
    scale = np.where(over, clip / np.where(over, norm, 1.0), 1.0)
    return f * scale[..., None]


def target_force(p_r: np.ndarray, p_t: np.ndarray, r_tar: float, eps: float) -> np.ndarray:
    """Eq. (1): -(p_R - p_T) / r^T within the tracking range, the unit vector to p_T outside."""
    diff = p_r - p_t
    d = np.hypot(diff[:, 0], diff[:, 1])
    return -diff / np.where(d < r_tar, r_tar, np.maximum(d, eps))[:, None]


def repulsion(d: np.ndarray, r: np.ndarray | float, eps: float) -> np.ndarray:
    """The magnitude (1/d^2)(1/d - 1/r) - (d - r) shared by Eqs. (2) and (3) for d < r."""
    d = np.maximum(d, eps)
    return np.where(d < r, (1.0 / d**2) * (1.0 / d - 1.0 / r) - (d - r), 0.0)


def obstacle_force(
    n: int, robot: np.ndarray, distance: np.ndarray, away: np.ndarray,
    r_obs: float, eps: float, clip: float,
) -> np.ndarray:  # fmt: skip
    """Eq. (2) summed over each robot's perceived obstacles: (N, 2)."""
    f = clip_norm(repulsion(distance, r_obs, eps)[:, None] * away, clip)
    total = np.zeros((n, 2))
    np.add.at(total, robot, f)
    return total


def formation_force(
    p_r: np.ndarray,
    view: np.ndarray,
    pairs: np.ndarray,
    eps: float,
    clip: float,
    blend: float = 0.0,
) -> np.ndarray:
    """Eq. (3) summed over each robot's formation neighbours: (N, 2).

    ``pairs`` (P, 3) rows [i, j, r^F_ij]; robot i uses its own received position of j
    (``view[i, j]``) and vice versa. Inside r^F the repulsive form, outside a unit
    attraction; with ``blend`` > 0 the attraction ramps up linearly over [r^F, r^F + blend]
    so that the force is continuous (opt-in; the paper's equation is ``blend = 0``).
    """
    n = len(p_r)
    if len(pairs) == 0:
        return np.zeros((n, 2))
    i = pairs[:, 0].astype(int)
    j = pairs[:, 1].astype(int)
    me = np.concatenate([i, j])
    other = np.concatenate([j, i])
    r_f = np.concatenate([pairs[:, 2], pairs[:, 2]])
    diff = p_r[me] - view[me, other]
    d = np.hypot(diff[:, 0], diff[:, 1])
    unit = diff / np.maximum(d, eps)[:, None]
    ramp = 1.0 if blend <= 0 else np.clip((d - r_f) / blend, 0.0, 1.0)
    magnitude = np.where(d < r_f, repulsion(d, r_f, eps), -ramp)
    f = clip_norm(magnitude[:, None] * unit, clip)
    total = np.zeros((n, 2))
    np.add.at(total, me, f)
    return total
