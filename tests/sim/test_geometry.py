"""Shapes, ray casting and signed distances, checked against shapely and closed forms."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from shapely.geometry import LinearRing, LineString, Point, Polygon

from fpfm_cli.config.outline import box_polygon, wall_polygon
from fpfm_cli.sim.geometry import TOUCH, Shapes, distance_to_shapes, polygon_is_simple, ray_cast

REACH = 12.0  # max range of the reference rays
DEGENERATE = 1e-7  # beams this close to a vertex, a tangent or the range limit are skipped
EXACT = 1e-9

coord = st.floats(-3.0, 3.0, allow_nan=False)
point = st.tuples(coord, coord)
circle = st.tuples(coord, coord, st.floats(0.05, 1.0))
segment = st.tuples(coord, coord, coord, coord).filter(
    lambda s: math.hypot(s[2] - s[0], s[3] - s[1]) > 1e-3
)
box = st.builds(
    box_polygon, point, st.tuples(st.floats(0.05, 1.5), st.floats(0.05, 1.5)), st.floats(-4, 4)
)


@st.composite
def star_polygon(draw: st.DrawFn) -> np.ndarray:
    """A simple (star-shaped) polygon, often non-convex, in either orientation."""
    k = draw(st.integers(3, 8))
    gaps = np.array(draw(st.lists(st.floats(0.2, 1.0), min_size=k, max_size=k)))
    angles = np.cumsum(gaps) * (2 * np.pi / gaps.sum())
    radii = np.array(draw(st.lists(st.floats(0.2, 1.5), min_size=k, max_size=k)))
    centre = np.array(draw(point))
    vertices = centre + radii[:, None] * np.column_stack([np.cos(angles), np.sin(angles)])
    return vertices[::-1] if draw(st.booleans()) else vertices


@st.composite
def scenes(draw: st.DrawFn) -> tuple[Shapes, list, list, list]:
    circles = draw(st.lists(circle, max_size=3))
    segments = draw(st.lists(segment, max_size=3))
    polygons = draw(st.lists(st.one_of(box, star_polygon()), max_size=3))
    return Shapes.build(circles, segments, polygons), circles, segments, polygons


def origins_and_angles(n: int = 3, beams: int = 16) -> st.SearchStrategy:
    return st.tuples(
        st.lists(st.tuples(st.floats(-4, 4), st.floats(-4, 4)), min_size=n, max_size=n),
        st.lists(st.floats(-10, 10), min_size=n * beams, max_size=n * beams),
    ).map(lambda t: (np.array(t[0]), np.array(t[1]).reshape(n, beams)))


def _circle_hit(o: np.ndarray, d: np.ndarray, c: tuple) -> tuple[float, float]:
    """Closed-form first hit of the ray o + t d on a circle, and how far from tangent it is."""
    w = np.array(c[:2]) - o
    q = w @ w - c[2] ** 2
    if q <= 0:
        return 0.0, np.inf
    p = w @ d
    disc = p * p - q
    if p >= 0 and disc >= 0:
        return p - math.sqrt(disc), disc
    return np.inf, abs(disc) if p >= 0 else np.inf


def reference(o: np.ndarray, angle: float, circles: list, segments: list, polygons: list):
    """(distance, degenerate) of the first hit within REACH, from shapely and the quadratic."""
    d = np.array([math.cos(angle), math.sin(angle)])
    ray = LineString([o, o + REACH * d])
    best, degenerate = np.inf, False
    for c in circles:
        t, disc = _circle_hit(o, d, c)
        best = min(best, t)
        degenerate |= disc < DEGENERATE
    geometries = [LineString([s[:2], s[2:]]) for s in segments] + [Polygon(p) for p in polygons]
    vertices = (
        [s[:2] for s in segments] + [s[2:] for s in segments] + [v for p in polygons for v in p]
    )
    for geometry in geometries:
        meet = ray.intersection(geometry)
        if not meet.is_empty:
            best = min(best, Point(o).distance(meet))
    degenerate |= any(ray.distance(Point(v)) < DEGENERATE for v in vertices)
    degenerate |= abs(best - REACH) < DEGENERATE
    boundaries = [g.boundary if isinstance(g, Polygon) else g for g in geometries]
    degenerate |= any(b.distance(Point(o)) < DEGENERATE for b in boundaries)
    degenerate |= any(abs(math.dist(o, c[:2]) - c[2]) < DEGENERATE for c in circles)
    return best, degenerate


def no_warnings(function, *args, **kwargs):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        return function(*args, **kwargs)


# ---------------------------------------------------------------------------------------------
# Ray casting against shapely


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(scenes(), origins_and_angles())
def test_ray_cast_matches_shapely_and_the_quadratic(scene, rays):
    shapes, circles, segments, polygons = scene
    origins, angles = rays
    got = no_warnings(ray_cast, origins, angles, shapes, max_range=REACH)
    for i, o in enumerate(origins):
        for b, angle in enumerate(angles[i]):
            want, degenerate = reference(o, angle, circles, segments, polygons)
            if degenerate:
                continue
            if math.isinf(want):
                assert math.isinf(got[i, b]), (i, b, got[i, b])
            else:
                assert abs(got[i, b] - want) <= EXACT, (i, b, got[i, b], want)


@settings(max_examples=150, deadline=None)
@given(scenes(), origins_and_angles(n=4, beams=24), st.floats(0.0, 8.0))
def test_hits_are_on_a_surface_never_nan(scene, rays, max_range):
    shapes = scene[0]
    origins, angles = rays
    got = no_warnings(ray_cast, origins, angles, shapes, max_range=max_range)
    assert got.shape == angles.shape
    assert not np.isnan(got).any()
    assert ((got >= 0) & (got <= max_range) | np.isposinf(got)).all()
    i, b = np.nonzero(np.isfinite(got) & (got > 0))
    t = got[i, b]
    hit = origins[i] + t[:, None] * np.column_stack([np.cos(angles[i, b]), np.sin(angles[i, b])])
    assert np.abs(distance_to_shapes(hit, shapes)).max(initial=0.0) <= EXACT
    inside = (got == 0).all(axis=1) & (angles.shape[1] > 0)
    assert (distance_to_shapes(origins[inside], shapes) <= TOUCH * 10).all()


@settings(max_examples=60, deadline=None)
@given(scenes(), origins_and_angles(n=3, beams=12))
def test_max_range_only_cuts(scene, rays):
    shapes = scene[0]
    origins, angles = rays
    full = ray_cast(origins, angles, shapes)
    cut = ray_cast(origins, angles, shapes, max_range=2.0)
    np.testing.assert_array_equal(cut, np.where(full <= 2.0, full, np.inf))


# ---------------------------------------------------------------------------------------------
# Degenerate and special cases, by construction


def cast(origin, angles, shapes, **kwargs) -> np.ndarray:
    return no_warnings(
        ray_cast, np.array([origin], float), np.array([angles], float), shapes, **kwargs
    )[0]


def test_tangent_ray_hits_the_tangent_point():
    shapes = Shapes.build(circles=[[2.0, 1.0, 1.0]])
    assert cast((0, 0), [0.0], shapes)[0] == pytest.approx(2.0, abs=1e-12)


def test_ray_through_a_segment_end_point_hits_it():
    shapes = Shapes.build(segments=[[1.0, 0.0, 1.0, 1.0]])
    np.testing.assert_allclose(
        cast((0, 0), [0.0, np.pi / 4], shapes), [1.0, math.sqrt(2)], rtol=1e-15
    )


def test_ray_along_a_polygon_edge_meets_the_neighbouring_edge():
    shapes = Shapes.build(polygons=[[[1, 0], [2, 0], [2, 1], [1, 1]]])
    assert cast((0, 0), [0.0], shapes)[0] == 1.0


def test_ray_along_a_zero_thickness_wall_does_not_hit_it():
    shapes = Shapes.build(segments=[[1.0, 0.0, 2.0, 0.0]])
    assert cast((0, 0), [0.0, np.pi], shapes).tolist() == [np.inf, np.inf]


def test_plain_segments_are_seen_from_both_sides():
    shapes = Shapes.build(segments=[[1.0, -1.0, 1.0, 1.0]])
    assert cast((0, 0), [0.0], shapes)[0] == 1.0
    assert cast((2, 0), [np.pi], shapes)[0] == pytest.approx(1.0, abs=1e-15)


@pytest.mark.parametrize(
    ("origin", "shapes"),
    [
        ((0.2, 0.1), Shapes.build(circles=[[0, 0, 0.5]])),
        ((0.5, 0.0), Shapes.build(circles=[[0, 0, 0.5]])),  # on the boundary
        ((0.0, 0.0), Shapes.build(polygons=[box_polygon((0, 0), (1, 1), 0.3)])),
        ((0.5, 0.0), Shapes.build(polygons=[box_polygon((0, 0), (1, 1))])),  # on an edge
        ((0.5, 0.5), Shapes.build(polygons=[box_polygon((0, 0), (1, 1))])),  # on a corner
        ((0.6, 0.0), Shapes.build(polygons=[[[0, -1], [1, -1], [0.8, 0], [1, 1], [0, 1]]])),
        ((0.5, 0.0), Shapes.build(segments=[[0, 0, 1, 0]])),  # on a wall
        ((1.0, 0.0), Shapes.build(segments=[[0, 0, 1, 0]])),  # on its end point
    ],
)
def test_an_origin_inside_or_on_a_shape_hits_at_zero(origin, shapes):
    angles = np.linspace(0, 2 * np.pi, 37)
    np.testing.assert_array_equal(cast(origin, angles, shapes), 0.0)


def test_an_origin_in_a_polygon_notch_sees_out():
    notch = [[0, -1], [1, -1], [0.2, 0], [1, 1], [0, 1]]  # the notch opens towards +x
    shapes = Shapes.build(polygons=[notch])
    assert distance_to_shapes([[0.6, 0.0]], shapes)[0] > 0
    assert cast((0.6, 0.0), [0.0], shapes)[0] == np.inf
    assert cast((0.6, 0.0), [np.pi], shapes)[0] == pytest.approx(0.4)


def test_extra_circles_are_per_origin_and_ignored_when_not_positive():
    origins = np.array([[0.0, 0.0], [0.0, 1.0]])
    angles = np.zeros((2, 1))
    extra = np.array([[[1.0, 0.0, 0.5], [0.0, 0.0, 0.0]], [[9.0, 9.0, 1.0], [0.0, 1.0, -1.0]]])
    got = no_warnings(ray_cast, origins, angles, Shapes.build(), extra)
    np.testing.assert_array_equal(got, [[0.5], [np.inf]])


def test_max_range_cuts_beyond_and_keeps_at():
    shapes = Shapes.build(segments=[[2.0, -1.0, 2.0, 1.0]])
    assert cast((0, 0), [0.0], shapes, max_range=2.0)[0] == 2.0
    assert cast((0, 0), [0.0], shapes, max_range=1.999)[0] == np.inf
    assert cast((0, 0), [0.0], shapes, max_range=0.0)[0] == np.inf


def test_far_shapes_change_nothing():
    rng = np.random.default_rng(7)
    near = [[*rng.uniform(-2, 2, 2), 0.2] for _ in range(5)]
    far = [[*rng.uniform(50, 60, 2), 0.3] for _ in range(200)]
    boxes = [box_polygon(rng.uniform(-2, 2, 2), (0.4, 0.2), 0.4)]
    far_boxes = [box_polygon(rng.uniform(50, 60, 2), (0.4, 0.2)) for _ in range(50)]
    origins = rng.uniform(-1, 1, (3, 2))
    angles = np.radians(np.arange(360.0)) + np.zeros((3, 1))
    small = ray_cast(origins, angles, Shapes.build(near, (), boxes), max_range=3.5)
    big = ray_cast(origins, angles, Shapes.build(near + far, (), boxes + far_boxes), max_range=3.5)
    np.testing.assert_array_equal(small, big)


def test_bad_inputs_are_refused():
    with pytest.raises(ValueError):
        ray_cast(np.zeros((2, 2)), np.zeros((3, 4)), Shapes.build())
    with pytest.raises(ValueError):
        ray_cast(np.zeros((2, 2)), np.zeros((2, 4)), Shapes.build(), max_range=-1.0)
    with pytest.raises(ValueError):
        ray_cast(np.zeros((2, 2)), np.zeros((2, 4)), Shapes.build(), np.zeros((2, 3)))


def test_empty_world_and_empty_batches():
    assert (cast((0, 0), [0.0, 1.0], Shapes.build()) == np.inf).all()
    assert ray_cast(np.zeros((0, 2)), np.zeros((0, 5)), Shapes.build()).shape == (0, 5)
    assert ray_cast(np.zeros((2, 2)), np.zeros((2, 0)), Shapes.build([[1, 0, 0.1]])).shape == (2, 0)


# ---------------------------------------------------------------------------------------------
# Signed distance


def reference_distance(p, circles, segments, polygons) -> float:
    q = Point(p)
    values = [math.dist(p, c[:2]) - c[2] for c in circles]
    values += [LineString([s[:2], s[2:]]).distance(q) for s in segments]
    for vertices in polygons:
        polygon = Polygon(vertices)
        values.append((-1 if polygon.contains(q) else 1) * polygon.exterior.distance(q))
    return min(values, default=math.inf)


@settings(max_examples=150, deadline=None)
@given(scenes(), st.lists(st.tuples(st.floats(-4, 4), st.floats(-4, 4)), min_size=1, max_size=20))
def test_distance_matches_shapely(scene, points):
    shapes, circles, segments, polygons = scene
    got = no_warnings(distance_to_shapes, np.array(points), shapes)
    for p, value in zip(points, got, strict=True):
        want = reference_distance(p, circles, segments, polygons)
        assert value == want or abs(value - want) <= EXACT or max(abs(value), abs(want)) <= EXACT


def test_distance_signs():
    shapes = Shapes.build([[0, 0, 1]], [[5, -1, 5, 1]], [box_polygon((10, 0), (2, 2))])
    got = distance_to_shapes([[0, 0], [0, 2], [4, 0], [10, 0.5], [12, 0]], shapes)
    np.testing.assert_allclose(got, [-1, 1, 1, -0.5, 1], atol=1e-15)
    assert distance_to_shapes([[0, 0]], Shapes.build())[0] == np.inf


# ---------------------------------------------------------------------------------------------
# Shapes and polygon helpers


def _area(v: np.ndarray) -> float:
    return Polygon(v).area if LinearRing(v).is_ccw else -Polygon(v).area


def test_box_polygon_is_a_rotated_counter_clockwise_rectangle():
    v = box_polygon((1.0, 2.0), (2.0, 1.0), np.pi / 2)
    assert _area(v) == pytest.approx(2.0)
    np.testing.assert_allclose(v.mean(axis=0), [1.0, 2.0])
    np.testing.assert_allclose(v[0], [1.5, 1.0], atol=1e-15)  # (−1, −0.5) rotated by 90°
    with pytest.raises(ValueError):
        box_polygon((0, 0), (0.0, 1.0))


def test_wall_polygon_is_centred_on_the_segment():
    v = wall_polygon((0, 0), (3, 4), 0.2)
    assert _area(v) == pytest.approx(5 * 0.2)
    np.testing.assert_allclose((v[0] + v[3]) / 2, [0, 0], atol=1e-15)
    np.testing.assert_allclose((v[1] + v[2]) / 2, [3, 4], atol=1e-15)
    assert np.linalg.norm(v[3] - v[0]) == pytest.approx(0.2)
    with pytest.raises(ValueError):
        wall_polygon((1, 1), (1, 1), 0.1)
    with pytest.raises(ValueError):
        wall_polygon((0, 0), (1, 1), 0.0)


small = st.integers(-3, 3)


@settings(max_examples=300, deadline=None)
@given(st.lists(st.tuples(small, small), min_size=3, max_size=7))
def test_polygon_is_simple_matches_shapely(vertices):
    v = np.array(vertices, float)
    distinct = len(set(vertices)) == len(vertices)
    want = distinct and LinearRing(v).is_simple and Polygon(v).area > 0
    assert polygon_is_simple(v) == want


def test_polygon_is_simple_examples():
    assert polygon_is_simple([[0, 0], [1, 0], [0, 1]])
    assert polygon_is_simple(box_polygon((0, 0), (1, 2), 1.0))
    assert not polygon_is_simple([[0, 0], [1, 1], [1, 0], [0, 1]])  # bow tie
    assert not polygon_is_simple([[0, 0], [1, 0], [2, 0]])  # no area
    assert not polygon_is_simple([[0, 0], [1, 0], [1, 0], [0, 1]])  # repeated vertex
    assert not polygon_is_simple([[0, 0], [1, 0]])
    assert not polygon_is_simple([[0, 0], [1, 0], [np.nan, 1]])


def test_shapes_build_appends_polygon_edges():
    square = box_polygon((0, 0), (1, 1))
    shapes = Shapes.build([[0, 0, 1]], [[0, 0, 1, 1]], [square])
    assert shapes.segments.shape == (5, 4)
    np.testing.assert_array_equal(shapes.plain_segments, [[0, 0, 1, 1]])
    np.testing.assert_array_equal(shapes.segments[1:, :2], square)
    np.testing.assert_array_equal(shapes.segments[1:, 2:], np.roll(square, -1, axis=0))
    assert not shapes.segments.flags.writeable
    assert Shapes.build().segments.shape == (0, 4)
    assert Shapes.build().circles.shape == (0, 3)


def test_shapes_refuse_inconsistent_data():
    with pytest.raises(ValueError):
        Shapes.build(circles=[[0, 0, 0]])
    with pytest.raises(ValueError):
        Shapes.build(polygons=[[[0, 0], [1, 0]]])
    with pytest.raises(ValueError):
        Shapes.build(segments=[[0, 0, 1]])
    with pytest.raises(ValueError):
        Shapes(np.zeros((0, 3)), np.zeros((0, 4)), (box_polygon((0, 0), (1, 1)),))
    with pytest.raises(ValueError):
        Shapes.build(circles=[[0, np.inf, 1]])


@settings(max_examples=200)
@given(
    st.integers(1, 400),
    st.floats(-20.0, 20.0),
    st.lists(st.floats(-10.0, 10.0), min_size=1, max_size=50),
)
def test_angle_order_sorts_like_a_stable_argsort(beams, heading, other):
    """A LiDAR's rotated beams (the O(B) path) and any other row (the fallback)."""
    from fpfm_cli.sim.geometry import TWO_PI, angle_order

    for row in (heading + np.arange(beams) * (TWO_PI / beams), np.array(other), np.zeros(3)):
        wrapped = row - np.floor(row * (1 / TWO_PI)) * TWO_PI
        assert np.array_equal(angle_order(wrapped), np.argsort(wrapped, kind="mergesort"))
