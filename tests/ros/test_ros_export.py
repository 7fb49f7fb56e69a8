"""`fpfm export`: a ROS 2 bag read back by rosbags and, independently, by mcap + mcap-ros2."""

from __future__ import annotations

import copy
import json
import math
from collections import Counter
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import MINIMAL

from fpfm_cli.experiment.loading import parse_experiment
from fpfm_cli.experiment.scene import build_scene
from fpfm_cli.results.trace import file_sha256
from fpfm_cli.runs import runner
from fpfm_cli.sim.lidar import LidarModel

pytest.importorskip("rosbags")
mcap_reader = pytest.importorskip("mcap.reader")
mcap_ros2_decoder = pytest.importorskip("mcap_ros2.decoder")

EXPERIMENT = copy.deepcopy(MINIMAL) | {
    "name": "bagged",
    "duration": 3.0,
    "runs": 1,
    "lidar": {"noise": "none"},  # so that the test can compute the scans itself
    "world": {"obstacles": [
        {"type": "circle", "center": [1.5, 0.0], "radius": 0.1},
        {"type": "box", "center": [1.0, 0.8], "size": [0.4, 0.2]},
        {"type": "wall", "start": [0.0, -0.9], "end": [2.0, -0.9]},
    ]},
}  # fmt: skip
PER_ROBOT = ("scan", "odom", "cmd_vel", "target", "gains", "fis_inputs")


@pytest.fixture(scope="module")
def exported(tmp_path_factory):
    """The experiment run once, exported; plus the run simulated again in memory."""
    from typer.testing import CliRunner

    from fpfm_cli.cli.app import app

    root = tmp_path_factory.mktemp("export")
    (root / "bagged.yaml").write_text(yaml.safe_dump(EXPERIMENT))
    cli = CliRunner()
    result = cli.invoke(app, ["run", str(root / "bagged.yaml"), "--out", str(root / "reports")])
    assert result.exit_code == 0, result.output
    result = cli.invoke(app, ["export", str(root / "reports/bagged"), "--out", str(root / "bags")])
    assert result.exit_code == 0, result.output
    exp = parse_experiment(EXPERIMENT, "bagged")
    memory = runner.simulate(runner.RunJob(exp, "fis", 1, None))
    assert memory["robots"]  # the statistics of the same run
    bag = root / "bags/bagged-fis-seed1"
    return exp, bag, _memory_trace(exp)


def _memory_trace(exp):
    """The run at full precision (the CSV trace holds 12 digits)."""
    from fpfm_cli.results.trace import MemoryTrace

    sink = MemoryTrace(exp.n_robots)
    runner.run_into(exp, "fis", 1, sink)
    return sink.frame()


def _rosbags_messages(bag: Path):
    from rosbags.highlevel import AnyReader

    with AnyReader([bag]) as reader:
        for conn, t, raw in reader.messages():
            yield conn.topic, t, reader.deserialize(raw, conn.msgtype)


