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

import itertools
import math
from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from typing import TypeVar

import numpy as np
from numpy.typing import ArrayLike

from fpfm_cli.runtime.kernels import kernel
from fpfm_cli.sim.contact import chunk_bounds

TWO_PI = 2.0 * np.pi
# The constants below are compiled into the kernels: change them in the source, not at run time.
TOUCH = 1e-12  # [m] an origin this close to a surface counts as touching it
_MARGIN = 1e-9  # [rad] widening of the candidate intervals; the exact test decides
RAY_CHUNK = 64  # consecutive edges per bounding circle (ray casting's blocks)
SPAN_BEAMS = 48  # at most this many beams of a block's own interval are shared by its edges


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

    @cached_property
    def contact_bounds(self) -> np.ndarray:
        """The contact broad phase's bounding circles of the segments
        (:func:`~fpfm_cli.sim.contact.chunk_bounds`), computed once."""
        return chunk_bounds(self.segments)

    @property
    def plain_segments(self) -> np.ndarray:
        """(S0, 4) the zero-thickness walls, without the polygon edges (for drawing)."""
        return self.segments[: self._rays.n_plain]


T = TypeVar("T")


def stretches(items: Sequence[T]) -> list[tuple[T, slice]]:
    """Each maximal stretch of consecutive equal items (the same object): (item, its slice)."""
    found, start = [], 0
    for k in range(1, len(items) + 1):
        if k == len(items) or items[k] is not items[start]:
            found.append((items[start], slice(start, k)))
            start = k
    return found


@dataclass(frozen=True)
class Spans:
    """The runs 0..n_runs-1 of a batch by world, found once (:func:`world_spans`): a batch's
    every step reuses them."""

    n_runs: int
    spans: tuple[tuple[Shapes, slice], ...]


# The obstacles of a batch of runs: one world for every run, run r's at [r], or their Spans
Worlds = Shapes | Sequence[Shapes] | Spans


def world_spans(worlds: Worlds, n_runs: int) -> Sequence[tuple[Shapes, slice]]:
    """The runs 0..n_runs-1 of a batch by world: (shapes, slice of runs) for each stretch of
    consecutive runs in one world; one stretch of all of them for one :class:`Shapes`."""
    if isinstance(worlds, Shapes):
        return [(worlds, slice(0, n_runs))]
    found = worlds.n_runs if isinstance(worlds, Spans) else len(worlds)
    if found != n_runs:
        raise ValueError(f"expected the shapes of {n_runs} runs, found {found}")
    return worlds.spans if isinstance(worlds, Spans) else stretches(worlds)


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
    # blocks of up to RAY_CHUNK consecutive edges of one group (plain, plain reversed, one
    # polygon): (K, 6) [cx, cy, r, y_min, y_max, longest edge], r such that the circle holds
    # each edge's Thales disk (the disk on it as diameter); their first edges (K + 1,)
    blocks: np.ndarray
    block_start: np.ndarray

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
        groups = np.cumsum([0, n_plain, n_plain, *sizes])
        block_start = np.unique(
            np.concatenate(
                [np.arange(lo, hi, RAY_CHUNK) for lo, hi in itertools.pairwise(groups)]
                + [groups[-1:]]
            )
        ).astype(np.intp)
        circles = np.array(
            [_block(ab[:, :, lo:hi]) for lo, hi in itertools.pairwise(block_start)]
        ).reshape(-1, 6)
        return cls(ab, np.sqrt(len2), inv_len2, n_plain, poly_starts, circles, block_start)


def _block(ab: np.ndarray) -> list[float]:
    """[cx, cy, r, y_min, y_max, longest] of edges ``ab`` (2, 2, k) (see :class:`_RayData`)."""
    x, y = ab[:, 0].ravel(), ab[:, 1].ravel()
    cx, cy = 0.5 * (x.min() + x.max()), 0.5 * (y.min() + y.max())
    mid, half = 0.5 * (ab[0] + ab[1]), 0.5 * np.hypot(*(ab[1] - ab[0]))
    r = float((np.hypot(mid[0] - cx, mid[1] - cy) + half).max()) * (1 + 1e-12)
    return [cx, cy, r, y.min(), y.max(), 2 * half.max()]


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


