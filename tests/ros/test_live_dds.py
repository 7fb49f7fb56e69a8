"""`fpfm ros2 sim` + `fpfm ros2 control` over real DDS, two processes on this machine.

Every process talks on loopback only (ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST) and on a
domain of its test's own (ROS_DOMAIN_ID from the pid and the test), and every process a test
starts is ended by it. Waits are for events (a process's end, a message), bounded generously;
nothing is timed.
"""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

pytest.importorskip("rclpy")
pytest.importorskip("rosbags")

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"
BOUND = 600  # [s] the longest any process may take (a loaded machine compiles slowly)


@pytest.fixture
def ros_env(request, monkeypatch):
    """This test's own DDS domain on loopback, for this process and those it starts."""
    tests = ["lockstep", "realtime", "ctrl_c", "own_node"]
    offset = next((k for k, t in enumerate(tests) if t in request.node.name), len(tests))
    domain = 1 + (os.getpid() * 5 + offset) % 101
    monkeypatch.setenv("ROS_DOMAIN_ID", str(domain))
    monkeypatch.setenv("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    return dict(os.environ)


@pytest.fixture
def spawn(ros_env, tmp_path):
    """Start processes in tmp_path; any still running at the end is killed."""
    started: list[subprocess.Popen] = []

    def start(*args: str | Path) -> subprocess.Popen:
        proc = subprocess.Popen(
            [sys.executable, *map(str, args)], cwd=tmp_path, env=ros_env,
            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        )  # fmt: skip
        started.append(proc)
        return proc

    yield start
    for proc in started:
        if proc.poll() is None:
            proc.kill()
            proc.wait()


def finished(proc: subprocess.Popen) -> tuple[int, str]:
    out, err = proc.communicate(timeout=BOUND)
    return proc.returncode, out + err


def short(tmp_path: Path, duration: float) -> Path:
    """narrow_passage, ``duration`` seconds of it."""
    from fpfm_cli.experiment.catalog import resolve_experiment

    data = yaml.safe_load(resolve_experiment("narrow_passage").read_text())
    data["duration"] = duration
    path = tmp_path / "np.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def in_process(path: Path, tmp_path: Path) -> tuple[dict, pd.DataFrame]:
    from fpfm_cli.runs.engines import Inline
    from fpfm_cli.studies.run import run

    published = run(path, runs=1, out=tmp_path / "inproc", engine=Inline())
    entry = published.entries[0]
    return entry, pd.read_csv(published.folder / entry["trace"])


class Float32Scans:
    """A controller that sees each scan as a LaserScan carries it (float32 ranges)."""

    def __init__(self, controller) -> None:
        self.controller, self.scan, self.rounded = controller, None, None

    def __call__(self, obs):
        if obs.scan is not self.scan:
            self.scan, self.rounded = obs.scan, obs.scan.astype(np.float32).astype(float)
        return self.controller(dataclasses.replace(obs, scan=self.rounded))


def in_process_float32(path: Path, tmp_path: Path) -> pd.DataFrame:
    from fpfm_cli.control.diagnostics import POTENTIAL_FIELD
    from fpfm_cli.results.trace import TraceWriter, columns
    from fpfm_cli.runs.runner import run_into
    from fpfm_cli.studies.run import load

    _, exp = load(path)
    trace = tmp_path / "float32.csv"
    with TraceWriter(trace, exp.n_robots, columns(POTENTIAL_FIELD)) as sink:
        run_into(exp, "fis", 1, sink, watch=Float32Scans)
    return pd.read_csv(trace)


def served(folder: Path) -> tuple[dict, pd.DataFrame]:
    entry = json.loads((folder / "summary.json").read_text())["runs"][0]
    return entry, pd.read_csv(folder / entry["trace"])


def largest_differences(a: dict, b: dict) -> dict[str, float]:
    """Per statistic, the largest |difference| over the robots (numbers both runs have)."""
    out = {}
    for key in a["robots"][0]:
        pairs = [(r[key], s[key]) for r, s in zip(a["robots"], b["robots"], strict=True)]
        pairs = [(x, y) for x, y in pairs if isinstance(x, int | float) and y is not None]
        if pairs:
            out[key] = max(abs(float(x) - float(y)) for x, y in pairs)
    return out


def test_lockstep_closed_loop_reproduces_the_in_process_run(spawn, tmp_path):
    path = short(tmp_path, 3.0)
    sim = spawn("-m", "fpfm_cli", "ros2", "sim", path, "--lockstep", "--out", tmp_path / "ros")
    control = spawn("-m", "fpfm_cli", "ros2", "control", path)
    code, text = finished(sim)
    assert code == 0, text
    code, text = finished(control)
    assert code == 0, text
    entry, trace = served(tmp_path / "ros/narrow_passage-ros2")
    assert entry["controller"] == "ros2" and entry["ros2"]["mode"] == "lockstep"
    # the in-process run with its scans rounded to float32 (what a LaserScan carries): the
    # same run, to the trace's printed digits (the odom frames' round trip is ~1e-16 m)
    rounded = in_process_float32(path, tmp_path)
    assert list(trace.columns) == list(rounded.columns) and len(trace) == len(rounded)
    for column in trace.columns:
        assert np.allclose(trace[column], rounded[column], rtol=0, atol=1e-9), column
    # the in-process run itself: d_obs within float32 rounding; 3 s of it, the same statistics
    want, want_trace = in_process(path, tmp_path)
    assert np.abs(trace["d_obs"] - want_trace["d_obs"]).max() <= 1e-6 * trace["d_obs"].max()
    assert all(d <= 1e-9 for d in largest_differences(entry, want).values())


def test_realtime_measures_the_command_latency(spawn, tmp_path):
    path = short(tmp_path, 2.0)
    sim = spawn("-m", "fpfm_cli", "ros2", "sim", path, "--realtime", "--out", tmp_path / "ros")
    control = spawn("-m", "fpfm_cli", "ros2", "control", path, "--use-sim-time")
    code, text = finished(sim)
    assert code == 0, text
    assert "command latency: median" in text
    assert finished(control)[0] == 0
    entry, trace = served(tmp_path / "ros/narrow_passage-ros2")
    latency = entry["ros2"]["latency"]
    assert entry["ros2"]["mode"] == "realtime" and latency["commands"] > 0
    assert 0 < latency["median_ms"] <= latency["p95_ms"] <= latency["max_ms"]
    assert len(trace) == 3 * 21 and (trace["v"] != 0).any()


class Listener:
    """Every velocity command on /tb3_i/cmd_vel, as this test process receives it."""

    def __init__(self, live, n: int) -> None:
        from fpfm_cli.ros.live import message

        self.live, self.heard = live, [[] for _ in range(n)]
        for i in range(n):
            live.node.create_subscription(
                message("geometry_msgs/msg/Twist"), f"/tb3_{i}/cmd_vel",
                lambda m, i=i: self.heard[i].append((m.linear.x, m.angular.z)), live.reliable,
            )  # fmt: skip

    def until(self, holds, what: str) -> None:
        end = time.monotonic() + BOUND
        while not holds():
            assert time.monotonic() < end, f"never heard {what}"
            self.live.spin(0.1)

    def stopped(self) -> bool:
        return all(h and h[-1] == (0.0, 0.0) for h in self.heard)


def test_ctrl_c_of_either_side_stops_the_robots(spawn, tmp_path):
    from fpfm_cli.ros.live import node

    path = short(tmp_path, 60.0)
    with node("listener") as live:
        listener = Listener(live, 3)
        sim = spawn("-m", "fpfm_cli", "ros2", "sim", path, "--out", tmp_path / "ros")
        control = spawn("-m", "fpfm_cli", "ros2", "control", path)
        moving = lambda: all(sum(v != 0 for v, _ in h) >= 5 for h in listener.heard)  # noqa: E731
        listener.until(moving, "the robots moving")
        sim.send_signal(signal.SIGINT)  # the simulator goes: the controller stops the robots
        code, text = finished(sim)
        assert code == 130 and "nothing written" in text, text
        listener.until(listener.stopped, "zero velocity after the simulator stopped")
        assert control.poll() is None
        for h in listener.heard:
            h.append((1.0, 1.0))  # not a command: marks what came before
        control.send_signal(signal.SIGINT)
        code, text = finished(control)
        assert code == 130 and "robots stopped (zero velocity sent)" in text, text
        listener.until(listener.stopped, "zero velocity after Ctrl-C of the controller")
    assert not (tmp_path / "ros/narrow_passage-ros2").exists()


def test_own_node_drives_the_robots_and_is_reported(spawn, tmp_path, cli):
    path = short(tmp_path, 4.0)
    sim = spawn("-m", "fpfm_cli", "ros2", "sim", path, "--label", "goto", "--out", tmp_path)
    own = spawn(EXAMPLES / "ros2_go_to_target.py", "--robots", "3")
    code, text = finished(sim)
    assert code == 0, text
    own.send_signal(signal.SIGINT)
    assert finished(own)[0] == 0
    entry, trace = served(tmp_path / "narrow_passage-goto")
    first, last = trace[trace.t == 0], trace[trace.t == trace.t.max()]
    moved = np.hypot(last.x.to_numpy() - first.x.to_numpy(), last.y.to_numpy() - first.y.to_numpy())
    assert entry["controller"] == "goto" and (moved > 0.1).all()
    result = cli("report", tmp_path / "narrow_passage-goto")
    assert result.exit_code == 0, result.output
    assert "goto" in (tmp_path / "narrow_passage-goto/report.md").read_text()
