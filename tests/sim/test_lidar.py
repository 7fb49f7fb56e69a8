"""The LDS-01 model: beam layout, REP 117, other robots, noise and its random stream."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from fpfm_cli.config.outline import box_polygon
from fpfm_cli.sim.geometry import Shapes
from fpfm_cli.sim.lidar import LidarModel, measured

RADIUS = 0.105
EXACT = LidarModel(noise="none")


def room(half: float) -> Shapes:
    """A square room of zero-thickness walls around the origin."""
    c = [(-half, -half), (half, -half), (half, half), (-half, half)]
    return Shapes.build(segments=[[*c[k], *c[(k + 1) % 4]] for k in range(4)])


def scan(model: LidarModel, poses, shapes, seed: int | None = 0, **kwargs) -> np.ndarray:
    rng = None if seed is None else np.random.default_rng(seed)
    return model.scan(np.array(poses, float), shapes, RADIUS, rng, **kwargs)


def test_beam_angles_follow_the_lds01_driver():
    angles = LidarModel().angles
    assert angles.shape == (360,)
    np.testing.assert_allclose(np.degrees(angles), np.arange(360.0), atol=1e-12)
    assert not angles.flags.writeable
    assert LidarModel(beams=4).angles.tolist() == pytest.approx(
        [0, np.pi / 2, np.pi, 3 * np.pi / 2]
    )


def test_beam_zero_is_the_heading_and_angles_turn_counter_clockwise():
    shapes = Shapes.build(circles=[[0.0, 1.0, 0.1]])  # straight up
    facing_up = scan(EXACT, [[0, 0, np.pi / 2]], shapes)[0]
    facing_east = scan(EXACT, [[0, 0, 0.0]], shapes)[0]
    assert facing_up[0] == pytest.approx(0.9)
    assert facing_east[90] == pytest.approx(0.9)
    assert np.isinf(facing_east[270])


def test_rep117_no_hit_is_plus_inf():
    ranges = scan(EXACT, [[0, 0, 0]], Shapes.build())
    assert np.isposinf(ranges).all()


def test_rep117_beyond_range_max_is_plus_inf_and_within_is_kept():
    shapes = Shapes.build(segments=[[3.6, -1, 3.6, 1], [-3.4, -1, -3.4, 1]])
    ranges = scan(EXACT, [[0, 0, 0]], shapes)[0]
    assert np.isposinf(ranges[0])
    assert ranges[180] == pytest.approx(3.4)


def test_rep117_an_obstacle_touching_the_robot_is_minus_inf():
    shapes = Shapes.build(circles=[[RADIUS + 0.05, 0.0, 0.05]])  # touches the body at 0.105 m
    ranges = scan(EXACT, [[0, 0, 0]], shapes)[0]
    assert np.isneginf(ranges[0])
    assert np.isposinf(ranges[180])
    inside = scan(LidarModel(), [[0, 0, 0]], Shapes.build(circles=[[0, 0, 1]]))[0]
    assert np.isneginf(inside).all()  # noise cannot lift 0 above range_min


def test_other_robots_are_seen_but_not_the_robot_itself():
    poses = [[0, 0, 0], [1, 0, np.pi]]
    ranges = scan(EXACT, poses, Shapes.build())
    assert ranges[0, 0] == pytest.approx(1 - RADIUS)
    assert ranges[1, 0] == pytest.approx(1 - RADIUS)
    assert np.isposinf(ranges[0, 180]) and np.isposinf(ranges[1, 180])
    alone = scan(EXACT, [[0, 0, 0]], Shapes.build())
    assert np.isposinf(alone).all()


def test_per_robot_radii():
    poses = np.array([[0, 0, 0], [1, 0, 0]], float)
    ranges = EXACT.scan(poses, Shapes.build(), np.array([0.1, 0.3]), None)
    assert ranges[0, 0] == pytest.approx(0.7)
    assert ranges[1, 180] == pytest.approx(0.9)


def residuals(model: LidarModel, half: float, scans: int = 60) -> tuple[np.ndarray, np.ndarray]:
    """(noisy − true, true) over many scans in a room where every beam hits."""
    shapes = room(half)
    true = scan(EXACT, [[0, 0, 0]], shapes)[0]
    rng = np.random.default_rng(1)
    noisy = np.array([model.scan(np.zeros((1, 3)), shapes, RADIUS, rng)[0] for _ in range(scans)])
    return noisy - true, np.broadcast_to(true, noisy.shape)


def test_gaussian_noise_statistics():
    error, _ = residuals(LidarModel(sigma=0.02), half=1.0)
    n = error.size
    assert abs(error.mean()) < 4 * 0.02 / math.sqrt(n)
    assert error.std() == pytest.approx(0.02, rel=0.03)


def test_lds01_noise_is_absolute_near_and_relative_far():
    model = LidarModel(noise="lds01")
    near, _ = residuals(model, half=0.3)
    assert near.std() == pytest.approx(0.010, rel=0.03)
    far, true = residuals(model, half=1.5)
    assert (far / (0.035 * true)).std() == pytest.approx(1.0, rel=0.03)
    assert abs(far.mean()) < 4 * far.std() / math.sqrt(far.size)
    sigma = model.sigma_at(np.array([0.2, 0.49, 0.5, 1.0, 3.0]))
    np.testing.assert_allclose(sigma, [0.01, 0.01, 0.0175, 0.035, 0.105])
    assert (np.diff(model.sigma_at(np.linspace(0.12, 3.5, 50))) >= 0).all()


def test_same_seed_same_scan_other_seed_other_scan():
    shapes = room(1.0)
    poses = [[0.1, 0.2, 0.3], [-0.4, 0.1, 2.0]]
    a, b = scan(LidarModel(), poses, shapes, seed=5), scan(LidarModel(), poses, shapes, seed=5)
    np.testing.assert_array_equal(a, b)
    assert not np.array_equal(a, scan(LidarModel(), poses, shapes, seed=6))


def _next_after_one_draw(seed: int, shape: tuple[int, int]) -> np.ndarray:
    """What a generator yields after exactly one standard_normal(shape) draw."""
    rng = np.random.default_rng(seed)
    rng.standard_normal(shape)
    return rng.random(4)


@pytest.mark.parametrize("noise", ["gaussian", "lds01"])
def test_the_random_stream_does_not_depend_on_the_scene(noise):
    model, poses = LidarModel(noise=noise), np.array([[0, 0, 0], [0.5, 0.5, 1.0]])
    expected = _next_after_one_draw(3, (2, 360))
    for shapes in [Shapes.build(), room(1.0), Shapes.build(circles=[[0, 0, 2]]), room(10.0)]:
        rng = np.random.default_rng(3)
        model.scan(poses, shapes, RADIUS, rng)
        np.testing.assert_array_equal(rng.random(4), expected)


@pytest.mark.parametrize(
    ("model", "noisy"), [(LidarModel(noise="none"), True), (LidarModel(), False)]
)
def test_no_noise_draws_nothing(model, noisy):
    rng = np.random.default_rng(4)
    ranges = model.scan(np.zeros((1, 3)), room(1.0), RADIUS, rng, noisy=noisy)
    assert rng.random() == np.random.default_rng(4).random()
    np.testing.assert_array_equal(ranges, scan(EXACT, [[0, 0, 0]], room(1.0)))
    model.scan(np.zeros((1, 3)), room(1.0), RADIUS, None, noisy=noisy)  # no rng needed


def test_noisy_scan_needs_an_rng():
    with pytest.raises(ValueError):
        LidarModel().scan(np.zeros((1, 3)), Shapes.build(), RADIUS, None)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"beams": 0},
        {"beams": 1.5},
        {"range_min": 4.0},
        {"range_min": -0.1},
        {"range_max": math.inf},
        {"noise": "laser"},
        {"sigma": -0.01},
    ],
)
def test_bad_models_are_refused(kwargs):
    with pytest.raises(ValueError):
        LidarModel(**kwargs)


poses = st.lists(
    st.tuples(st.floats(-3, 3), st.floats(-3, 3), st.floats(-10, 10)), min_size=1, max_size=4
)


@settings(max_examples=60, deadline=None)
@given(poses, st.sampled_from(["none", "gaussian", "lds01"]), st.integers(0, 2**32 - 1))
def test_ranges_are_rep117_values_never_nan(robots, noise, seed):
    model = LidarModel(noise=noise)
    shapes = Shapes.build(
        [[1, 1, 0.3], [-2, 0.5, 0.2]], [[-3, -3, 3, -3]], [box_polygon((0.5, -1), (1, 0.5), 0.4)]
    )
    ranges = model.scan(np.array(robots), shapes, RADIUS, np.random.default_rng(seed))
    assert ranges.shape == (len(robots), 360)
    assert not np.isnan(ranges).any()
    finite = ranges[np.isfinite(ranges)]
    assert ((finite >= model.range_min) & (finite <= model.range_max)).all()


@pytest.mark.parametrize("noise", ["gaussian", "lds01"])
def test_measured_kernel_equals_the_numpy_formulation_bit_for_bit(noise):
    """The fused kernel against σ(min(r, reach)) from ``sigma_at``, then REP 117 by masks."""
    model = LidarModel(noise=noise, sigma=0.02)
    rng = np.random.default_rng(3)
    true = rng.uniform(0.0, model.reach + 0.5, (4, 360))
    true[0, :20] = np.inf  # nothing hit
    true[1, :20] = 0.05  # an obstacle touching the robot
    normals = rng.standard_normal(true.shape)
    expected = true + normals * model.sigma_at(np.minimum(true, model.reach))
    expected[expected > model.range_max] = np.inf
    expected[expected < model.range_min] = -np.inf
    limits = (model.reach, model.range_min, model.range_max)
    got = measured(true.copy(), normals, noise == "lds01", model.sigma, *limits)
    np.testing.assert_array_equal(got, expected)
    exact = measured(true.copy(), np.empty((0, 360)), False, 0.0, *limits)
    np.testing.assert_array_equal(np.isinf(exact), (true > 3.5) | (true < 0.12))
