"""2D obstacle shapes, ray casting and signed distances, vectorised with numpy.

Ray casting never loops over beams or shapes in Python. Each (origin, shape) pair that can be
hit (within range and, for an edge, facing the origin) becomes the interval of angles it covers
as seen from that origin; one ``searchsorted`` over the sorted beam angles finds the beams inside
each interval, only those (beam, shape) candidates are tested exactly, and ``np.maximum.at``
keeps the nearest hit (largest inverse distance) of each beam. The cost grows with the number
of candidates, not with beams × shapes, so many robots in a big world stay cheap.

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

import functools
from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import NamedTuple

import numpy as np
from numpy.typing import ArrayLike

TWO_PI = 2.0 * np.pi
TOUCH = 1e-12  # [m] an origin this close to a surface counts as touching it
_MARGIN = 1e-9  # [rad] widening of the candidate intervals; the exact test decides
_ROW_STRIDE = 8.0 * np.pi  # key offset between origins in the sorted beam table
_COPIES = np.array([[-TWO_PI], [0.0], [TWO_PI]])  # the beam angles, three turns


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
    """Shoelace area: positive for counter-clockwise vertices."""
    x, y = vertices[:, 0], vertices[:, 1]
    return 0.5 * float(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1)))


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
        polygons = tuple(_as_rows(p, 2, "polygon") for p in polygons)
        plain = _as_rows(segments, 4, "segments")
        edges = [_polygon_edges(p) for p in polygons if len(p) >= 3]
        return cls(_as_rows(circles, 3, "circles"), np.vstack([plain, *edges]), polygons)

    @classmethod
    def empty(cls) -> Shapes:
        """No obstacles at all."""
        return cls.build()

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
    poly_starts: np.ndarray  # (P,) first edge of each polygon, counted from ``poly``

    @property
    def poly(self) -> slice:
        """The polygon edges."""
        return slice(2 * self.n_plain, None)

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


def box_polygon(center: ArrayLike, size: ArrayLike, angle: float = 0.0) -> np.ndarray:
    """(4, 2) counter-clockwise corners of a ``size`` = (width, height) box rotated by ``angle``."""
    cx, cy = np.asarray(center, dtype=np.float64)
    width, height = np.asarray(size, dtype=np.float64)
    if not (width > 0 and height > 0):
        raise ValueError(f"box size must be positive, found {(width, height)}")
    corners = np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]]) * (0.5 * width, 0.5 * height)
    c, s = np.cos(angle), np.sin(angle)
    return corners @ np.array([[c, s], [-s, c]]) + (cx, cy)


def wall_polygon(start: ArrayLike, end: ArrayLike, thickness: float) -> np.ndarray:
    """(4, 2) counter-clockwise rectangle of ``thickness`` centred on the segment start→end."""
    p, q = np.asarray(start, dtype=np.float64), np.asarray(end, dtype=np.float64)
    along = q - p
    length = float(np.hypot(*along))
    if length == 0 or not thickness > 0:
        raise ValueError("a wall needs distinct end points and a positive thickness")
    normal = np.array([-along[1], along[0]]) * (0.5 * thickness / length)
    return np.array([p - normal, q - normal, q + normal, p + normal])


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
    backtrack = (_cross(u, w) == 0) & (np.einsum("ij,ij->i", u, w) < 0)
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


def _segment_distance(px: np.ndarray, py: np.ndarray, rays: _RayData, edges: slice) -> np.ndarray:
    """(P, E) distance from points (px, py as (P, 1) columns) to the edges ``edges``."""
    (ax, ay), (bx, by) = rays.ab[..., edges]
    ex, ey = bx - ax, by - ay
    wx, wy = px - ax, py - ay
    s = np.minimum(np.maximum((wx * ex + wy * ey) * rays.inv_len2[edges], 0.0), 1.0)
    dx, dy = wx - s * ex, wy - s * ey
    return np.sqrt(dx * dx + dy * dy)


def _winding(py: np.ndarray, cross: np.ndarray, rays: _RayData) -> np.ndarray:
    """(P, E) winding-number contribution of each polygon edge (Sunday's crossing test).

    ``cross`` is (b − a) × (p − a) for the polygon edges: > 0 when p is left of the edge.
    An upward edge with p on its left counts +1, a downward edge with p on its right −1.
    """
    poly = rays.poly
    direction = np.subtract(rays.ab[0, 1, poly] <= py, rays.ab[1, 1, poly] <= py, dtype=np.int8)
    return direction * (np.sign(cross) == direction)


def distance_to_shapes(points: ArrayLike, shapes: Shapes) -> np.ndarray:
    """(P,) signed distance from each point to the nearest obstacle surface.

    Negative inside a circle or polygon (minus the distance to that shape's boundary), 0 on a
    surface, +inf when there are no shapes. With overlapping shapes it is the smallest of the
    per-shape signed distances.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    px, py = p[:, :1], p[:, 1:]
    best = np.full(len(p), np.inf)
    c = shapes.circles
    if len(c):
        to_circle = np.sqrt((px - c[:, 0]) ** 2 + (py - c[:, 1]) ** 2) - c[:, 2]
        best = np.minimum(best, to_circle.min(axis=1))
    rays = shapes._rays
    if rays.n_plain:
        plain = _segment_distance(px, py, rays, slice(rays.n_plain))
        best = np.minimum(best, plain.min(axis=1))
    if shapes.polygons:
        (ax, ay), (bx, by) = rays.ab[..., rays.poly]
        cross = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
        winding = np.add.reduceat(_winding(py, cross, rays), rays.poly_starts, axis=1, dtype=int)
        boundary = _segment_distance(px, py, rays, rays.poly)
        boundary = np.minimum.reduceat(boundary, rays.poly_starts, axis=1)
        best = np.minimum(best, np.where(winding != 0, -boundary, boundary).min(axis=1))
    return best + 0.0  # turns -0.0 into 0.0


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
# A pair's inverse distance is 0 when it misses, so the nearest hit is the largest.

_UV = [1, 0, 3, 2, 0]  # u = (−ay, ax), v = (by, −bx), and a zero row
_UV_SIGN = np.array([[-1.0], [1.0], [1.0], [-1.0], [0.0]])
_MIN_CROSS = 1e-200  # an edge seen under a smaller a × b can only be grazed
_TINY = 5e-324  # the smallest positive float


@functools.lru_cache(maxsize=16)
def _table_offsets(n_rows: int, n_beams: int) -> tuple[np.ndarray, np.ndarray]:
    """(R, 1) flat index of each origin's first beam; (R, 3, 1) key offsets of its table."""
    row = np.arange(n_rows)[:, None]
    row_start, key_offset = n_beams * row, _ROW_STRIDE * row[:, None] + _COPIES
    row_start.setflags(write=False)
    key_offset.setflags(write=False)
    return row_start, key_offset


class _Beams(NamedTuple):
    """The rays of one call: directions and, per origin, a sorted table of their angles."""

    direction: np.ndarray  # (2, R*B) cos, sin
    keys: np.ndarray  # (R*3B,) per origin: angles in [0, 2π] − 2π, + 0, + 2π; + origin * stride
    index: np.ndarray  # (R*3B,) flat beam index of each key

    @classmethod
    def from_angles(cls, angles: np.ndarray) -> _Beams:
        row_start, key_offset = _table_offsets(*angles.shape)
        wrapped = angles - np.floor(angles * (1 / TWO_PI)) * TWO_PI
        flat = wrapped.argsort(axis=1, kind="stable")
        flat += row_start
        keys = wrapped.take(flat)[:, None, :] + key_offset
        direction = np.empty((2, *angles.shape))
        np.cos(angles, out=direction[0])
        np.sin(angles, out=direction[1])
        index = flat[:, None, :].repeat(3, axis=1)
        return cls(direction.reshape(2, -1), keys.ravel(), index.ravel())

    def within(self, row: np.ndarray, lo: np.ndarray, width: np.ndarray) -> tuple[np.ndarray, ...]:
        """(count, beam): how many beams of origin ``row`` are in [lo, lo + width] (lo >= −2π,
        lo + width <= 4π), and which, pair after pair. Widened a little: they are candidates."""
        start_key = lo + (_ROW_STRIDE * row - _MARGIN)
        start = self.keys.searchsorted(start_key, side="left")
        count = self.keys.searchsorted(start_key + (width + 2 * _MARGIN), side="right") - start
        first = (start - count.cumsum() + count).repeat(count)
        return count, self.index[np.arange(len(first)) + first]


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
    o = np.asarray(origins, dtype=np.float64)
    angles = np.asarray(angles, dtype=np.float64)
    if o.ndim != 2 or o.shape[1] != 2 or angles.ndim != 2 or len(angles) != len(o):
        raise ValueError(f"expected origins (R, 2), angles (R, B); found {o.shape}, {angles.shape}")
    if not max_range >= 0:
        raise ValueError(f"max_range must be >= 0, found {max_range}")
    in_circle, row_c, lo_c, width_c, uv_c = _circle_pairs(
        o, shapes.circles, extra_circles, max_range
    )
    in_polygon, row_s, lo_s, width_s, uv_s = _edge_pairs(o, shapes._rays, max_range)
    beams = _Beams.from_angles(angles)
    count, beam = beams.within(
        np.concatenate([row_c, row_s]),
        np.concatenate([lo_c, lo_s]),
        np.concatenate([width_c, width_s]),
    )
    inverse = _inverse_hits(beams, count, beam, np.concatenate([uv_c, uv_s], axis=1), len(row_c))
    inverse = inverse.reshape(angles.shape)
    reach = max(1.0 / max_range if max_range > 0 else np.inf, _TINY)  # hit <=> inverse >= reach
    ranges = np.divide(1.0, inverse, out=np.full(angles.shape, np.inf), where=inverse >= reach)
    ranges[in_circle | in_polygon] = 0.0
    return ranges


def _circle_pairs(
    o: np.ndarray, shared: np.ndarray, extra: np.ndarray | None, max_range: float
) -> tuple[np.ndarray, ...]:
    """Origins inside (or touching) a circle; the (origin, circle) pairs that may be hit.

    Returns inside (R,), and per pair: origin row, start angle and width of the angles the
    circle covers, and the test coefficients (5, P): u, v and (r/q)².
    """
    n_shared = len(shared)
    if extra is not None:
        extra = np.asarray(extra, dtype=np.float64)
        if extra.ndim != 3 or extra.shape[0] != len(o) or extra.shape[2] != 3:
            raise ValueError(f"extra_circles: expected shape (R, K, 3), found {extra.shape}")
    n_extra = 0 if extra is None else extra.shape[1]
    pairs = np.empty((4, len(o), n_shared + n_extra))  # wx, wy, r, |w| per (origin, circle)
    np.subtract(shared.T[:2, None, :], o.T[:, :, None], out=pairs[:2, :, :n_shared])
    pairs[2, :, :n_shared] = shared[:, 2]
    if n_extra:
        np.subtract(extra.transpose(2, 0, 1)[:2], o.T[:, :, None], out=pairs[:2, :, n_shared:])
        pairs[2, :, n_shared:] = extra[..., 2]
    wx, wy, r, dist = pairs
    np.multiply(wx, wx, out=dist)
    dist += wy * wy
    np.sqrt(dist, out=dist)
    gap = np.where(r > 0, dist - r, np.nan)  # NaN: no circle, fails every comparison
    inside = (gap <= TOUCH).any(axis=1)
    pick = ((gap > TOUCH) & (gap <= max_range)).ravel().nonzero()[0]
    (wx, wy, r, dist), gap = pairs.reshape(4, -1).take(pick, axis=1), gap.take(pick)
    half = np.arcsin(r / dist)
    inv_q = 1.0 / (gap * (dist + r))  # 1 / (|w|² − r²), > 0
    coef = np.array((wx, wy, -wy, wx, r * r * inv_q)) * inv_q
    lo = np.arctan2(wy, wx) - half
    return inside, pick // pairs.shape[2], lo, 2.0 * half, coef


def _edge_pairs(o: np.ndarray, rays: _RayData, max_range: float) -> tuple[np.ndarray, ...]:
    """Origins touching an edge or inside a polygon; the (origin, edge) pairs that may be hit.

    Returns inside (R,), and per pair: origin row, start angle and width of the angles the
    edge covers (from a counter-clockwise to b), and the test coefficients (5, P): u, v, 0.
    """
    pairs = np.empty((6, len(o), rays.length.size))  # a − o, b − o, cross, dot
    np.subtract(
        rays.ab[:, :, None, :], o.T[:, :, None], out=pairs[:4].reshape(2, 2, *pairs.shape[1:])
    )
    ax, ay, bx, by, cross, dot = pairs
    np.multiply(ax, by, out=cross)
    cross -= ay * bx  # (a − o) × (b − o) = (b − a) × (o − a)
    np.multiply(ax, bx, out=dot)
    dot += ay * by
    inside = ((np.abs(cross) <= TOUCH * rays.length) & (dot <= 0)).any(axis=1)
    if rays.poly_starts.size:
        inside |= _winding(o[:, 1:], cross[:, rays.poly], rays).sum(axis=1) != 0
    facing = cross > _MIN_CROSS
    if max_range < np.inf:  # cheap bound: |a − o| <= max_range + length
        facing &= ax * ax + ay * ay <= (max_range + rays.length) ** 2
    pick = facing.ravel().nonzero()[0]
    picked = pairs.reshape(6, -1).take(pick, axis=1)
    ax, ay, cross, dot = picked[0], picked[1], picked[4], picked[5]
    coef = picked[_UV] * (_UV_SIGN / cross)
    lo = np.arctan2(ay, ax)
    return inside, pick // rays.length.size, lo, np.arctan2(cross, dot), coef


def _inverse_hits(
    beams: _Beams, count: np.ndarray, beam: np.ndarray, coef: np.ndarray, n_circles: int
) -> np.ndarray:
    """(R*B,) largest inverse hit distance of each beam over its candidates (0: no hit).

    The first ``n_circles`` pairs are circles, the others edges; see the notes above.
    """
    c = coef.repeat(count, axis=1)
    dx, dy = beams.direction.take(beam, axis=1)
    x = dx * c[0] + dy * c[1]
    y = dx * c[2] + dy * c[3]
    n = count[:n_circles].sum()
    best = np.zeros(beams.direction.shape[1])
    xc, yc = x[:n], y[:n]
    disc = c[4, :n] - yc * yc
    ok = np.minimum(xc, disc) >= 0
    inverse = xc + np.sqrt(disc * ok)  # disc * ok is ±0 where it misses: no NaN
    inverse *= ok
    np.maximum.at(best, beam[:n], inverse)
    xs, ys = x[n:], y[n:]
    np.maximum.at(best, beam[n:], (xs + ys) * (np.minimum(xs, ys) >= 0))
    return best
