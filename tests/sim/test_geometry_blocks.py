"""Ray casting's and the signed distances' blocks change no bit: against the kernels
without them.

``reference`` is ``_ray_cast`` as it was before the edges were taken in blocks (every edge
on its own interval of two atan2 and a binary search; the beam order by a stable argsort),
``reference_distances`` the signed distance over every edge; both compiled the same way, so
their results must equal the kernels' bit for bit.
"""

from __future__ import annotations

import math

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from numba import njit

from fpfm_cli.config.outline import box_polygon
from fpfm_cli.sim.geometry import (
    _MARGIN,
    _MIN_CROSS,
    _TINY,
    TOUCH,
    TWO_PI,
    Shapes,
    distance_to_shapes,
    ray_cast,
)


@njit
def _test_beams(best, wrapped, order, cos_sin, known, angles, lo, width, coef, circle):  # type: ignore[no-untyped-def]
    n_beams = len(wrapped)
    start = lo - _MARGIN
    start -= math.floor(start * (1 / TWO_PI)) * TWO_PI
    stop = start + (width + 2 * _MARGIN)
    j = np.searchsorted(wrapped, start)
    for step in range(n_beams):
        m = j + step
        angle = wrapped[m - n_beams] + TWO_PI if m >= n_beams else wrapped[m]
        if angle > stop:
            break
        b = order[m % n_beams]
        if not known[b]:
            cos_sin[b, 0], cos_sin[b, 1] = math.cos(angles[b]), math.sin(angles[b])
            known[b] = True
        dx, dy = cos_sin[b, 0], cos_sin[b, 1]
        x = dx * coef[0] + dy * coef[1]
        y = dx * coef[2] + dy * coef[3]
        if circle:
            disc = coef[4] - y * y
            if x >= 0 and disc >= 0:
                best[b] = max(best[b], x + math.sqrt(disc))
        elif x >= 0 and y >= 0:
            best[b] = max(best[b], x + y)


@njit
def reference(o, angles, shared, extra, ab, length, n_plain, max_range):  # type: ignore[no-untyped-def]
    """The ray-casting kernel before its blocks."""
    n_rows, n_beams = angles.shape
    n_shared, n_edges = len(shared), length.size
    out = np.empty((n_rows, n_beams))
    best = np.empty(n_beams)
    cos_sin = np.empty((n_beams, 2))
    known = np.empty(n_beams, dtype=np.bool_)
    coef = np.empty(5)
    reach = max(1.0 / max_range if max_range > 0 else np.inf, _TINY)
    for i in range(n_rows):
        ox, oy = o[i, 0], o[i, 1]
        wrapped = angles[i] - np.floor(angles[i] * (1 / TWO_PI)) * TWO_PI
        order = np.argsort(wrapped, kind="mergesort")
        wrapped = wrapped[order]
        known[:] = False
        best[:] = 0.0
        inside = False
        for c in range(n_shared + extra.shape[1]):
            circle = shared[c] if c < n_shared else extra[i, c - n_shared]
            cx, cy, r = circle[0], circle[1], circle[2]
            if not r > 0:
                continue
            wx, wy = cx - ox, cy - oy
            dist = wx * wx
            dist += wy * wy
            dist = math.sqrt(dist)
            gap = dist - r
            inside |= gap <= TOUCH
            if not TOUCH < gap <= max_range:
                continue
            inv_q = 1.0 / (gap * (dist + r))
            coef[0], coef[1], coef[2], coef[3] = wx * inv_q, wy * inv_q, -wy * inv_q, wx * inv_q
            coef[4] = r * r * inv_q * inv_q
            half = math.asin(r / dist)
            lo = math.atan2(wy, wx) - half
            _test_beams(best, wrapped, order, cos_sin, known, angles[i], lo, 2 * half, coef, True)
        winding = 0
        for e in range(n_edges):
            ax, ay = ab[0, 0, e] - ox, ab[0, 1, e] - oy
            bx, by = ab[1, 0, e] - ox, ab[1, 1, e] - oy
            cross = ax * by
            cross -= ay * bx
            dot = ax * bx
            dot += ay * by
            inside |= abs(cross) <= TOUCH * length[e] and dot <= 0
            if e >= 2 * n_plain:
                direction = (1 if ab[0, 1, e] <= oy else 0) - (1 if ab[1, 1, e] <= oy else 0)
                side = 1 if cross > 0 else (-1 if cross < 0 else 0)
                winding += direction if side == direction else 0
            if not cross > _MIN_CROSS:
                continue
            bound = max_range + length[e]
            if max_range < np.inf and not ax * ax + ay * ay <= bound * bound:
                continue
            coef[0], coef[1] = ay * (-1.0 / cross), ax * (1.0 / cross)
            coef[2], coef[3] = by * (1.0 / cross), bx * (-1.0 / cross)
            lo, width = math.atan2(ay, ax), math.atan2(cross, dot)
            _test_beams(best, wrapped, order, cos_sin, known, angles[i], lo, width, coef, False)
        for b in range(n_beams):
            if inside or winding != 0:
                out[i, b] = 0.0
            else:
                out[i, b] = 1.0 / best[b] if best[b] >= reach else np.inf
    return out


