"""The three potential forces of the paper, Eqs. (1)-(3), and their weighted sum u of Eq. (4).

Distances are floored at ``eps`` and every single force is clipped to ``clip`` in
magnitude, so that no force is ever NaN or inf (Eqs. (2)-(3) grow as 1/d^3). numba kernels,
looping over robots, obstacles and formation pairs.
"""

from __future__ import annotations

import numpy as np

from fpfm_cli.runtime.kernels import kernel


@kernel(inline="always")
def _add_clipped(total: np.ndarray, i: int, fx: float, fy: float, clip: float) -> None:
    """Add force (fx, fy), scaled down to at most ``clip`` in magnitude, to robot i's total."""
    norm = np.hypot(fx, fy)
    scale = clip / norm if norm > clip else 1.0
    total[i, 0] += fx * scale
    total[i, 1] += fy * scale


@kernel()
def repulsion(d: float, r: float, eps: float) -> float:
    """The magnitude (1/d^2)(1/d - 1/r) - (d - r) shared by Eqs. (2) and (3) for d < r."""
    d = max(d, eps)
    return (1.0 / (d * d)) * (1.0 / d - 1.0 / r) - (d - r) if d < r else 0.0


@kernel()
def target_force(p_r: np.ndarray, p_t: np.ndarray, r_tar: float, eps: float) -> np.ndarray:
    """Eq. (1): -(p_R - p_T) / r^T within the tracking range, the unit vector to p_T outside."""
    if p_t.shape != p_r.shape:
        raise ValueError("target_force: expected p_r and p_t of the same shape (N, 2)")
    f = np.empty((len(p_r), 2))
    for i in range(len(p_r)):
        dx, dy = p_r[i, 0] - p_t[i, 0], p_r[i, 1] - p_t[i, 1]
        d = np.hypot(dx, dy)
        scale = r_tar if d < r_tar else max(d, eps)
        f[i, 0], f[i, 1] = -dx / scale, -dy / scale
    return f


@kernel()
def obstacle_force(
    n: int, robot: np.ndarray, distance: np.ndarray, away: np.ndarray,
    r_obs: float, eps: float, clip: float,
) -> np.ndarray:  # fmt: skip
    """Eq. (2) summed over each robot's perceived obstacles: (N, 2)."""
    if len(distance) != len(robot) or away.shape != (len(robot), 2):
        raise ValueError("obstacle_force: expected robot (M,), distance (M,), away (M, 2)")
    total = np.zeros((n, 2))
    for k in range(len(robot)):
        if not 0 <= robot[k] < n:
            raise ValueError("obstacle_force: robot index out of range")
        m = repulsion(distance[k], r_obs, eps)
        _add_clipped(total, robot[k], m * away[k, 0], m * away[k, 1], clip)
    return total


@kernel()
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
    if view.shape != (n, n, 2) or pairs.shape[1] != 3:
        raise ValueError("formation_force: expected view (N, N, 2) and pairs (P, 3)")
    total = np.zeros((n, 2))
    for side in range(2):  # every pair pulls on i first, then on j
        for k in range(len(pairs)):
            me, other = int(pairs[k, side]), int(pairs[k, 1 - side])
            if not (0 <= me < n and 0 <= other < n):
                raise ValueError("formation_force: pairs hold 0-based robot indices < N")
            r_f = pairs[k, 2]
            dx, dy = p_r[me, 0] - view[me, other, 0], p_r[me, 1] - view[me, other, 1]
            d = np.hypot(dx, dy)
            floor = max(d, eps)
            if d < r_f:
                m = repulsion(d, r_f, eps)
            elif blend <= 0:
                m = -1.0
            else:
                m = -min(max((d - r_f) / blend, 0.0), 1.0)
            _add_clipped(total, me, m * (dx / floor), m * (dy / floor), clip)
    return total


@kernel()
def control_input(
    k: np.ndarray, p_r: np.ndarray, p_t: np.ndarray, view: np.ndarray, pairs: np.ndarray,
    robot: np.ndarray, distance: np.ndarray, away: np.ndarray,
    r_tar: float, r_obs: float, eps: float, clip: float, blend: float,
) -> np.ndarray:  # fmt: skip
    """Eq. (4): u = k_tar f^T + k_obs sum f^O + k_form sum f^F, gains ``k`` (N, 3)."""
    if k.shape != (len(p_r), 3):
        raise ValueError("control_input: expected gains k of shape (N, 3)")
    f_t = target_force(p_r, p_t, r_tar, eps)
    f_o = obstacle_force(len(p_r), robot, distance, away, r_obs, eps, clip)
    f_f = formation_force(p_r, view, pairs, eps, clip, blend)
    u = np.empty((len(p_r), 2))
    for i in range(len(p_r)):
        for c in range(2):
            u[i, c] = k[i, 0] * f_t[i, c] + k[i, 1] * f_o[i, c] + k[i, 2] * f_f[i, c]
    return u


@kernel()
def control_input_runs(
    k: np.ndarray, p_r: np.ndarray, p_t: np.ndarray, view: np.ndarray, pairs: np.ndarray,
    robot: np.ndarray, distance: np.ndarray, away: np.ndarray, starts: np.ndarray,
    r_tar: float, r_obs: float, eps: float, clip: float, blend: float,
) -> np.ndarray:  # fmt: skip
    """:func:`control_input` of each of R independent runs: gains, positions and targets
    (R, N, ...), views (R, N, N, 2); run r's obstacles are rows [starts[r], starts[r + 1])
    with robot indices within the run. Returns u (R, N, 2)."""
    u = np.empty(p_r.shape)
    for r in range(len(p_r)):
        lo, hi = starts[r], starts[r + 1]
        u[r] = control_input(
            k[r],
            p_r[r],
            p_t[r],
            view[r],
            pairs,
            robot[lo:hi],
            distance[lo:hi],
            away[lo:hi],
            r_tar,
            r_obs,
            eps,
            clip,
            blend,
        )
    return u