@kernel()
def _distances(
    p: np.ndarray, circles: np.ndarray, ab: np.ndarray, inv_len2: np.ndarray, n_plain: int,
    poly_starts: np.ndarray, blocks: np.ndarray, block_start: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """:func:`distance_to_shapes` on the shapes' arrays (see :class:`_RayData`).

    The result is a minimum: a block of edges whose bounding circle is surely farther than
    the smallest distance found so far cannot lower it and is skipped; a polygon's winding
    number (summed first) only takes edges of blocks that cross the line y = py (every other
    term is exactly 0); inside a polygon, the smallest distance so far is that to its own
    boundary (negated at the end). The same bits as every edge in order."""
    n_edges, n_poly = inv_len2.size, poly_starts.size
    out = np.empty(len(p))
    for i in range(len(p)):
        px, py = p[i, 0], p[i, 1]
        best = np.inf
        for c in range(len(circles)):
            dx, dy = px - circles[c, 0], py - circles[c, 1]
            best = min(best, math.sqrt(dx * dx + dy * dy) - circles[c, 2])
        k = 0  # the blocks, in edge order: plain, plain reversed (not used here), polygons
        while k < len(blocks) and block_start[k] < n_plain:
            best = _block_distance(px, py, ab, inv_len2, blocks, block_start, k, best)
            k += 1
        while k < len(blocks) and block_start[k] < 2 * n_plain:
            k += 1
        for poly in range(n_poly):
            last = 2 * n_plain + poly_starts[poly + 1] if poly + 1 < n_poly else n_edges
            first_block = k
            while k < len(blocks) and block_start[k] < last:
                k += 1
            winding = 0
            for kb in range(first_block, k):
                if blocks[kb, 3] <= py < blocks[kb, 4]:
                    for e in range(block_start[kb], block_start[kb + 1]):
                        ax, ay, bx, by = ab[0, 0, e], ab[0, 1, e], ab[1, 0, e], ab[1, 1, e]
                        cross = (bx - ax) * (py - ay) - (by - ay) * (px - ax)
                        winding += _winding(ab, e, py, cross)
            boundary = np.inf
            for kb in range(first_block, k):
                limit = boundary if winding != 0 else min(best, boundary)
                boundary = _block_distance(px, py, ab, inv_len2, blocks, block_start, kb, limit)
            best = min(best, -boundary if winding != 0 else boundary)
        out[i] = best + 0.0  # turns -0.0 into 0.0
    return out


@kernel(inline="always")
def _block_distance(
    px: float, py: float, ab: np.ndarray, inv_len2: np.ndarray, blocks: np.ndarray,
    block_start: np.ndarray, k: int, best: float,
) -> float:  # fmt: skip
    """min(best, distance to each edge of block ``k``); the block is skipped when its circle
    is surely farther than ``best`` (a margin far beyond the rounding)."""
    cx, cy, r = blocks[k, 0], blocks[k, 1], blocks[k, 2]
    near = best + r + 1e-9 * (1.0 + abs(px) + abs(py) + abs(cx) + abs(cy) + r)
    if (px - cx) ** 2 + (py - cy) ** 2 > near * near:
        return best
    for e in range(block_start[k], block_start[k + 1]):
        best = min(best, _segment_distance(px, py, ab, inv_len2, e))
    return best


def distance_to_shapes(points: ArrayLike, shapes: Shapes) -> np.ndarray:
    """(P,) signed distance from each point to the nearest obstacle surface.

    Negative inside a circle or polygon (minus the distance to that shape's boundary), 0 on a
    surface, +inf when there are no shapes. With overlapping shapes it is the smallest of the
    per-shape signed distances.
    """
    p = np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 2)
    rays = shapes._rays
    return _distances(
        p, shapes.circles, rays.ab, rays.inv_len2, rays.n_plain, rays.poly_starts, rays.blocks,
        rays.block_start,
    )  # fmt: skip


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
def _interval(wrapped: np.ndarray, lo: float, width: float) -> tuple[int, float]:
    """The beams in [lo, lo + width] widened by _MARGIN: the first one's place ``j`` in the
    sorted ``wrapped`` angles, and where the interval stops (from there on, past 2π wraps)."""
    start = lo - _MARGIN
    start -= math.floor(start * (1 / TWO_PI)) * TWO_PI
    return int(np.searchsorted(wrapped, start)), start + (width + 2 * _MARGIN)