def _mcap_messages(bag: Path):
    (path,) = bag.glob("*.mcap")
    with path.open("rb") as fh:
        reader = mcap_reader.make_reader(fh, decoder_factories=[mcap_ros2_decoder.DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
            yield channel.topic, message.log_time, decoded


def test_message_counts_and_time_order_agree_in_both_readers(exported):
    exp, bag, _ = exported
    steps, scans = exp.steps + 1, exp.steps // round(1 / (exp.lidar.rate * exp.dt)) + 1
    expected = {"/tf_static": 1, "/obstacles": 1, "/tf": steps}
    for i in range(exp.n_robots):
        expected |= {f"/tb3_{i}/{topic}": steps for topic in PER_ROBOT}
        expected[f"/tb3_{i}/scan"] = scans
    for messages in (_rosbags_messages(bag), _mcap_messages(bag)):
        listed = list(messages)
        assert Counter(topic for topic, _, _ in listed) == expected
        times = [t for _, t, _ in listed]
        assert times == sorted(times)  # written in time order
        assert times[-1] == round(exp.duration * 1e9)


def test_frames_follow_rep105_without_leading_slashes(exported):
    _, bag, _ = exported
    parents = {}
    for topic, _, msg in _mcap_messages(bag):
        if topic in ("/tf", "/tf_static"):
            for tf in msg.transforms:
                parents[tf.child_frame_id] = tf.header.frame_id
        elif topic == "/tb3_1/odom":
            assert (msg.header.frame_id, msg.child_frame_id) == (
                "tb3_1/odom",
                "tb3_1/base_footprint",
            )
        elif topic == "/tb3_1/scan":
            assert msg.header.frame_id == "tb3_1/base_scan"
    for i in range(3):
        assert parents[f"tb3_{i}/odom"] == "world"
        assert parents[f"tb3_{i}/base_footprint"] == f"tb3_{i}/odom"
        assert parents[f"tb3_{i}/base_scan"] == f"tb3_{i}/base_footprint"
    assert not any(f.startswith("/") for pair in parents.items() for f in pair)


def test_tf_static_and_obstacles_are_transient_local(exported):
    _, bag, _ = exported
    meta = yaml.safe_load((bag / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    qos = {t["topic_metadata"]["name"]: yaml.safe_load(t["topic_metadata"]["offered_qos_profiles"])
           for t in meta["topics_with_message_count"]}  # fmt: skip
    transient_local, volatile = 1, 2  # rmw_qos_durability_policy_t as metadata version 8 writes it
    assert qos["/tf_static"][0]["durability"] == transient_local
    assert qos["/obstacles"][0]["durability"] == transient_local
    assert qos["/tf"][0]["durability"] == volatile


def test_scans_are_what_the_lidar_sees_and_round_trip_exactly(exported):
    exp, bag, memory = exported
    scene = build_scene(exp)
    lid = exp.lidar
    model = LidarModel(lid.beams, lid.range_min, lid.range_max, lid.noise, lid.sigma)
    every = round(1 / (lid.rate * exp.dt))
    from_mcap = {t: msg for topic, t, msg in _mcap_messages(bag) if topic == "/tb3_2/scan"}
    from_rosbags = {t: msg for topic, t, msg in _rosbags_messages(bag) if topic == "/tb3_2/scan"}
    assert from_mcap.keys() == from_rosbags.keys()
    for k in range(0, exp.steps + 1, every):
        rows = memory[np.isclose(memory["t"], k * exp.dt)]
        poses = rows[["x", "y", "theta"]].to_numpy()
        expected = model.scan(poses, scene.shapes, exp.robot.radius, None, noisy=False)[2]
        t = round(k * exp.dt * 1e9)
        a, b = np.asarray(from_mcap[t].ranges), from_rosbags[t].ranges
        np.testing.assert_array_equal(a, expected.astype(np.float32))
        np.testing.assert_array_equal(b, expected.astype(np.float32))
        msg = from_rosbags[t]
        assert msg.angle_min == 0 and len(msg.ranges) == lid.beams
        assert msg.angle_increment == pytest.approx(2 * math.pi / lid.beams)
        assert msg.scan_time == pytest.approx(1 / lid.rate)
        assert (msg.range_min, msg.range_max) == pytest.approx((lid.range_min, lid.range_max))
    assert np.isinf(expected).any()  # REP 117: +inf beams survive the round trip


def test_poses_round_trip(exported):
    exp, bag, memory = exported
    start = {}
    robot = memory[memory["robot"] == 2].reset_index(drop=True)
    for topic, t, msg in _mcap_messages(bag):
        k = round(t / 1e9 / exp.dt)
        if topic == "/tf_static":
            for tf in msg.transforms:
                if tf.child_frame_id == "tb3_1/odom":
                    q = tf.transform.rotation
                    start = (complex(tf.transform.translation.x, tf.transform.translation.y),
                             2 * math.atan2(q.z, q.w))  # fmt: skip
        elif topic == "/tb3_1/target":  # in world: exactly the simulated target
            assert (msg.pose.position.x, msg.pose.position.y) == (
                robot.at[k, "target_x"],
                robot.at[k, "target_y"],
            )
        elif topic == "/tb3_1/odom":  # in the odom frame: world = start ∘ odom
            p, q = msg.pose.pose.position, msg.pose.pose.orientation
            origin, heading = start
            world = origin + complex(p.x, p.y) * complex(math.cos(heading), math.sin(heading))
            assert world.real == pytest.approx(robot.at[k, "x"], abs=1e-12)
            assert world.imag == pytest.approx(robot.at[k, "y"], abs=1e-12)
            theta = heading + 2 * math.atan2(q.z, q.w)
            assert math.remainder(theta - robot.at[k, "theta"], 2 * math.pi) == pytest.approx(
                0, abs=1e-12
            )
            assert msg.twist.twist.linear.x == robot.at[k, "v"]
            assert msg.twist.twist.angular.z == robot.at[k, "omega"]
        elif topic == "/tb3_1/gains":
            assert list(msg.data) == robot.loc[k, ["k_tar", "k_obs", "k_form"]].tolist()


def test_a_trace_that_the_simulation_does_not_reproduce_is_refused(cli, write_yaml, tmp_path):
    exp = copy.deepcopy(EXPERIMENT) | {"duration": 1.0}
    assert cli("run", write_yaml(exp), "--out", tmp_path).exit_code == 0
    trace = tmp_path / "bagged/runs/fis-seed1.csv"
    lines = trace.read_text().splitlines()
    lines[5] = lines[5].replace(",", ",1", 1)  # one edited value
    trace.write_text("\n".join(lines) + "\n")
    result = cli("export", tmp_path / "bagged", "--out", tmp_path / "bags")
    assert result.exit_code == 2 and "changed after it was written" in result.output
    # as another fpfm would have written it: its checksum recorded, the simulation differs
    summary = json.loads((tmp_path / "bagged/summary.json").read_text())
    (entry,) = (e for e in summary["runs"] if e["trace"] == "runs/fis-seed1.csv")
    entry["trace_check"]["sha256"] = file_sha256(trace)
    (tmp_path / "bagged/summary.json").write_text(json.dumps(summary))
    result = cli("export", tmp_path / "bagged", "--out", tmp_path / "bags")
    assert result.exit_code == 2
    assert "another trace" in result.output and "Traceback" not in result.output
    assert not any((tmp_path / "bags").iterdir())


def test_a_missing_extra_is_named_in_one_line(exported, cli, tmp_path, monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "rosbags.rosbag2", None)  # as if not installed
    result = cli("export", exported[1].parent.parent / "reports/bagged", "--out", tmp_path)
    assert result.exit_code == 2
    assert result.output.strip().splitlines() == [
        "error: rosbags.rosbag2: not installed; this command needs the 'ros' extra: "
        "pip install 'fpfm[ros]'"
    ]
