"""The errors of a run with odometry: from the true pose whatever ``metrics.pose`` says for the
statistics it does not govern, from the estimate for E_t and E_f when it says so (checked
against the trace's columns directly)."""

from __future__ import annotations

import numpy as np

from fpfm_cli.experiment.loading import parse_experiment
from fpfm_cli.results.trace import read_trace
from fpfm_cli.runs import runner

LINE = {"type": "line", "start": [0, 0], "end": [1.5, 0]}
ODOMETRY = {"gyro_noise": 0.5, "gyro_bias": 0.5}  # 50 times the Burger's: it drifts


def _run(tmp_path, pose: str) -> tuple[dict, object]:
    data = {
        "name": "mini",
        "duration": 25.0,
        "reference": {"path": LINE, "speed": 0.1},
        "odometry": ODOMETRY,
        "metrics": {"pose": pose},
    }
    exp = parse_experiment(data, "mini")
    entry = runner.simulate(runner.RunJob(exp, "fis", 3, tmp_path / pose))
    return entry, read_trace(tmp_path / pose / entry["trace"])


def _mean_errors(trace, x: str, y: str) -> np.ndarray:
    e_t = np.hypot(trace[x] - trace.target_x, trace[y] - trace.target_y)
    return e_t.groupby(trace.robot).mean().to_numpy()


def test_metrics_pose_changes_the_errors_it_names_and_nothing_else(tmp_path):
    truth, trace = _run(tmp_path, "truth")
    estimate, other = _run(tmp_path, "estimate")
    assert trace.equals(other)  # metrics.pose does not touch the simulation
    by_truth = np.array([r["avg_E_t"] for r in truth["robots"]])
    by_estimate = np.array([r["avg_E_t"] for r in estimate["robots"]])
    np.testing.assert_allclose(by_truth, _mean_errors(trace, "x", "y"), rtol=1e-12)
    np.testing.assert_allclose(by_estimate, _mean_errors(trace, "x_hat", "y_hat"), rtol=1e-12)
    assert (np.abs(by_truth - by_estimate) > 1e-4).all()
    governed = {"max_E_t", "avg_E_t", "accuracy_t", "min_E_f", "max_E_f", "avg_E_f", "accuracy_f"}
    for a, b in zip(truth["robots"], estimate["robots"], strict=True):
        assert {k: v for k, v in a.items() if k not in governed} == {
            k: v for k, v in b.items() if k not in governed
        }
        # the maxima may fall at t = 0, where the estimate is the true start pose
        assert all(a[k] != b[k] for k in ("avg_E_t", "avg_E_f", "accuracy_t", "accuracy_f"))