@njit
def reference_distances(p, circles, ab, inv_len2, n_plain, poly_starts):  # type: ignore[no-untyped-def]
    """The signed-distance kernel before its blocks."""
    n_edges, n_poly = inv_len2.size, poly_starts.size
    out = np.empty(len(p))
    for i in range(len(p)):
        px, py = p[i, 0], p[i, 1]
        best = np.inf
        for c in range(len(circles)):
            dx, dy = px - circles[c, 0], py - circles[c, 1]
            best = min(best, math.sqrt(dx * dx + dy * dy) - circles[c, 2])
        for e in range(n_plain):
            best = min(best, _segment(px, py, ab, inv_len2, e))
        for k in range(n_poly):
            first = 2 * n_plain + poly_starts[k]
            last = 2 * n_plain + poly_starts[k + 1] if k + 1 < n_poly else n_edges
            winding, boundary = 0, np.inf
            for e in range(first, last):
                ax, ay, bx, by = ab[0, 0, e], ab[0, 1, e], ab[1, 0, e], ab[1, 1, e]
                cross = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
                direction = (1 if ay <= py else 0) - (1 if by <= py else 0)
                side = 1 if cross > 0 else (-1 if cross < 0 else 0)
                winding += direction if side == direction else 0
                boundary = min(boundary, _segment(px, py, ab, inv_len2, e))
            best = min(best, -boundary if winding != 0 else boundary)
        out[i] = best + 0.0
    return out


@njit
def _segment(px, py, ab, inv_len2, e):  # type: ignore[no-untyped-def]
    ax, ay = ab[0, 0, e], ab[0, 1, e]
    ex, ey = ab[1, 0, e] - ax, ab[1, 1, e] - ay
    wx, wy = px - ax, py - ay
    s = min(max((wx * ex + wy * ey) * inv_len2[e], 0.0), 1.0)
    dx, dy = wx - s * ex, wy - s * ey
    return math.sqrt(dx * dx + dy * dy)


def post(x: float, y: float, r: float, k: int) -> np.ndarray:
    a = np.arange(k) * (2 * np.pi / k)
    return np.column_stack([x + r * np.cos(a), y + r * np.sin(a)])


ORIGIN = np.zeros(2)


def scene(rng: np.random.Generator, at: np.ndarray = ORIGIN) -> Shapes:
    """Posts of up to 200 edges (several blocks each), boxes, plain walls and circles, around
    ``at`` (a map frame far from the origin rounds every coordinate more coarsely)."""
    polygons = [
        post(*(at + rng.uniform(-3, 3, 2)), rng.uniform(0.02, 0.4), int(rng.integers(3, 200)))
        for _ in range(rng.integers(0, 6))
    ]
    polygons += [
        box_polygon(at + rng.uniform(-3, 3, 2), rng.uniform(0.05, 2, 2), rng.uniform(-1, 1))
        for _ in range(rng.integers(0, 4))
    ]
    walls = np.tile(at, 2) + rng.uniform(-4, 4, (int(rng.integers(0, 40)), 4))
    circles = np.column_stack([at + rng.uniform(-3, 3, (3, 2)), rng.uniform(0.05, 0.3, 3)])
    return Shapes.build(circles[: rng.integers(0, 4)], walls, polygons)


def check(shapes: Shapes, o: np.ndarray, angles: np.ndarray, extra: np.ndarray, reach: float):  # type: ignore[no-untyped-def]
    rays = shapes._rays
    want = reference(o, angles, shapes.circles, extra, rays.ab, rays.length, rays.n_plain, reach)
    got = ray_cast(o, angles, shapes, extra, reach)
    assert got.tobytes() == want.tobytes()
    return got


