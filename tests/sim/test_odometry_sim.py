"""Odometry through the whole simulator (the experiment's ``odometry:``, the runner's streams,
Simulation.run_batch, the trace columns) against closed forms: the drift of a straight drive
over many seeded runs, and the estimate equal to the truth when the sensors are perfect."""

from __future__ import annotations

import math

import numpy as np
import pytest

from fpfm_cli.experiment.controllers import ControllerEntry
from fpfm_cli.experiment.loading import parse_experiment
from fpfm_cli.interfaces import Command, Observation
from fpfm_cli.runs import runner
from fpfm_cli.sim.row import ESTIMATE_COLUMNS

V, K, DT = 0.2, 2.0, 0.1
NOISE = 0.5  # deg/s/√Hz: 50 times the Burger's, so the drift is clear
SIGMA = NOISE * math.pi / 180  # rad/s/√Hz


class _Straight:
    """Drives at V and steers its own (observed) heading to 0: ω = −K θ."""

    def __call__(self, obs: Observation) -> Command:
        return Command(np.full(len(obs.pose), V), -K * obs.pose[:, 2])


STRAIGHT = ControllerEntry(lambda _exp, _scene: _Straight(), name="test_odometry_sim:STRAIGHT")


def _one_robot(duration: float, odometry: dict, **more: object):
    return parse_experiment(
        {
            "name": "drive",
            "dt": DT,
            "duration": duration,
            "robots": {"starts": [{"pose": [0.0, 0.0, 0.0]}], "jitter": {"xy": 0, "theta": 0}},
            "formation": {"shape": "line"},
            "reference": {"path": {"type": "line", "start": [0, 0], "end": [20, 0]}},
            "lidar": {"noise": "none"},
            "odometry": odometry,
            **more,
        },
        "drive",
    )


def test_the_drift_of_a_straight_drive_has_the_closed_form_variance() -> None:
    """The gyro error e_k is a random walk whatever the robot does, so the lateral drift
    ŷ − y of a drive along x at speed V has variance V² σ² dt³ (n³/3 − n/12) after n steps
    (sim.odometry); the robot steers its estimate straight, so the true robot drifts and the
    estimate stays near the line (an OU heading: Var ŷ ≈ V² σ² t / K², under 1 % of it)."""
    runs, steps = 1000, 300
    exp = _one_robot(steps * DT, {"gyro_noise": NOISE, "gyro_bias": 0.0})
    _, traces = runner.batch_traces([runner.RunJob(exp, STRAIGHT, k, None) for k in range(runs)])
    y = np.array([traces.arrays(r)["y"] for r in range(runs)])  # (runs, steps + 1)
    y_hat = np.array([traces.arrays(r)["y_hat"] for r in range(runs)])
    tolerance = 4 * math.sqrt(2 / (runs - 1))  # 4 standard errors of a sample variance
    for n in (100, 200, 300):
        expected = V**2 * SIGMA**2 * DT**3 * (n**3 / 3 - n / 12)
        drift = y_hat[:, n] - y[:, n]
        assert drift.var(ddof=1) == pytest.approx(expected, rel=tolerance), n
        assert abs(drift.mean()) < 4 * math.sqrt(expected / runs)
        assert y[:, n].var(ddof=1) > 0.5 * expected  # the true robot drifts (y = ŷ − drift)
        assert y_hat[:, n].var(ddof=1) < 0.01 * expected


def test_perfect_sensors_give_the_true_pose() -> None:
    """Without gyro noise and bias and with fine encoders the estimate is the truth but for
    the midpoint rule: a step's chord is shorter than v dt by at most v dt (ω dt)² / 24. The
    robots run the FIS-PFM round an obstacle (bodies pass through: the wheels never slip)."""
    exp = _one_robot(
        40.0,
        {"gyro_noise": 0.0, "gyro_bias": 0.0, "ticks_per_rev": 2**40},
        robots={"count": 3, "jitter": {"xy": 0.05, "theta": 0.3}},
        formation={"shape": "triangle", "r_form": 0.4},
        world={"obstacles": [{"type": "circle", "center": [1.5, 0.1], "radius": 0.15}]},
        robot={"contact": False},
        lidar={"noise": "gaussian"},
    )
    _, traces = runner.batch_traces([runner.RunJob(exp, "fis", k, None) for k in (1, 2)])
    for r in range(2):
        t = traces.arrays(r)
        x, y, v, omega = (t[c].reshape(-1, 3) for c in ("x", "y", "v", "omega"))
        assert np.ptp(omega) > 1.0 and v.max() > 0.1  # it turns and drives
        # the chord errors of the steps before each row, summed, and the encoders' ticks
        chord = np.abs(v) * DT * (omega * DT) ** 2 / 24
        bound = np.vstack([np.zeros((1, 3)), np.cumsum(chord, axis=0)[:-1]]) + 1e-9
        gap = np.hypot(t["x_hat"].reshape(-1, 3) - x, t["y_hat"].reshape(-1, 3) - y)
        assert (gap <= bound).all()
        assert gap.max() > 0  # the chord rule: not the simulator's own integration
        heading = np.angle(np.exp(1j * (t["theta_hat"] - t["theta"])))
        assert np.abs(heading).max() < 1e-9


def test_the_estimate_is_traced_only_with_odometry(tmp_path) -> None:
    line = {"type": "line", "start": [0, 0], "end": [1, 0]}
    base = {"name": "mini", "duration": 2.0, "reference": {"path": line}}
    for odometry, expected in ((None, False), ({}, True)):
        data = base if odometry is None else {**base, "odometry": odometry}
        exp = parse_experiment(data, "mini")
        out = tmp_path / str(expected)
        runner.simulate(runner.RunJob(exp, "fis", 1, out))
        header = (out / "runs" / "fis-seed1.csv").read_text().splitlines()[0].split(",")
        assert all(c in header for c in ESTIMATE_COLUMNS) is expected
        assert any(c in header for c in ESTIMATE_COLUMNS) is expected


def test_the_gyro_stream_is_the_fourth_child_and_leaves_the_others() -> None:
    line = {"type": "line", "start": [0, 0], "end": [1, 0]}
    exp = parse_experiment(
        {"name": "s", "seed": 7, "reference": {"path": line}, "odometry": {}}, "s"
    )
    children = np.random.SeedSequence(7, spawn_key=(3,)).spawn(4)
    before = np.random.SeedSequence(7, spawn_key=(3,)).spawn(3)  # the streams before odometry
    streams = runner.run_streams(7, 3)
    noise = runner.run_noise(exp, streams)
    assert noise.odometry is streams[3]
    fresh = [np.random.default_rng(c).random(4).tolist() for c in children]
    assert [np.random.default_rng(c).random(4).tolist() for c in before] == fresh[:3]
    assert [g.random(4).tolist() for g in streams] == fresh
