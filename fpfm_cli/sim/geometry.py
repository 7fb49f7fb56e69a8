"""2D obstacle shapes, ray casting and signed distances (compiled with numba).

Ray casting and distances are numba kernels looping over origins, shapes and beams; shapes
are plain arrays prepared once per :class:`Shapes`. For each (origin, shape) pair that can be
hit (within range and, for an edge, facing the origin), only the beams inside the interval of
angles the shape covers as seen from the origin (found by a binary search in the origin's
sorted beam angles) are tested exactly, and each beam keeps its nearest hit (largest inverse
distance). The cost grows with the number of candidates, not with beams × shapes, so many
robots in a big world stay cheap.

Conventions:

- Shapes are closed. An origin inside a circle or polygon, or within ``TOUCH`` m of a circle,
  a polygon edge or a segment (between its end points), hits at distance 0 on every ray.
- A ray tangent to a circle hits at the tangent point; a ray through a segment's end point hits
  at that end point.
- A ray running exactly along a zero-thickness segment does not hit it (it has no
  cross-section); a ray along a polygon edge meets the polygon at the neighbouring edge.
- The exact test of a candidate only uses products and sums of coordinates, never angles, so
  results do not depend on how the candidates were found. Near-degenerate cases (grazing a
  vertex to within rounding) are decided by the sign of a rounded cross product:
  deterministic, but either way.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from fpfm_cli.kernels import kernel

TWO_PI = 2.0 * np.pi
# The constants below are compiled into the kernels: change them in the source, not at run time.
TOUCH = 1e-12  # [m] an origin this close to a surface counts as touching it
_MARGIN = 1e-9  # [rad] widening of the candidate intervals; the exact test decides


def _as_rows(values: ArrayLike, width: int, name: str) -> np.ndarray:
    """``values`` as a read-only float64 (n, width) array; an empty input gives (0, width)."""
    array = np.array(values, dtype=np.float64)
    if array.size == 0:
        array = array.reshape(0, width)
    if array.ndim != 2 or array.shape[1] != width:
        raise ValueError(f"{name}: expected shape (n, {width}), found {array.shape}")
    if not np.isfinite(array).all():
        raise ValueError(f"{name}: values must be finite")
    array.setflags(write=False)
    return array


def _signed_area(vertices: np.ndarray) -> float:
    """Shoelace area: positive for counter-clockwise vertices (an exact sum: no BLAS)."""
    x, y = vertices[:, 0], vertices[:, 1]
    return 0.5 * math.fsum((x * np.roll(y, -1) - y * np.roll(x, -1)).tolist())


def _polygon_edges(vertices: np.ndarray) -> np.ndarray:
    """(K, 4) edges [x1, y1, x2, y2] from each vertex to the next, closing the ring."""
    return np.hstack([vertices, np.roll(vertices, -1, axis=0)])


@dataclass(frozen=True, eq=False)
class Shapes:
    """Static obstacles: circles, zero-thickness segments and solid polygons.

    ``segments`` holds every edge a ray can hit: the plain segments first, then the edges of
    each polygon in order (vertex k to vertex k+1). :meth:`build` assembles it.
    """

    circles: np.ndarray  # (C, 3) rows [cx, cy, r], r > 0
    segments: np.ndarray  # (S, 4) rows [x1, y1, x2, y2]
    polygons: tuple[np.ndarray, ...] = ()  # each (K, 2) vertices of a simple polygon
    _rays: _RayData = field(init=False, repr=False)

    def __post_init__(self) -> None:
        circles = _as_rows(self.circles, 3, "circles")
        if (circles[:, 2] <= 0).any():
            raise ValueError("circles: radii must be positive")
        polygons = tuple(_as_rows(p, 2, "polygon") for p in self.polygons)
        if any(len(p) < 3 for p in polygons):
            raise ValueError("polygon: expected at least 3 vertices")
        segments = _as_rows(self.segments, 4, "segments")
        edges = [_polygon_edges(p) for p in polygons]
        n_edges = sum(len(e) for e in edges)
        if n_edges > len(segments) or (
            edges and not np.array_equal(segments[len(segments) - n_edges :], np.vstack(edges))
        ):
            raise ValueError("segments must end with the polygons' edges (use Shapes.build)")
        object.__setattr__(self, "circles", circles)
        object.__setattr__(self, "segments", segments)
        object.__setattr__(self, "polygons", polygons)
        object.__setattr__(self, "_rays", _RayData.prepare(segments, polygons))

    @classmethod
    def build(
        cls,
        circles: ArrayLike = (),
        segments: ArrayLike = (),
        polygons: Iterable[ArrayLike] = (),
    ) -> Shapes:
        """Shapes from circles [cx, cy, r], plain segments [x1, y1, x2, y2] and polygons (K, 2)."""
        rings = tuple(_as_rows(p, 2, "polygon") for p in polygons)
        plain = _as_rows(segments, 4, "segments")
        edges = [_polygon_edges(p) for p in rings if len(p) >= 3]
        return cls(_as_rows(circles, 3, "circles"), np.vstack([plain, *edges]), rings)

    @property
    def plain_segments(self) -> np.ndarray:
        """(S0, 4) the zero-thickness walls, without the polygon edges (for drawing)."""
        return self.segments[: self._rays.n_plain]


@dataclass(frozen=True)
class _RayData:
    """Edge arrays precomputed once per :class:`Shapes`.

    The edges a ray can hit are one-sided: a ray hits edge a→b only coming from its left, where
    the origin sees a→b turn counter-clockwise. Plain segments are stored both ways round;
    polygon edges run clockwise, so their left is the polygon's outside.
    """

    ab: np.ndarray  # (2, 2, E) [a, b] × [x, y]: plain, plain reversed, polygon edges
    length: np.ndarray  # (E,)
    inv_len2: np.ndarray  # (E,) 1 / length², 0 for a zero-length edge
    n_plain: int
    poly_starts: np.ndarray  # (P,) first edge of each polygon, counted from edge 2 n_plain

    @classmethod
    def prepare(cls, segments: np.ndarray, polygons: tuple[np.ndarray, ...]) -> _RayData:
        sizes = [len(p) for p in polygons]
        n_plain = len(segments) - sum(sizes)
        plain = segments[:n_plain]
        blocks = [plain, plain[:, [2, 3, 0, 1]]]
        start = n_plain
        for vertices, size in zip(polygons, sizes, strict=True):
            edges = segments[start : start + size]
            blocks.append(edges[:, [2, 3, 0, 1]] if _signed_area(vertices) > 0 else edges)
            start += size
        ab = np.ascontiguousarray(np.vstack(blocks).T.reshape(2, 2, -1))
        len2 = ((ab[1] - ab[0]) ** 2).sum(axis=0)
        inv_len2 = np.divide(1.0, len2, out=np.zeros_like(len2), where=len2 > 0)
        poly_starts = np.cumsum([0, *sizes[:-1]], dtype=np.intp)[: len(sizes)]
        return cls(ab, np.sqrt(len2), inv_len2, n_plain, poly_starts)


# ---------------------------------------------------------------------------------------------
# Polygon helpers


def polygon_is_simple(vertices: ArrayLike) -> bool:
    """True for ≥ 3 distinct finite vertices enclosing a nonzero area without self-intersection."""
    v = np.asarray(vertices, dtype=np.float64)
    if v.ndim != 2 or v.shape[1] != 2 or len(v) < 3 or not np.isfinite(v).all():
        return False
    if len(np.unique(v, axis=0)) < len(v) or _signed_area(v) == 0:
        return False
    k = len(v)
    a, e = v, np.roll(v, -1, axis=0) - v
    i, j = np.triu_indices(k, 1)
    adjacent = (j == i + 1) | ((i == 0) & (j == k - 1))
    # Adjacent edges share a vertex; they only overlap if the ring doubles back on itself.
    first, second = np.where(j == i + 1, i, j), np.where(j == i + 1, j, i)
    u, w = e[first], e[second]
    backtrack = (_cross(u, w) == 0) & ((u * w).sum(axis=1) < 0)
    crossing = _segments_intersect(a[i], e[i], a[j], e[j])
    return not np.any(np.where(adjacent, backtrack, crossing))


def _cross(u: np.ndarray, w: np.ndarray) -> np.ndarray:
    return u[..., 0] * w[..., 1] - u[..., 1] * w[..., 0]


def _segments_intersect(p: np.ndarray, r: np.ndarray, q: np.ndarray, s: np.ndarray) -> np.ndarray:
    """Whether closed segments p→p+r and q→q+s share a point (rows of (n, 2) arrays)."""
    o1, o2 = np.sign(_cross(r, q - p)), np.sign(_cross(r, q + s - p))
    o3, o4 = np.sign(_cross(s, p - q)), np.sign(_cross(s, p + r - q))
    collinear = (o1 == 0) & (o2 == 0) & (o3 == 0) & (o4 == 0)
    lo1, hi1 = np.minimum(p, p + r), np.maximum(p, p + r)
    lo2, hi2 = np.minimum(q, q + s), np.maximum(q, q + s)
    overlap = np.all((lo1 <= hi2) & (lo2 <= hi1), axis=1)
    return np.where(collinear, overlap, (o1 * o2 <= 0) & (o3 * o4 <= 0))


# ---------------------------------------------------------------------------------------------
# Distances


@kernel(inline="always")
def _segment_distance(px: float, py: float, ab: np.ndarray, inv_len2: np.ndarray, e: int) -> float:
    """Distance from (px, py) to edge ``e``."""
    ax, ay = ab[0, 0, e], ab[0, 1, e]
    ex, ey = ab[1, 0, e] - ax, ab[1, 1, e] - ay
    wx, wy = px - ax, py - ay
    s = min(max((wx * ex + wy * ey) * inv_len2[e], 0.0), 1.0)
    dx, dy = wx - s * ex, wy - s * ey
    return math.sqrt(dx * dx + dy * dy)


@kernel(inline="always")
def _winding(ab: np.ndarray, e: int, py: float, cross: float) -> int:
    """Winding-number contribution of polygon edge ``e`` (Sunday's crossing test).

    ``cross`` is (b − a) × (p − a): > 0 when p is left of the edge. An upward edge with p on
    its left counts +1, a downward edge with p on its right −1.
    """
    direction = (1 if ab[0, 1, e] <= py else 0) - (1 if ab[1, 1, e] <= py else 0)
    side = 1 if cross > 0 else (-1 if cross < 0 else 0)
    return direction if side == direction else 0


@kernel("(f8[:, :], f8[:, :], f8[:, :, :], f8[:], i8, i8[:])")
def _distances(
    p: np.ndarray, circles: np.ndarray, ab: np.ndarray, inv_len2: np.ndarray, n_plain: int,
    poly_starts: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """:func:`distance_to_shapes` on the shapes' arrays (see :class:`_RayData`)."""
    n_edges, n_poly = inv_len2.size, poly_starts.size
    out = np.empty(len(p))
    for i in range(len(p)):
        px, py = p[i, 0], p[i, 1]
        best = np.inf
        for c in range(len(circles)):
            dx, dy = px - circles[c, 0], py - circles[c, 1]
            best = min(best, math.sqrt(dx * dx + dy * dy) - circles[c, 2])
        for e in range(n_plain):
            best = min(best, _segment_distance(px, py, ab, inv_len2, e))
        for k in range(n_poly):
            first = 2 * n_plain + poly_starts[k]
            last = 2 * n_plain + poly_starts[k + 1] if k + 1 < n_poly else n_edges
            winding, boundary = 0, np.inf
            for e in range(first, last):
                ax, ay, bx, by = ab[0, 0, e], ab[0, 1, e], ab[1, 0, e], ab[1, 1, e]
                winding += _winding(ab, e, py, (bx - ax) * (py - ay) - (by - ay) * (px - ax))
                boundary = min(boundary, _segment_distance(px, py, ab, inv_len2, e))
            best = min(best, -boundary if winding != 0 else boundary)
        out[i] = best + 0.0  # turns -0.0 into 0.0
    return out


def distance_to_shapes(points: ArrayLike, shapes: Shapes) -> np.ndarray:
    """(P,) signed distance from each point to the nearest obstacle surface.

    Negative inside a circle or polygon (minus the distance to that shape's boundary), 0 on a
    surface, +inf when there are no shapes. With overlapping shapes it is the smallest of the
    per-shape signed distances.
    """
    p = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 2)
    rays = shapes._rays
    return _distances(p, shapes.circles, rays.ab, rays.inv_len2, rays.n_plain, rays.poly_starts)