@kernel(inline="always")
def _count(wrapped: np.ndarray, j: int, stop: float, most: int) -> int:
    """How many beams of an :func:`_interval` there are, counting up to ``most`` + 1."""
    n_beams = len(wrapped)
    for step in range(min(most + 1, n_beams)):
        m = j + step
        if (wrapped[m - n_beams] + TWO_PI if m >= n_beams else wrapped[m]) > stop:
            return step
    return min(most + 1, n_beams)


@kernel(inline="always")
def _gather(
    wrapped: np.ndarray, order: np.ndarray, cos_sin: np.ndarray, known: np.ndarray,
    angles: np.ndarray, j: int, stop: float, best: np.ndarray, span: np.ndarray,
    beams: np.ndarray, most: int,
) -> int:  # fmt: skip
    """Copy the beams of an :func:`_interval` into ``beams``, and their directions and
    ``best`` into ``span``'s rows (cos, sin, best), if there are at most ``most``; return
    their count (``most`` + 1, nothing copied, if there are more)."""
    n_beams, count = len(wrapped), _count(wrapped, j, stop, most)
    if count > most:
        return count
    for step in range(count):
        m = j + step
        b = order[m - n_beams if m >= n_beams else m]
        if not known[b]:
            cos_sin[b, 0], cos_sin[b, 1] = math.cos(angles[b]), math.sin(angles[b])
            known[b] = True
        beams[step], span[0, step], span[1, step] = b, cos_sin[b, 0], cos_sin[b, 1]
        span[2, step] = best[b]
    return count


@kernel(inline="always")
def _test_span(span: np.ndarray, n_span: int, coef: np.ndarray) -> None:
    """:func:`_test_beams` of an edge on the first ``n_span`` beams :func:`_gather` copied
    (their best inverse distances raised in ``span[2]``; a loop the compiler vectorises)."""
    c0, c1, c2, c3 = coef[0], coef[1], coef[2], coef[3]
    for t in range(n_span):
        dx, dy = span[0, t], span[1, t]
        x = dx * c0 + dy * c1
        y = dx * c2 + dy * c3
        v = x + y
        span[2, t] = v if x >= 0 and y >= 0 and v > span[2, t] else span[2, t]


@kernel(inline="always")
def _test_beams(
    best: np.ndarray, wrapped: np.ndarray, order: np.ndarray, cos_sin: np.ndarray,
    known: np.ndarray, angles: np.ndarray, j: int, stop: float, coef: np.ndarray,
    circle: bool,
) -> None:  # fmt: skip
    """Raise ``best`` (B,) to the pair's inverse hit distance on the beams of an
    :func:`_interval` (``j``, ``stop``).

    A beam's direction ``cos_sin[b]`` (of ``angles[b]``) is computed when it is first tested
    (``known[b]``): beams no shape covers cost no cos/sin."""
    n_beams = len(wrapped)
    for step in range(n_beams):
        m = j + step
        angle = wrapped[m - n_beams] + TWO_PI if m >= n_beams else wrapped[m]
        if angle > stop:
            break
        b = order[m - n_beams if m >= n_beams else m]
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


@kernel()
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
    order = np.empty(n, dtype=np.intp)
    for b in range(n):
        order[b] = b + start - n if b + start >= n else b + start
    return order