@settings(max_examples=200, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    beams=st.sampled_from([1, 7, 90, 360, 1000]),
    reach=st.sampled_from([0.0, 0.5, 3.56, 20.0, math.inf]),
    far=st.sampled_from([0.0, 0.0, 5e5, 5e6, 1e8]),  # UTM-like map frames, and beyond
)
def test_blocks_give_the_unblocked_kernels_bits(
    seed: int, beams: int, reach: float, far: float
) -> None:
    # LiDAR rows (a sorted list rotated by the heading), and some shuffled rows
    rng = np.random.default_rng(seed)
    at = np.array([far, -0.7 * far])
    shapes = scene(rng, at)
    n = 12
    o = at + rng.uniform(-3.5, 3.5, (n, 2))
    angles = rng.uniform(-50, 50, (n, 1)) + np.arange(beams) * (2 * np.pi / beams)
    angles[n // 2 :] = rng.permuted(angles[n // 2 :], axis=1)
    extra = np.concatenate(
        [at + rng.uniform(-3, 3, (n, 2, 2)), rng.uniform(-0.1, 0.2, (n, 2, 1))], 2
    )
    check(shapes, o, angles, extra, reach)


def test_a_small_wall_seen_from_close_by_far_from_the_origin() -> None:
    # a 0.2 mm wall 1 m away at x = 1e8 m: the block's shared beams must hold the one beam
    # the wall's own interval holds, although every coordinate rounds to ~1.5e-8 m there
    x, ulp = 1e8, np.spacing(1e8)
    end = x + 13421 * ulp
    shapes = Shapes.build(segments=[(x, 5.0, end, 5.0)])
    o = np.array([[x + 6710 * ulp, 4.0]])
    angles = np.array([[math.atan2(1.0, end - o[0, 0]) + 1e-12]])
    got = check(shapes, o, angles, np.zeros((1, 0, 3)), math.inf)
    assert np.isfinite(got).all()


def test_origins_on_edges_vertices_and_centres_match_too() -> None:
    # the near-degenerate places: a vertex, the middle of an edge, a polygon's centre, just
    # outside a block's bounding circle, grazing rays along edges
    rng = np.random.default_rng(7)
    ring = post(0.0, 0.0, 0.3, 128)
    shapes = Shapes.build(
        segments=[(-2, 1, 2, 1)], polygons=[ring, box_polygon((1.5, 0), (0.4, 0.4))]
    )
    mids = 0.5 * (ring + np.roll(ring, -1, axis=0))
    edge = [[0, 0], [0.3 + 1e-9, 0], [0.3 + 1e-6, 0], [1.3, 0.2]]
    at_reach = [[0, -3.8 + 1e-9], [0, -3.8 - 1e-9], [0, 3.8 - 1e-6]]  # the post 3.5 m away
    o = np.vstack([ring[:8], mids[:8], edge, at_reach])
    angles = np.arange(360) * (2 * np.pi / 360) + rng.uniform(-1, 1, (len(o), 1))
    angles[-3:] = np.arange(360) * (2 * np.pi / 360)  # beams 90 and 270 point at the post
    for reach in (0.1, 3.5, math.inf):
        got = check(shapes, o, angles, np.zeros((len(o), 0, 3)), reach)
        assert (got[:16] == 0).all()  # on the surface
    assert got[-3, 90] < 3.5 and got[-1, 270] < 3.5  # hits just within reach


@settings(max_examples=200, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_distance_blocks_give_the_unblocked_kernels_bits(seed: int) -> None:
    # points anywhere, on vertices and edges' midpoints, inside polygons
    rng = np.random.default_rng(seed)
    shapes = scene(rng)
    rays = shapes._rays
    points = [rng.uniform(-4, 4, (40, 2))]
    for ring in shapes.polygons:
        points += [ring, 0.5 * (ring + np.roll(ring, 1, axis=0)), ring.mean(axis=0)[None]]
    p = np.vstack(points)
    want = reference_distances(
        p, shapes.circles, rays.ab, rays.inv_len2, rays.n_plain, rays.poly_starts
    )
    assert distance_to_shapes(p, shapes).tobytes() == want.tobytes()