# ---------------------------------------------------------------------------------------------
# Ray casting
#
# Each ray of direction d is tested against a pair's coefficients u, v (prescaled so that the
# hit test and the inverse hit distance need no division per candidate):
#   edge a→b (a, b relative to the origin, n = a × b > 0):  x = d·u = (a × d) / n,
#       y = d·v = (d × b) / n; hit when x >= 0 and y >= 0, at 1 / (x + y).
#   circle (centre w relative to the origin, q = |w|² − r² > 0):  x = d·w / q,
#       y = (d × w) / q; hit when x >= 0 and (r/q)² − y² >= 0, at 1 / (x + sqrt((r/q)² − y²))
#       (the near root q / (d·w + sqrt(…)) of the quadratic, free of cancellation).
# A pair's inverse distance is 0 when it misses, so the nearest hit is the largest. Only the
# beams inside the angular interval a pair covers (widened by _MARGIN) are tested.

_MIN_CROSS = 1e-200  # an edge seen under a smaller a × b can only be grazed
_TINY = 5e-324  # the smallest positive float


@kernel(inline="always")
def _test_beams(
    best: np.ndarray, wrapped: np.ndarray, order: np.ndarray, cos_sin: np.ndarray,
    known: np.ndarray, angles: np.ndarray, lo: float, width: float, coef: np.ndarray,
    circle: bool,
) -> None:  # fmt: skip
    """Raise ``best`` (B,) to the pair's inverse hit distance on the beams in [lo, lo + width].

    A beam's direction ``cos_sin[b]`` (of ``angles[b]``) is computed when it is first tested
    (``known[b]``): beams no shape covers cost no cos/sin."""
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