@kernel()
def _ray_cast(
    o: np.ndarray, angles: np.ndarray, shared: np.ndarray, extra: np.ndarray, ab: np.ndarray,
    length: np.ndarray, n_plain: int, max_range: float, blocks: np.ndarray,
    block_start: np.ndarray,
) -> np.ndarray:  # fmt: skip
    """:func:`ray_cast` on the shapes' arrays: per origin, order its beams by angle
    (:func:`angle_order`), then test each circle (shared, then its own extra ones) and each
    facing edge on its interval.

    The edges come in blocks (:class:`_RayData`), each inside a circle of radius r at
    distance d. A block beyond max_range + its longest edge (+ a rounding margin) has no edge
    within the per-edge range bound and none touching the origin; it is skipped whole when
    no edge crosses the line y = oy either (every winding term is then exactly 0). A block
    whose own interval (the centre's angle ± r / √(d² − r²) >= asin(r / d)) holds no more
    beams than it has edges (and at most :data:`SPAN_BEAMS`: a many-sided post) has each
    facing edge test those beams instead of its own interval (two atan2): a superset, and
    the exact test only accepts beams within ~1e-15 rad of the edge's interval, which its
    own widened interval holds with _MARGIN to spare: the same beams hit, at the same
    inverse distances (``best`` keeps a maximum, in any order). So the blocks change which
    misses are tested, never a bit of the result (tests/sim/test_geometry_blocks.py)."""
    n_rows, n_beams = angles.shape
    n_shared = len(shared)
    out = np.empty((n_rows, n_beams))
    best = np.empty(n_beams)
    raw, wrapped = np.empty(n_beams), np.empty(n_beams)
    cos_sin = np.empty((n_beams, 2))
    known = np.empty(n_beams, dtype=np.bool_)
    coef = np.empty(5)
    span_beams, span = np.empty(SPAN_BEAMS, dtype=np.intp), np.empty((3, SPAN_BEAMS))
    reach = max(1.0 / max_range if max_range > 0 else np.inf, _TINY)  # hit <=> inverse >= reach
    for i in range(n_rows):
        ox, oy = o[i, 0], o[i, 1]
        for b in range(n_beams):
            raw[b] = angles[i, b] - math.floor(angles[i, b] * (1 / TWO_PI)) * TWO_PI
        order = angle_order(raw)
        for b in range(n_beams):
            wrapped[b] = raw[order[b]]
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
            j, stop = _interval(wrapped, math.atan2(wy, wx) - half, 2 * half)
            _test_beams(best, wrapped, order, cos_sin, known, angles[i], j, stop, coef, True)
        winding = 0
        for k in range(len(blocks)):
            cx, cy, r = blocks[k, 0], blocks[k, 1], blocks[k, 2]
            wx, wy = cx - ox, cy - oy
            dist2 = wx * wx + wy * wy
            safe = 1e-6 * (1.0 + abs(ox) + abs(oy) + abs(cx) + abs(cy) + r)
            far = r + max_range + blocks[k, 5] + safe
            rays = not (max_range < np.inf and dist2 > far * far)
            if not rays and (oy < blocks[k, 3] or oy >= blocks[k, 4]):
                continue  # out of reach, and no edge crosses the line y = oy: no winding
            # the block's own beams, shared by its edges, if fewer than its edges (a beam's
            # cos/sin costs about an edge's atan2)
            most = min(SPAN_BEAMS, block_start[k + 1] - block_start[k])
            n_span = most + 1
            # the circle widened far beyond the rounding of cx, cy, r and the edges' own
            # vectors at these coordinates (~ulps of |o| and |c|), so the shared beams hold
            # every beam an edge's own interval would
            r += 1e-9 * (1.0 + abs(ox) + abs(oy) + abs(cx) + abs(cy) + r)
            if rays and dist2 > r * r:
                half = r / math.sqrt(dist2 - r * r)  # >= asin(r / dist)
                j, stop = _interval(wrapped, math.atan2(wy, wx) - half, 2 * half)
                n_span = _gather(
                    wrapped, order, cos_sin, known, angles[i], j, stop, best, span, span_beams, most
                )
            for e in range(block_start[k], block_start[k + 1]):
                ax, ay = ab[0, 0, e] - ox, ab[0, 1, e] - oy
                bx, by = ab[1, 0, e] - ox, ab[1, 1, e] - oy
                cross = ax * by
                cross -= ay * bx  # (a − o) × (b − o) = (b − a) × (o − a)
                dot = ax * bx
                dot += ay * by
                inside |= abs(cross) <= TOUCH * length[e] and dot <= 0
                if e >= 2 * n_plain:
                    winding += _winding(ab, e, oy, cross)
                if not (rays and cross > _MIN_CROSS):
                    continue
                bound = max_range + length[e]  # cheap bound: |a − o| <= max_range + length
                if max_range < np.inf and not ax * ax + ay * ay <= bound * bound:
                    continue
                coef[0], coef[1] = ay * (-1.0 / cross), ax * (1.0 / cross)
                coef[2], coef[3] = by * (1.0 / cross), bx * (-1.0 / cross)
                if n_span <= most:
                    _test_span(span, n_span, coef)
                    continue
                j, stop = _interval(wrapped, math.atan2(ay, ax), math.atan2(cross, dot))
                _test_beams(best, wrapped, order, cos_sin, known, angles[i], j, stop, coef, False)
            if n_span <= most:
                for t in range(n_span):
                    best[span_beams[t]] = span[2, t]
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
        o, angles, shapes.circles, extra, rays.ab, rays.length, rays.n_plain, float(max_range),
        rays.blocks, rays.block_start,
    )  # fmt: skip
