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


def neighbour_beams(
    pose: np.ndarray, ranges: np.ndarray, dirs: np.ndarray, view: np.ndarray, reach: float
) -> np.ndarray:
    """(N, B) bool: the beam ends within ``reach`` of a neighbour's broadcast position."""
    n = len(pose)
    if n == 1:
        return np.zeros(ranges.shape, dtype=bool)
    own = pose[:, None, :2]
    rel = view - own  # (N, N, 2) neighbours relative to each robot
    dist = np.hypot(rel[..., 0], rel[..., 1])
    dist[np.arange(n), np.arange(n)] = np.inf
    k = min(n - 1, MAX_NEIGHBOURS_CHECKED)
    nearest = np.argpartition(dist, k - 1, axis=1)[:, :k] if k < n - 1 else np.argsort(dist)[:, :k]
    rel_k = np.take_along_axis(rel, nearest[..., None], axis=1)  # (N, K, 2)
    hit = np.where(np.isfinite(ranges), ranges, 0.0)[..., None] * dirs  # (N, B, 2) beam ends
    gap = hit[:, :, None, :] - rel_k[:, None, :, :]  # (N, B, K, 2)
    near = (gap[..., 0] ** 2 + gap[..., 1] ** 2) <= reach * reach
    return near.any(axis=2) & np.isfinite(ranges)


def group_minima(ranges: np.ndarray, jump: float) -> tuple[np.ndarray, np.ndarray]:
    """Nearest beam of each contiguous group, per robot (the scan is circular).

    ``ranges`` (N, B) holds +inf for beams that are not obstacles. Returns (robot, beam)
    index arrays, one entry per group.
    """
    n, b = ranges.shape
    valid = np.isfinite(ranges)
    finite = np.where(valid, ranges, 0.0)
    jumps = np.abs(finite - np.roll(finite, 1, axis=1)) > jump
    starts = valid & (~np.roll(valid, 1, axis=1) | jumps)
    ring = valid.all(axis=1) & ~starts.any(axis=1)  # one unbroken ring of hits
    starts[ring, 0] = True
    # Rotate each scan so that it begins at a group start; the groups are then contiguous.
    first = np.where(starts.any(axis=1), starts.argmax(axis=1), 0)
    order = (first[:, None] + np.arange(b)[None, :]) % b
    r = np.take_along_axis(ranges, order, axis=1)
    s = np.take_along_axis(starts, order, axis=1)
    group = np.cumsum(s, axis=1) + (np.arange(n) * b)[:, None]  # unique id per robot group
    keep = np.isfinite(r)
    gid, rr = group[keep], r[keep]
    robot = np.repeat(np.arange(n), keep.sum(axis=1))
    beam = order[keep]
    pick = np.lexsort((rr, gid))
    first_of_group = np.diff(gid[pick], prepend=-1) != 0
    chosen = pick[first_of_group]
    return robot[chosen], beam[chosen]


def perceive(
    pose: np.ndarray,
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

    A ``-inf`` beam (closer than range_min, REP 117) is an obstacle at range_min.
    """
    ranges = np.where(scan == -np.inf, range_min, scan)
    dirs = beam_directions(pose, angles)
    ranges = np.where(neighbour_beams(pose, ranges, dirs, view, reach), np.inf, ranges)
    d_obs = ranges.min(axis=1)
    if model == "per_beam":
        robot, beam = np.nonzero(ranges < r_obs)
    else:
        robot, beam = group_minima(ranges, jump)
        close = ranges[robot, beam] < r_obs
        robot, beam = robot[close], beam[close]
    return Obstacles(robot, ranges[robot, beam], -dirs[robot, beam], d_obs)