@kernel("(f8[:],)")
def angle_order(wrapped: np.ndarray) -> np.ndarray:
    """The order that sorts ``wrapped`` (as a stable argsort would). A LiDAR's wrapped beam
    angles are one rotation of a strictly increasing list, found in O(B); any other row
    (ties, several descents) is sorted."""
    n, start = len(wrapped), 0
    for b in range(1, n):
        if wrapped[b] == wrapped[b - 1] or (wrapped[b] < wrapped[b - 1] and start != 0):
            return np.argsort(wrapped, kind="mergesort")
        if wrapped[b] < wrapped[b - 1]:
            start = b
    if start != 0 and not wrapped[n - 1] < wrapped[0]:
        return np.argsort(wrapped, kind="mergesort")
    return (np.arange(n) + start) % n


@kernel("(f8[:, :], f8[:, :], f8[:, :], f8[:, :, :], f8[:, :, :], f8[:], i8, f8)")
def _ray_cast(
    o: np.ndarray, angles: np.ndarray, shared: np.ndarray, extra: np.ndarray, ab: np.ndarray,
    length: np.ndarray, n_plain: int, max_range: float,
) -> np.ndarray:  # fmt: skip
    """:func:`ray_cast` on the shapes' arrays: per origin, order its beams by angle
    (:func:`angle_order`), then test each circle (shared, then its own extra ones) and each
    facing edge on its interval."""
    n_rows, n_beams = angles.shape
    n_shared, n_edges = len(shared), length.size
    out = np.empty((n_rows, n_beams))
    best = np.empty(n_beams)
    cos_sin = np.empty((n_beams, 2))
    known = np.empty(n_beams, dtype=np.bool_)
    coef = np.empty(5)
    reach = max(1.0 / max_range if max_range > 0 else np.inf, _TINY)  # hit <=> inverse >= reach
    for i in range(n_rows):
        ox, oy = o[i, 0], o[i, 1]
        wrapped = angles[i] - np.floor(angles[i] * (1 / TWO_PI)) * TWO_PI
        order = angle_order(wrapped)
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
            inv_q = 1.0 / (gap * (dist + r))  # 1 / (|w|² − r²), > 0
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
            cross -= ay * bx  # (a − o) × (b − o) = (b − a) × (o − a)
            dot = ax * bx
            dot += ay * by
            inside |= abs(cross) <= TOUCH * length[e] and dot <= 0
            if e >= 2 * n_plain:
                winding += _winding(ab, e, oy, cross)
            if not cross > _MIN_CROSS:
                continue
            bound = max_range + length[e]  # cheap bound: |a − o| <= max_range + length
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


