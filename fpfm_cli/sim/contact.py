"""Rigid contact: a robot's body cannot move into an obstacle or into another robot's body.

Each step, every robot's displacement ``delta`` (from the unicycle over dt) meets one constraint
per obstacle feature (circle, segment or polygon edge) and per other robot: ``delta · n <= g``,
``n`` the unit vector from the robot's centre towards the other body's nearest point and ``g``
the gap between the two surfaces. A displacement that breaks one loses the part of its
component along ``n`` beyond ``g``: at contact (``g = 0``) the velocity component into the other
body is removed and the tangential one kept (a frictionless slide). Robots are resolved in
index order against the others' latest positions (Gauss–Seidel, fixed order), the constraints
of one robot cyclically for up to :data:`PASSES` passes; where the linearised move then ends in
an overlap (a slide round a curve), the body is moved out of it along the normal there; last,
sweeps over all robots in index order move any body still overlapping out (a later robot's
move can end against an earlier one), at most :data:`PASSES` sweeps. The heading is not
constrained.

Broad phase: the segments are taken in chunks of :data:`CHUNK` consecutive ones, each inside
a bounding circle. A chunk whose circle is farther than ``reach`` (plus a rounding margin)
from the body's surface is skipped: each of its gaps exceeds ``reach``. A projection uses
``reach`` = |delta| and stays exact while the move is no longer than that (a constraint with
``g > |delta|`` has ``delta · n - g < 0``: it is never applied); a projection that lengthens the
move (only possible from an overlap, ``g < 0``) drops the broad phase and starts that robot
again over every constraint. Pushing out uses ``reach`` = 0 (it only acts on ``g < 0``). The
constraints kept are a subsequence, in the same order, of the full list, and the ones left
out never act: the results are those of the full list, bit for bit (tests/sim/test_contact.py).

numba kernels without fastmath, math.* functions only: the arithmetic does not depend on the
CPU (docs/reconstruction.md, "Contact").
"""

from __future__ import annotations

import math

import numpy as np

from fpfm_cli.runtime.kernels import kernel

PASSES = 8  # projection passes over one robot's constraints, and settling sweeps
CONTACT_GAP = 1e-3  # m: a body this close to another (or overlapping) is in contact
CHUNK = 8  # consecutive segments per bounding circle of the broad phase
_SAFE = 1e-9  # relative rounding margin of the broad phase (the exact gaps round to ~1e-16)


@kernel(inline="always")
def _towards_segment(
    px: float, py: float, x1: float, y1: float, x2: float, y2: float
) -> tuple[float, float, float]:
    """Distance from (px, py) to segment (x1, y1)-(x2, y2) and the unit vector towards it."""
    ex, ey = x2 - x1, y2 - y1
    length2 = ex * ex + ey * ey
    s = 0.0 if length2 == 0.0 else min(max(((px - x1) * ex + (py - y1) * ey) / length2, 0.0), 1.0)
    dx, dy = x1 + s * ex - px, y1 + s * ey - py
    d = math.sqrt(dx * dx + dy * dy)
    if d == 0.0:
        return 0.0, 0.0, 0.0
    return d, dx / d, dy / d


@kernel()
def _constraints(
    px: float, py: float, i: int, pose: np.ndarray, radius: float, circles: np.ndarray,
    segments: np.ndarray, bounds: np.ndarray, reach: float, normals: np.ndarray,
    gaps: np.ndarray,
) -> int:  # fmt: skip
    """Fill ``normals``/``gaps`` with the constraints of robot ``i`` at (px, py), the other
    robots at ``pose``; return their count. Segments of a chunk whose bounding circle
    (``bounds``, :func:`chunk_bounds`) is surely more than ``reach`` away are left out."""
    m = 0
    for j in range(len(pose)):  # robots first: an obstacle's correction comes last, and wins
        if j != i:
            dx, dy = pose[j, 0] - px, pose[j, 1] - py
            d = math.sqrt(dx * dx + dy * dy)
            if d > 0.0:
                normals[m, 0], normals[m, 1], gaps[m] = dx / d, dy / d, d - 2.0 * radius
                m += 1
    for c in range(len(circles)):
        dx, dy = circles[c, 0] - px, circles[c, 1] - py
        d = math.sqrt(dx * dx + dy * dy)
        if d > 0.0:
            normals[m, 0], normals[m, 1], gaps[m] = dx / d, dy / d, d - circles[c, 2] - radius
            m += 1
    for k in range(len(bounds)):
        cx, cy, r = bounds[k, 0], bounds[k, 1], bounds[k, 2]
        far = r + radius + reach
        far += _SAFE * (1.0 + far + abs(cx) + abs(cy) + abs(px) + abs(py))
        if (cx - px) ** 2 + (cy - py) ** 2 > far * far:
            continue
        for s in range(k * CHUNK, min((k + 1) * CHUNK, len(segments))):
            d, nx, ny = _towards_segment(
                px, py, segments[s, 0], segments[s, 1], segments[s, 2], segments[s, 3]
            )
            if d > 0.0:
                normals[m, 0], normals[m, 1], gaps[m] = nx, ny, d - radius
                m += 1
    return m


