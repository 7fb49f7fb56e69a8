"""From a 360-beam scan to the M obstacles of Eq. (4) and the FIS input d_obs.

The paper counts up to 360 obstacles (Section 3.2), so by default (``per_beam``) every
reading within r_obs is an obstacle of Eq. (2); ``grouped`` keeps the nearest point of each
contiguous group of beams instead (a group breaks at a range jump or at a beam with no hit;
counting every beam makes a wall push with ~100x the force of a post). Beams that land on a
known neighbour (its broadcast position, within body radius + margin) are removed first. A
numba kernel loops over runs, robots and beams; each robot uses only its own scan and its
own view.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from fpfm_cli.runtime.kernels import kernel

# beams are tested against each robot's 8 nearest neighbours (compiled into the kernel)
MAX_NEIGHBOURS_CHECKED = 8
SURE = 1e-6  # [m] bound margins beyond which a beam cannot matter (see _perceive)
TWO_PI = 2.0 * np.pi


@dataclass(frozen=True)
class Obstacles:
    """Perceived obstacles, flattened over robots."""

    robot: np.ndarray  # (M,) index of the robot that sees the obstacle
    distance: np.ndarray  # (M,) distance d^O from the robot centre [m]
    away: np.ndarray  # (M, 2) unit vector n^O from the obstacle to the robot (Eq. (2))
    d_obs: np.ndarray  # (N,) nearest obstacle distance per robot, inf when none is seen
    # batched over R runs: d_obs (R, N), robot indices within the run, run r's obstacles
    # [starts[r], starts[r + 1]); None for one run
    starts: np.ndarray | None = None


@kernel()
def _neighbour_offsets(scan_pose: np.ndarray, view: np.ndarray, i: int) -> np.ndarray:
    """(K, 2) positions of robot i's K nearest neighbours relative to it (K <= 8)."""
    n = len(scan_pose)
    rel = view[i] - scan_pose[i, :2]
    if n - 1 <= MAX_NEIGHBOURS_CHECKED:
        return rel[(np.arange(1, n) + i) % n]
    dist = rel[:, 0] ** 2 + rel[:, 1] ** 2
    dist[i] = np.inf
    return rel[np.argsort(dist, kind="mergesort")[:MAX_NEIGHBOURS_CHECKED]]  # ties: lower index


