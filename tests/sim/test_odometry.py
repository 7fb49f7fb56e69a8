"""Odometry (sim.odometry) against closed forms: the lateral drift of a straight drive, the
gyro bias's drift, the encoders' quantisation; R runs at once as each alone."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from fpfm_cli.config import Experiment
from fpfm_cli.runs.runner import odometry_model
from fpfm_cli.sim.odometry import Odometry, OdometryModel

V, DT, STEPS, ROBOTS = 0.2, 0.1, 300, 4000


def burger(**changes: float) -> OdometryModel:
    """The TurtleBot3 Burger's figures (the schema's defaults, as the runner reads them), with
    ``changes``."""
    line = {"type": "line", "start": [0, 0], "end": [1, 0]}
    exp = Experiment.model_validate({"name": "b", "reference": {"path": line}, "odometry": {}})
    model = odometry_model(exp)
    assert model is not None
    return dataclasses.replace(model, **changes)


def drive(model: OdometryModel, seed: int, v: float, omega: float, steps: int = STEPS):
    """The estimates ``(steps, ROBOTS, 3)`` of robots driving from the origin along x."""
    odometry = Odometry(model, np.zeros((ROBOTS, 3)), np.random.default_rng(seed))
    speed, turn = np.full(ROBOTS, v), np.full(ROBOTS, omega)
    return odometry, np.array([odometry.step(speed, turn, DT) for _ in range(steps)])


def test_the_lateral_drift_of_a_straight_drive_grows_with_t_cubed() -> None:
    model = burger(gyro_bias=0.0, gyro_noise=0.05 * math.pi / 180)
    _, poses = drive(model, seed=23, v=V, omega=0.0)
    sigma = model.gyro_noise
    for n in (50, 150, 300):
        y = poses[n - 1, :, 1]
        expected = V**2 * sigma**2 * DT**3 * (n**3 / 3 - n / 12)  # -> V² σ² t³ / 3
        # the sample variance of 4000 normal values: relative standard error sqrt(2 / 3999)
        assert y.var(ddof=1) == pytest.approx(expected, rel=4 * math.sqrt(2 / (ROBOTS - 1)))
        assert abs(y.mean()) < 4 * math.sqrt(expected / ROBOTS)
    # the heading error is the random walk: variance σ² t
    assert poses[-1, :, 2].var(ddof=1) == pytest.approx(sigma**2 * STEPS * DT, rel=0.1)


def test_a_gyro_bias_bends_the_path_into_an_arc() -> None:
    model = burger(gyro_noise=0.0)
    odometry, poses = drive(model, seed=4, v=V, omega=0.0)
    t, a = STEPS * DT, odometry.bias * DT
    # θ̂ = b t; steps of v dt along (j - 1/2) a: y = v dt sin²(n a / 2) / sin(a / 2) (≈ v b t²/2)
    np.testing.assert_allclose(odometry.pose[:, 2], odometry.bias * t, rtol=1e-12)  # unwrapped
    np.testing.assert_allclose(poses[-1, :, 2], odometry.bias * t, rtol=0, atol=1e-15)
    arc = V * DT * np.sin(STEPS * a / 2) ** 2 / np.sin(a / 2)
    tick = 2 * math.pi * model.wheel_radius / model.ticks_per_rev
    np.testing.assert_allclose(poses[-1, :, 1], arc, rtol=0, atol=2 * tick)
    assert odometry.bias.std() == pytest.approx(model.gyro_bias, rel=0.1)


def test_the_encoders_count_whole_ticks() -> None:
    model = burger(gyro_noise=0.0, gyro_bias=0.0)
    _, poses = drive(model, seed=1, v=V, omega=0.0, steps=10)
    tick = 2 * math.pi * model.wheel_radius / model.ticks_per_rev  # 50.6 µm of travel
    # floor of the wheel angle in ticks: the estimate lags the true distance by < one tick
    for n, x in enumerate(poses[:, 0, 0], start=1):
        assert x == pytest.approx(math.floor(V * n * DT / tick) * tick, abs=1e-12)
    # turning in place: the wheels' ticks cancel (no distance), the heading is the gyro's
    _, poses = drive(model, seed=1, v=0.0, omega=1.0, steps=10)
    assert np.abs(poses[:, :, :2]).max() < tick
    assert poses[-1, 0, 2] == pytest.approx(1.0, abs=1e-12)


def test_the_drift_is_seeded() -> None:
    model = burger()
    a = drive(model, seed=7, v=V, omega=0.3, steps=20)[1]
    b = drive(model, seed=7, v=V, omega=0.3, steps=20)[1]
    c = drive(model, seed=8, v=V, omega=0.3, steps=20)[1]
    assert np.array_equal(a, b) and not np.array_equal(a, c)


def test_runs_at_once_are_each_as_alone() -> None:
    model, robots = burger(), 3
    starts = np.random.default_rng(5).uniform(-1, 1, (4, robots, 3))
    commands = np.random.default_rng(6).uniform(-0.3, 0.3, (20, 2, 4, robots))
    together = Odometry(model, starts, [np.random.default_rng(s) for s in range(4)])
    alone = [Odometry(model, starts[r], np.random.default_rng(r)) for r in range(4)]
    for v, omega in commands:
        poses = together.step(v, omega, DT)
        for r, one in enumerate(alone):
            assert poses[r].tobytes() == one.step(v[r], omega[r], DT).tobytes()