def ray_cast(
    origins: ArrayLike,
    angles: ArrayLike,
    shapes: Shapes,
    extra_circles: ArrayLike | None = None,
    max_range: float = np.inf,
) -> np.ndarray:
    """(R, B) distance along each ray to the first hit, +inf when nothing is hit within max_range.

    ``origins`` (R, 2); ``angles`` (R, B) world-frame ray directions [rad]; ``extra_circles``
    (R, K, 3) per-origin circles [cx, cy, r] (e.g. the other robots), rows with r <= 0 ignored.
    An origin inside or touching a shape gets 0 on every ray (see the module notes).
    """
    o = np.ascontiguousarray(origins, dtype=np.float64)
    angles = np.ascontiguousarray(angles, dtype=np.float64)
    if o.ndim != 2 or o.shape[1] != 2 or angles.ndim != 2 or len(angles) != len(o):
        raise ValueError(f"expected origins (R, 2), angles (R, B); found {o.shape}, {angles.shape}")
    if not max_range >= 0:
        raise ValueError(f"max_range must be >= 0, found {max_range}")
    if extra_circles is None:
        extra = np.zeros((len(o), 0, 3))
    else:
        extra = np.ascontiguousarray(extra_circles, dtype=np.float64)
        if extra.ndim != 3 or extra.shape[0] != len(o) or extra.shape[2] != 3:
            raise ValueError(f"extra_circles: expected shape (R, K, 3), found {extra.shape}")
    rays = shapes._rays
    return _ray_cast(
        o, angles, shapes.circles, extra, rays.ab, rays.length, rays.n_plain, float(max_range)
    )