@kernel()
def chunk_bounds(segments: np.ndarray) -> np.ndarray:
    """(ceil(S / CHUNK), 3) bounding circles [cx, cy, r] of each :data:`CHUNK` consecutive
    segments: the centre of their end points' box, the farthest end point's distance."""
    n = (len(segments) + CHUNK - 1) // CHUNK
    out = np.empty((n, 3))
    for k in range(n):
        chunk = segments[k * CHUNK : min((k + 1) * CHUNK, len(segments))]
        xs = np.concatenate((chunk[:, 0], chunk[:, 2]))
        ys = np.concatenate((chunk[:, 1], chunk[:, 3]))
        cx, cy = 0.5 * (xs.min() + xs.max()), 0.5 * (ys.min() + ys.max())
        out[k, 0], out[k, 1] = cx, cy
        out[k, 2] = np.sqrt(((xs - cx) ** 2 + (ys - cy) ** 2).max())
    return out


@kernel()
def resolve_contacts(
    pose: np.ndarray, moved: np.ndarray, radius: float, circles: np.ndarray,
    segments: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """Poses (N, 3) after the move from ``pose`` to ``moved`` with every contact resolved.

    ``circles`` (C, 3) [cx, cy, r] and ``segments`` (S, 4) [x1, y1, x2, y2] are the obstacles'
    surfaces (a polygon as its edges). The headings are ``moved``'s.
    """
    return _resolve(pose, moved, radius, circles, segments, chunk_bounds(segments))


@kernel()
def _resolve(
    pose: np.ndarray, moved: np.ndarray, radius: float, circles: np.ndarray,
    segments: np.ndarray, bounds: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """:func:`resolve_contacts` given the segments' :func:`chunk_bounds`."""
    n = len(pose)
    out = pose.copy()
    size = len(circles) + len(segments) + n
    normals, gaps = np.empty((size, 2)), np.empty(size)
    for i in range(n):
        px, py = pose[i, 0], pose[i, 1]
        move_x, move_y = moved[i, 0] - px, moved[i, 1] - py
        reach = math.sqrt(move_x * move_x + move_y * move_y)
        while True:  # once with the broad phase; again without if the move grew beyond reach
            m = _constraints(
                px, py, i, out, radius, circles, segments, bounds, reach, normals, gaps
            )
            dx, dy, touched, grew = move_x, move_y, False, False
            for _ in range(PASSES):  # the move against the constraints where it starts
                changed = False
                for k in range(m):
                    excess = dx * normals[k, 0] + dy * normals[k, 1] - gaps[k]
                    if excess > 0.0:
                        dx -= excess * normals[k, 0]
                        dy -= excess * normals[k, 1]
                        changed = touched = True
                        grew |= dx * dx + dy * dy > reach * reach
                if not changed or grew:
                    break
            if not grew:
                break
            reach = math.inf
        out[i, 2] = moved[i, 2]
        if touched:
            out[i, 0], out[i, 1] = px + dx, py + dy
        else:  # a free move is the unicycle's, bit for bit
            out[i, 0], out[i, 1] = moved[i, 0], moved[i, 1]
        _push_out(i, out, radius, circles, segments, bounds, normals, gaps)
    for _ in range(PASSES):  # a later robot's move can end against an earlier one: settle
        changed = False
        for i in range(n):
            changed |= _push_out(i, out, radius, circles, segments, bounds, normals, gaps)
        if not changed:
            break
    return out


@kernel()
def _push_out(
    i: int, out: np.ndarray, radius: float, circles: np.ndarray, segments: np.ndarray,
    bounds: np.ndarray, normals: np.ndarray, gaps: np.ndarray,
) -> bool:  # fmt: skip
    """Move robot ``i`` out of every overlap along the normals where it is (up to
    :data:`PASSES` passes, for a slide round a curve); whether it moved."""
    moved = False
    for _ in range(PASSES):
        px, py = out[i, 0], out[i, 1]
        m = _constraints(px, py, i, out, radius, circles, segments, bounds, 0.0, normals, gaps)
        changed = False
        for k in range(m):
            if gaps[k] < 0.0:
                out[i, 0] += gaps[k] * normals[k, 0]
                out[i, 1] += gaps[k] * normals[k, 1]
                changed = True
        if not changed:
            break
        moved = True
    return moved


@kernel()
def in_contact(pose: np.ndarray, clear: np.ndarray, radius: float) -> np.ndarray:
    """(N,) bool: the body is within :data:`CONTACT_GAP` of an obstacle (``clear`` is its
    clearance) or of another robot's body, or overlaps one."""
    n = len(pose)
    out = np.empty(n, dtype=np.bool_)
    for i in range(n):
        nearest = math.inf
        for j in range(n):
            if j != i:
                dx, dy = pose[i, 0] - pose[j, 0], pose[i, 1] - pose[j, 1]
                nearest = min(nearest, math.sqrt(dx * dx + dy * dy))
        out[i] = clear[i] < CONTACT_GAP or nearest < 2.0 * radius + CONTACT_GAP
    return out


@kernel()
def resolve_contacts_runs(
    pose: np.ndarray, moved: np.ndarray, radius: float, circles: np.ndarray,
    segments: np.ndarray, bounds: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """:func:`resolve_contacts` of each of R independent runs: poses (R, N, 3); ``bounds``
    is :func:`chunk_bounds` of ``segments`` (the world's, computed once: ``Shapes``)."""
    out = np.empty_like(pose)
    for r in range(len(pose)):
        out[r] = _resolve(pose[r], moved[r], radius, circles, segments, bounds)
    return out


@kernel()
def in_contact_runs(pose: np.ndarray, clear: np.ndarray, radius: float) -> np.ndarray:
    """:func:`in_contact` of each of R independent runs: (R, N) from poses (R, N, 3)."""
    out = np.empty(clear.shape, dtype=np.bool_)
    for r in range(len(pose)):
        out[r] = in_contact(pose[r], clear[r], radius)
    return out
