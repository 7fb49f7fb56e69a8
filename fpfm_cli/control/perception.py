"""From a 360-beam scan to the M obstacles of Eq. (4) and the FIS input d_obs.

The paper counts up to 360 obstacles (Section 3.2) but does not say how beams become
obstacles. Counting every beam makes a wall push with ~100x the force of a post, so the
default groups contiguous beams (a group breaks at a range jump or at a beam with no
hit) and keeps the nearest point of each group. Beams that land on a known neighbour
(its broadcast position, within body radius + margin) are removed first. Everything is
batched over robots and beams; each robot uses only its own scan and its own view.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

MAX_NEIGHBOURS_CHECKED = 8  # beams are tested against each robot's 8 nearest neighbours


@dataclass(frozen=True)
class Obstacles:
    """Perceived obstacles, flattened over robots."""

    robot: np.ndarray  # (M,) index of the robot that sees the obstacle
    distance: np.ndarray  # (M,) distance d^O from the robot centre [m]
    away: np.ndarray  # (M, 2) unit vector n^O from the obstacle to the robot (Eq. (2))
    d_obs: np.ndarray  # (N,) nearest obstacle distance per robot, inf when none is seen


def beam_directions(pose: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """World-frame unit vectors (N, B, 2) of every beam."""
    phi = pose[:, 2:3] + angles[None, :]
    return np.stack([np.cos(phi), np.sin(phi)], axis=-1)


def _neighbour_offsets(pose: np.ndarray, view: np.ndarray) -> np.ndarray:
    """(N, K, 2) positions of each robot's K nearest neighbours, relative to it (K <= 8)."""
    n = len(pose)
    rel = view - pose[:, None, :2]
    if n - 1 <= MAX_NEIGHBOURS_CHECKED:
        others = np.arange(1, n)[None, :] + np.arange(n)[:, None]
        return rel[np.arange(n)[:, None], others % n]
    dist = rel[..., 0] ** 2 + rel[..., 1] ** 2
    dist[np.arange(n), np.arange(n)] = np.inf
    nearest = np.argpartition(dist, MAX_NEIGHBOURS_CHECKED - 1, axis=1)
    return np.take_along_axis(rel, nearest[:, :MAX_NEIGHBOURS_CHECKED, None], axis=1)


def neighbour_beams(
    pose: np.ndarray, ranges: np.ndarray, dirs: np.ndarray, view: np.ndarray, reach: float
) -> np.ndarray:
    """(N, B) bool: the beam ends within ``reach`` of a neighbour's broadcast position.

    |r e - q|^2 = r^2 - 2 r (e . q) + |q|^2 for a beam of range r and direction e.
    """
    if len(pose) == 1:
        return np.zeros(ranges.shape, dtype=bool)
    q = _neighbour_offsets(pose, view)  # (N, K, 2)
    finite = np.isfinite(ranges)
    r = np.where(finite, ranges, 0.0)
    along = dirs @ q.transpose(0, 2, 1)  # (N, B, K)
    qq = (q[..., 0] ** 2 + q[..., 1] ** 2)[:, None, :]
    gap = (r * r)[..., None] - 2 * r[..., None] * along + qq
    return (gap <= reach * reach).any(axis=2) & finite


def _previous(x: np.ndarray) -> np.ndarray:
    """Each beam's predecessor on the circular scan (``np.roll(x, 1, axis=1)``, cheaper)."""
    return np.concatenate([x[:, -1:], x[:, :-1]], axis=1)


def group_minima(
    ranges: np.ndarray, jump: float, limit: float | np.ndarray = np.inf
) -> tuple[np.ndarray, ...]:
    """Nearest beam of each contiguous group closer than ``limit``, per robot (circular scan).

    ``ranges`` (N, B) holds +inf for beams that are not obstacles. A group starts at a valid
    beam whose predecessor is invalid or differs by more than ``jump``. Returns (robot, beam)
    index arrays, one entry per group whose nearest beam is closer than ``limit`` (a number,
    or one per robot).
    """
    valid = np.isfinite(ranges)
    finite = np.where(valid, ranges, 0.0)
    jumps = np.abs(finite - _previous(finite)) > jump
    starts = valid & (~_previous(valid) | jumps)
    group = np.cumsum(starts, axis=1)
    # Valid beams before a row's first start continue the row's last group (the scan wraps).
    group = np.where(group == 0, group[:, -1:], group)
    robot, beam = np.nonzero(ranges < np.reshape(limit, (-1, 1)))
    if len(robot) == 0:
        return robot, beam
    gid = robot * (ranges.shape[1] + 1) + group[robot, beam]
    pick = np.lexsort((ranges[robot, beam], gid))
    first = np.diff(gid[pick], prepend=-1) != 0
    chosen = pick[first]
    return robot[chosen], beam[chosen]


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
    obstacle at range_min.
    """
    ranges = np.where(scan == -np.inf, range_min, scan)
    dirs = beam_directions(scan_pose, angles)
    ranges = np.where(neighbour_beams(scan_pose, ranges, dirs, view, reach), np.inf, ranges)
    offset = (pose[:, :2] - scan_pose[:, :2])[:, None, :]  # how far each robot moved since
    away = offset - np.where(np.isfinite(ranges), ranges, 0.0)[..., None] * dirs
    distance = np.where(np.isfinite(ranges), np.hypot(away[..., 0], away[..., 1]), np.inf)
    d_obs = distance.min(axis=1)
    if model == "per_beam":
        robot, beam = np.nonzero(distance < r_obs)
    else:
        # A beam now closer than r_obs was closer than r_obs + |offset| when the scan was taken.
        moved = np.hypot(offset[:, 0, 0], offset[:, 0, 1])
        robot, beam = group_minima(ranges, jump, limit=r_obs + moved)
    d = np.maximum(distance[robot, beam], 1e-12)
    return Obstacles(robot, distance[robot, beam], away[robot, beam] / d[:, None], d_obs)
