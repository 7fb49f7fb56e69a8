"""`fpfm ros2` without DDS: the missing extra, the scan conversion, the topic map, messages."""

from __future__ import annotations

import sys
from types import SimpleNamespace

import numpy as np
import pytest
import yaml
from conftest import MINIMAL

from fpfm_cli.experiment.loading import parse_experiment
from fpfm_cli.experiment.scene import build_scene, geometry_record
from fpfm_cli.ros.live import received_ranges
from fpfm_cli.ros.live_control import Robots
from fpfm_cli.runtime.errors import FpfmError


@pytest.mark.parametrize("command", ["sim", "control"])
def test_without_the_extra_one_line_says_what_to_install(cli, monkeypatch, command):
    monkeypatch.setitem(sys.modules, "rclpy", None)  # import rclpy raises ImportError
    result = cli("ros2", command, "narrow_passage")
    assert result.exit_code == 2
    assert result.output.strip().splitlines() == [
        "error: rclpy: not installed; this command needs the 'ros2' extra: pip install 'fpfm[ros2]'"
    ]


def test_scan_ranges_read_as_rep_117():
    msg = SimpleNamespace(ranges=np.array([0.0, np.nan, 0.05, 1.0, np.inf, -np.inf], np.float32))
    got = received_ranges(msg, range_min=0.12)
    assert got.dtype == np.float64
    assert got.tolist() == [np.inf, np.inf, -np.inf, 1.0, np.inf, -np.inf]


def test_topic_map_places_odom_frames_and_robots_picks_rows(tmp_path):
    exp = parse_experiment(MINIMAL, "mini")
    scene = build_scene(exp)
    default = Robots.of(exp, scene, None, None)
    assert [t.odom for t in default.topics] == ["/tb3_0/odom", "/tb3_1/odom", "/tb3_2/odom"]
    assert np.array_equal(default.origins, scene.starts) and default.driven == [0, 1, 2]
    path = tmp_path / "map.yaml"
    robots = [{"odom": "/a/odom", "frame_offset": [1.0, 2.0, 0.5]}, {"odom": "/b/odom"},
              {"odom": "/c/odom"}]  # fmt: skip
    path.write_text(yaml.safe_dump({"robots": robots}))
    mapped = Robots.of(exp, scene, path, "c,a")
    assert (mapped.topics[0].scan, mapped.topics[0].cmd_vel) == ("/a/scan", "/a/cmd_vel")
    assert mapped.origins[0].tolist() == [1.0, 2.0, 0.5]
    assert np.array_equal(mapped.origins[1:], scene.starts[1:]) and mapped.driven == [0, 2]
    with pytest.raises(FpfmError, match=r"--robots: expected names among a, b, c, found 'd'"):
        Robots.of(exp, scene, path, "d")
    path.write_text(yaml.safe_dump({"robots": robots[:2]}))
    with pytest.raises(FpfmError, match=r"robots: expected 3 entries"):
        Robots.of(exp, scene, path, None)


def test_obstacle_markers_copied_into_rclpy_messages():
    pytest.importorskip("rclpy")
    pytest.importorskip("rosbags")
    from fpfm_cli.ros.export import obstacle_markers
    from fpfm_cli.ros.live import copied, message

    exp = parse_experiment(MINIMAL, "mini")
    source = obstacle_markers(geometry_record(exp, build_scene(exp)))
    out = copied(source, message("visualization_msgs/msg/MarkerArray"))
    assert len(out.markers) == len(source.markers) > 0
    for a, b in zip(source.markers, out.markers, strict=True):
        assert (b.ns, b.type, b.header.frame_id) == (a.ns, a.type, a.header.frame_id)
        assert [(p.x, p.y) for p in b.points] == [(p.x, p.y) for p in a.points]
        assert (b.pose.position.x, b.scale.x, b.color.a) == (a.pose.position.x, a.scale.x,
                                                             a.color.a)  # fmt: skip


def test_every_ros_test_keeps_dds_on_loopback():
    import os

    assert os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST"
    assert 1 <= int(os.environ["ROS_DOMAIN_ID"]) <= 101