@kernel()
def group_minima(
    ranges: np.ndarray, jump: float, limit: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Nearest beam of each contiguous group closer than ``limit``, per robot (circular scan).

    ``ranges`` (N, B) holds +inf for beams that are not obstacles. A group starts at a valid
    beam whose predecessor is invalid or differs by more than ``jump``. Returns (robot, beam)
    index arrays, one entry per group whose nearest beam is closer than the robot's ``limit``
    (N,), ordered by robot and then by group.
    """
    n, n_beams = ranges.shape
    robot = np.empty(n * n_beams, dtype=np.intp)
    beam = np.empty(n * n_beams, dtype=np.intp)
    group = np.empty(n_beams, dtype=np.intp)
    nearest = np.empty(n_beams + 1, dtype=np.intp)  # per group: its nearest beam, -1 if none
    count = 0
    for i in range(n):
        g = 0
        for b in range(n_beams):
            here, before = ranges[i, b], ranges[i, b - 1]  # b - 1 = -1: the scan wraps
            starts = not np.isfinite(before) or abs(here - before) > jump
            if np.isfinite(here) and starts:
                g += 1
            group[b] = g
        for b in range(n_beams):  # beams before the first start continue the last group
            if group[b] != 0:
                break
            group[b] = g
        nearest[:] = -1
        for b in range(n_beams):
            if ranges[i, b] < limit[i]:
                k = group[b]
                if nearest[k] < 0 or ranges[i, b] < ranges[i, nearest[k]]:
                    nearest[k] = b
        for k in range(n_beams + 1):
            if nearest[k] >= 0:
                robot[count], beam[count] = i, nearest[k]
                count += 1
    return robot[:count].copy(), beam[:count].copy()


@kernel(inline="always")
def _direction(scan_pose: np.ndarray, angles: np.ndarray, i: int, b: int) -> tuple[float, float]:
    """World-frame unit vector of robot i's beam b: (cos, sin)(scan heading + beam angle)."""
    phi = scan_pose[i, 2] + angles[b]
    return np.cos(phi), np.sin(phi)


@kernel()
def _perceive(
    pose: np.ndarray, scan_pose: np.ndarray, scan: np.ndarray, angles: np.ndarray,
    range_min: float, view: np.ndarray, per_beam: bool, jump: float, reach: float,
    r_obs: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """:func:`perceive` on checked arrays: (robot, distance, away, d_obs) of :class:`Obstacles`.

    Per finite beam of range r >= 0 (a scan's readings: -inf below range_min, never negative)
    and direction e (from the scan pose s): it is dropped when
    |r e - q|^2 = r^2 - 2 r (e . q) + |q|^2 <= reach^2 for a neighbour's broadcast offset q;
    its obstacle point is s + r e, at distance |p - s - r e| from the robot's position p. A
    beam's direction and distance are computed only where they can matter: by the triangle
    inequality |r e - q| >= |r - |q||, and r - m <= |p - s - r e| <= r + m with m = |p - s|,
    so a beam more than ``SURE`` beyond reach of every neighbour is not dropped, and one
    whose r - m exceeds both r_obs and min(r) + m by ``SURE`` is neither an obstacle nor the
    nearest (the margin exceeds the rounding of the exact tests by orders of magnitude).
    Likewise a beam whose direction is more than asin((reach + SURE) / |q|) (+ 1e-9 rad)
    from q's is farther than reach + SURE from q all along its ray (|r e - q| >= |q| sin of
    the angle, or >= |q| beyond a right angle): it is not that neighbour's; one at angle a
    from q's with (r - |q|)^2 + r |q| a^2 < (reach - SURE)^2 is (cos a >= 1 - a^2 / 2 bounds
    |r e - q|^2 = (r - |q|)^2 + 2 r |q| (1 - cos a) from above); and a +inf beam is at +inf
    from the robot (neither an obstacle nor the nearest).
    """
    n, n_beams = scan.shape
    ranges = np.where(scan == -np.inf, range_min, scan)
    robot = np.empty(n * n_beams, dtype=np.intp)
    beam = np.empty(n * n_beams, dtype=np.intp)
    d_obs = np.full(n, np.inf)
    moved = np.empty(n)
    count = 0
    sure_in = (reach - SURE) ** 2 if reach > SURE else -1.0
    for i in range(n):
        q = _neighbour_offsets(scan_pose, view, i) if n > 1 else np.empty((0, 2))
        qq = q[:, 0] ** 2 + q[:, 1] ** 2
        q_norm = np.sqrt(qq)
        q_angle, q_half = np.empty(len(q)), np.empty(len(q))  # q's direction, the cone's half
        for k in range(len(q)):
            q_angle[k] = np.arctan2(q[k, 1], q[k, 0])
            sine = (reach + SURE) / q_norm[k] if q_norm[k] > 0 else 1.0
            q_half[k] = np.arcsin(sine) + 1e-9 if sine < 1.0 - 1e-6 else np.inf
        nearest = np.inf  # the smallest range of a beam that is not a neighbour
        for b in range(n_beams):
            r = ranges[i, b]
            if not np.isfinite(r):
                continue
            for k in range(len(q)):
                if abs(r - q_norm[k]) <= reach + SURE:
                    off = scan_pose[i, 2] + angles[b] - q_angle[k]  # beam's angle from q's
                    off -= np.floor(off * (1 / TWO_PI) + 0.5) * TWO_PI
                    if abs(off) > q_half[k]:
                        continue
                    if (r - q_norm[k]) ** 2 + r * q_norm[k] * off * off < sure_in:
                        ranges[i, b] = np.inf  # surely a neighbour
                        break
                    ex, ey = _direction(scan_pose, angles, i, b)
                    if r * r - 2 * r * (ex * q[k, 0] + ey * q[k, 1]) + qq[k] <= reach * reach:
                        ranges[i, b] = np.inf  # a neighbour, not an obstacle
                        break
            nearest = min(nearest, ranges[i, b])
        dx, dy = pose[i, 0] - scan_pose[i, 0], pose[i, 1] - scan_pose[i, 1]  # moved since
        moved[i] = np.hypot(dx, dy)
        bound = max(r_obs, nearest + moved[i]) + SURE
        for b in range(n_beams):
            r = ranges[i, b]
            if r == np.inf or not r - moved[i] <= bound:
                continue
            ex, ey = _direction(scan_pose, angles, i, b)
            d = np.hypot(dx - r * ex, dy - r * ey)
            d_obs[i] = min(d_obs[i], d)
            if per_beam and d < r_obs:
                robot[count], beam[count] = i, b
                count += 1
    if not per_beam:
        # A beam now closer than r_obs was closer than r_obs + moved when the scan was taken.
        robot, beam = group_minima(ranges, jump, r_obs + moved)
        count = len(robot)
    near, unit = np.empty(count), np.empty((count, 2))
    for k in range(count):
        i, b = robot[k], beam[k]
        ex, ey = _direction(scan_pose, angles, i, b)
        ax = pose[i, 0] - scan_pose[i, 0] - ranges[i, b] * ex
        ay = pose[i, 1] - scan_pose[i, 1] - ranges[i, b] * ey
        near[k] = np.hypot(ax, ay)
        d = max(near[k], 1e-12)
        unit[k, 0], unit[k, 1] = ax / d, ay / d
    return robot[:count].copy(), near, unit, d_obs


@kernel()
def _perceive_runs(
    pose: np.ndarray, scan_pose: np.ndarray, scan: np.ndarray, angles: np.ndarray,
    range_min: float, view: np.ndarray, per_beam: bool, jump: float, reach: float,
    r_obs: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """:func:`_perceive` of each of R independent runs (arrays with a leading run axis),
    concatenated; plus where each run's obstacles start (R + 1,)."""
    n_runs, n, n_beams = scan.shape
    robot = np.empty(n_runs * n * n_beams, dtype=np.intp)
    near = np.empty(n_runs * n * n_beams)
    unit = np.empty((n_runs * n * n_beams, 2))
    d_obs = np.empty((n_runs, n))
    starts = np.zeros(n_runs + 1, dtype=np.intp)
    for r in range(n_runs):
        rob, dist, away, d_obs[r] = _perceive(
            pose[r],
            scan_pose[r],
            scan[r],
            angles,
            range_min,
            view[r],
            per_beam,
            jump,
            reach,
            r_obs,
        )
        lo, hi = starts[r], starts[r] + len(rob)
        robot[lo:hi], near[lo:hi], unit[lo:hi] = rob, dist, away
        starts[r + 1] = hi
    m = starts[n_runs]
    return robot[:m].copy(), near[:m].copy(), unit[:m].copy(), d_obs, starts


def perceive(
    pose: np.ndarray,
    scan_pose: np.ndarray,
    scan: np.ndarray,
    angles: np.ndarray,
    range_min: float,
    view: np.ndarray,
    *,
    model: str,
    jump: float,
    reach: float,
    r_obs: float,
) -> Obstacles:
    """Turn each robot's scan into obstacles (only those within ``r_obs`` exert force).

    The scan was taken at ``scan_pose`` (the LiDAR runs slower than the controller): its
    beams are placed in the world from there, and distances and directions are measured
    from the robot's current ``pose``. A ``-inf`` beam (closer than range_min, REP 117) is an
    obstacle at range_min. With a leading run axis on pose, scan_pose, scan and view (R independent
    runs) the obstacles of all runs come back at once (:attr:`Obstacles.starts`).
    """
    pose, scan_pose, scan, angles, view = (
        np.ascontiguousarray(a, dtype=np.float64) for a in (pose, scan_pose, scan, angles, view)
    )
    batched = pose.ndim == 3
    if not batched:
        pose, scan_pose, scan, view = pose[None], scan_pose[None], scan[None], view[None]
    n_runs, n = pose.shape[:2]
    if not (
        pose.shape == scan_pose.shape == (n_runs, n, 3)
        and scan.ndim == 3
        and scan.shape[:2] == (n_runs, n)
        and angles.shape == scan.shape[2:]
        and view.shape == (n_runs, n, n, 2)
    ):
        raise ValueError(
            "perceive: expected pose and scan_pose (N, 3), scan (N, B), angles (B,), view "
            f"(N, N, 2) (each with a leading run axis, or none); found {pose.shape}, "
            f"{scan_pose.shape}, {scan.shape}, {angles.shape}, {view.shape}"
        )
    robot, distance, away, d_obs, starts = _perceive_runs(
        pose,
        scan_pose,
        scan,
        angles,
        float(range_min),
        view,
        model == "per_beam",
        float(jump),
        float(reach),
        float(r_obs),
    )
    if not batched:
        return Obstacles(robot, distance, away, d_obs[0])
    return Obstacles(robot, distance, away, d_obs, starts)
