"""`fpfm score`: a bag scored like a simulated run, against the run itself and a closed form."""

from __future__ import annotations

import copy
import json
import math

import numpy as np
import pytest
import yaml
from conftest import MINIMAL

from fpfm_cli.experiment.loading import parse_experiment
from fpfm_cli.experiment.scene import build_scene

pytest.importorskip("rosbags")


def test_scoring_an_exported_run_reproduces_its_statistics(cli, write_yaml, tmp_path):
    path = write_yaml(MINIMAL)  # noisy LiDAR, two runs: the second is exported
    assert cli("run", path, "--out", tmp_path / "sim").exit_code == 0
    result = cli("export", tmp_path / "sim/mini", "--run", "2", "--out", tmp_path / "bags")
    assert result.exit_code == 0, result.output
    result = cli("score", tmp_path / "bags/mini-fis-seed2", "--experiment", path,
                 "--out", tmp_path / "scored")  # fmt: skip
    assert result.exit_code == 0, result.output
    simulated = json.loads((tmp_path / "sim/mini/summary.json").read_text())["runs"][1]
    scored = json.loads((tmp_path / "scored/mini-bag/summary.json").read_text())["runs"]
    assert [r["controller"] for r in scored] == ["bag"]
    for sim, bag in zip(simulated["robots"], scored[0]["robots"], strict=True):
        assert sim.keys() == bag.keys()
        for key, value in sim.items():
            if isinstance(value, float):
                assert bag[key] == pytest.approx(value, abs=1e-6), key
            else:
                assert bag[key] == value, key
    for name in ("table1.csv", "table2.csv", "trajectories.png", "report.md"):
        assert (tmp_path / "scored/mini-bag" / name).is_file()
    assert "`bag`" in (tmp_path / "scored/mini-bag/report.md").read_text()


# A hand-written recording: three robots on a line reference, robot 1 held 0.1 m ahead of its
# slot, the others on theirs; odometry at ~25 Hz with jittered stamps and dropped messages, each
# robot in an odom frame of its own (placed by /tf_static, by /tf and by the topic map).
OFFSETS = [(1.0, -2.0, 0.7), (-0.5, 0.3, -2.5), (3.0, 1.0, 2.0)]
AHEAD = np.array([[0.1, 0.0], [0.0, 0.0], [0.0, 0.0]])
EPOCH = 1_700_000_000  # [s] bag time of the reference's start
LINE = copy.deepcopy(MINIMAL) | {"name": "line", "duration": 20.0, "world": {"obstacles": []},
                                 "reference": {"path": {"type": "line", "start": [0, 0],
                                               "end": [5, 0]}, "speed": 0.05}}  # fmt: skip


def _in_frame(origin, x, y, theta):
    """World pose → the frame whose world pose is ``origin`` (complex arithmetic)."""
    ox, oy, oth = origin
    z = (complex(x, y) - complex(ox, oy)) * complex(math.cos(-oth), math.sin(-oth))
    return z.real, z.imag, theta - oth


def _write_recording(path, storage):
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness, QosReliability
    from rosbags.interfaces import QosTime as T
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    ty = store.types
    exp = parse_experiment(LINE, "line")
    offsets = build_scene(exp).offsets  # slots around the reference point, heading 0
    rng = np.random.default_rng(7)
    latched = Qos(QosHistory.KEEP_LAST, 1, QosReliability.RELIABLE,
                  QosDurability.TRANSIENT_LOCAL, T(0, 0), T(0, 0), QosLiveliness.AUTOMATIC,
                  T(0, 0), False)  # fmt: skip

    def stamp(ns):
        return ty["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)

    def tf(ns, parent, child, x, y, theta):
        v3, q = ty["geometry_msgs/msg/Vector3"], ty["geometry_msgs/msg/Quaternion"]
        return ty["geometry_msgs/msg/TransformStamped"](
            header=ty["std_msgs/msg/Header"](stamp=stamp(ns), frame_id=parent),
            child_frame_id=child,
            transform=ty["geometry_msgs/msg/Transform"](
                translation=v3(x=x, y=y, z=0.0),
                rotation=q(x=0.0, y=0.0, z=math.sin(theta / 2), w=math.cos(theta / 2)),
            ),
        )

    def odometry(ns, frame, x, y, theta, v):
        p = ty["geometry_msgs/msg/Pose"](
            position=ty["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
            orientation=ty["geometry_msgs/msg/Quaternion"](
                x=0.0, y=0.0, z=math.sin(theta / 2), w=math.cos(theta / 2)
            ),
        )
        v3 = ty["geometry_msgs/msg/Vector3"]
        return ty["nav_msgs/msg/Odometry"](
            header=ty["std_msgs/msg/Header"](stamp=stamp(ns), frame_id=frame),
            child_frame_id="base_footprint",
            pose=ty["geometry_msgs/msg/PoseWithCovariance"](pose=p, covariance=np.zeros(36)),
            twist=ty["geometry_msgs/msg/TwistWithCovariance"](
                twist=ty["geometry_msgs/msg/Twist"](linear=v3(x=v, y=0.0, z=0.0),
                                                    angular=v3(x=0.0, y=0.0, z=0.0)),
                covariance=np.zeros(36)))  # fmt: skip

    events = []  # (ns, topic, msgtype, message)
    tfs = [tf(EPOCH * 10**9 - 10**9, "world", "robot1/odom", *OFFSETS[0])]
    events.append((EPOCH * 10**9 - 10**9, "/tf_static", "tf2_msgs/msg/TFMessage",
                   ty["tf2_msgs/msg/TFMessage"](transforms=tfs)))  # fmt: skip
    for i in range(3):
        t = np.arange(-0.5, 21.0, 0.04) + rng.uniform(-0.015, 0.015, 538)
        keep = rng.uniform(size=len(t)) > 0.2  # 20 % of the messages dropped
        if i == 1:
            keep &= (t < 8.0) | (t > 9.2)  # and 1.2 s lost at once
        for s in t[keep]:
            ns = EPOCH * 10**9 + round(s * 1e9)
            x, y = np.array([0.05 * s, 0.0]) + offsets[i] + AHEAD[i]
            frame = f"robot{i + 1}/odom"
            events.append(
                (
                    ns,
                    f"/robot{i + 1}/odom",
                    "nav_msgs/msg/Odometry",
                    odometry(ns, frame, *_in_frame(OFFSETS[i], x, y, 0.0), 0.05),
                )
            )
            if i == 2:  # robot 3's odom frame is on /tf only
                events.append((ns, "/tf", "tf2_msgs/msg/TFMessage", ty["tf2_msgs/msg/TFMessage"](
                    transforms=[tf(ns, "/world", frame, *OFFSETS[2])])))  # fmt: skip
    events.sort(key=lambda e: e[0])
    plugin = StoragePlugin.SQLITE3 if storage == "db3" else StoragePlugin.MCAP
    with Writer(path, version=8, storage_plugin=plugin) as writer:
        conns = {}
        for ns, topic, msgtype, msg in events:
            if topic not in conns:
                qos = [latched] if topic == "/tf_static" else []
                conns[topic] = writer.add_connection(topic, msgtype, typestore=store,
                                                     offered_qos_profiles=qos)  # fmt: skip
            writer.write(conns[topic], ns, store.serialize_cdr(msg, msgtype))
    return exp, offsets


@pytest.mark.parametrize("storage", ["db3", "mcap"])
def test_a_hand_written_recording_scores_to_the_closed_form(cli, write_yaml, tmp_path, storage):
    bag = tmp_path / "recording"
    exp, offsets = _write_recording(bag, storage)
    topics = tmp_path / "topics.yaml"
    topics.write_text(yaml.safe_dump({"t0": EPOCH, "robots": [
        {"odom": "/robot1/odom"},  # placed by /tf_static
        {"odom": "/robot2/odom", "frame_offset": list(OFFSETS[1])},
        {"odom": "/robot3/odom"},  # placed by /tf
    ]}))  # fmt: skip
    result = cli("score", bag, "--experiment", write_yaml(LINE), "--topics", topics,
                 "--label", "real", "--out", tmp_path / "out")  # fmt: skip
    assert result.exit_code == 0, result.output
    assert "/robot2/odom" in result.output and "largest gap 1.2" in result.output
    assert result.output.count("placed by tf") == 2 and "placed by topic map" in result.output
    summary = json.loads((tmp_path / "out/line-real/summary.json").read_text())
    (run,) = summary["runs"]
    r_form = exp.formation.r_form
    slots = offsets + AHEAD
    d = {(i, j): np.hypot(*(slots[i] - slots[j])) for i, j in ((0, 1), (0, 2), (1, 2))}
    # E_f (metrics.formation_error: nearest): |d - d*| to the nearest formation neighbour
    e_f = [abs(min(d[p] for p in d if i in p) - r_form) for i in range(3)]
    for i, stats in enumerate(run["robots"]):
        e_t = np.hypot(*AHEAD[i])
        assert stats["max_E_t"] == pytest.approx(e_t, abs=1e-9)
        assert stats["avg_E_t"] == pytest.approx(e_t, abs=1e-9)
        assert stats["accuracy_t"] == pytest.approx(100 * (1 - e_t / 5.0), abs=1e-7)
        for key in ("min_E_f", "max_E_f", "avg_E_f"):
            assert stats[key] == pytest.approx(e_f[i], abs=1e-9)
        assert stats["stuck_time"] == 0 and stats["omega_reversals_per_s"] == 0
        assert not stats["collided"] and stats["min_clearance"] is None  # no obstacles
    trace = np.loadtxt(tmp_path / "out/line-real/runs/real-seed1.csv", delimiter=",",
                       skiprows=1)  # fmt: skip
    assert len(trace) == 3 * (exp.steps + 1)


def test_missing_topics_are_one_line_naming_the_bag(cli, write_yaml, tmp_path):
    bag = tmp_path / "recording"
    _write_recording(bag, "mcap")
    result = cli("score", bag, "--experiment", write_yaml(LINE), "--out", tmp_path / "out")
    assert result.exit_code == 2
    (line,) = result.output.strip().splitlines()
    assert str(bag) in line and "/tb3_0/odom" in line and "/robot1/odom" in line


def test_a_ros1_bag_with_robots_on_their_start_poses(cli, write_yaml, tmp_path):
    """No frame information at all: each robot's first pose is its nominal start pose."""
    from rosbags.rosbag1 import Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS1_NOETIC)
    ty = store.types
    exp = parse_experiment(LINE, "line")
    starts = build_scene(exp).starts  # 0.7 m behind the slots, heading 0
    bag = tmp_path / "recording.bag"
    with Writer(bag) as writer:
        conns = [writer.add_connection(f"/tb3_{i}/odom", "nav_msgs/msg/Odometry", typestore=store)
                 for i in range(3)]  # fmt: skip
        for k in range(0, 21 * 30):  # 30 Hz from t = 0
            ns = EPOCH * 10**9 + round(k * 1e9 / 30)
            for i, conn in enumerate(conns):
                x, y, theta = _in_frame(OFFSETS[i], starts[i, 0] + 0.05 * k / 30, starts[i, 1], 0.0)
                header = ty["std_msgs/msg/Header"](
                    seq=k,
                    stamp=ty["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9),
                    frame_id="odom",
                )
                pose = ty["geometry_msgs/msg/Pose"](
                    position=ty["geometry_msgs/msg/Point"](x=x, y=y, z=0.0),
                    orientation=ty["geometry_msgs/msg/Quaternion"](
                        x=0.0, y=0.0, z=math.sin(theta / 2), w=math.cos(theta / 2)
                    ),
                )
                v3 = ty["geometry_msgs/msg/Vector3"]
                msg = ty["nav_msgs/msg/Odometry"](
                    header=header, child_frame_id="base_footprint",
                    pose=ty["geometry_msgs/msg/PoseWithCovariance"](pose=pose,
                                                                    covariance=np.zeros(36)),
                    twist=ty["geometry_msgs/msg/TwistWithCovariance"](
                        twist=ty["geometry_msgs/msg/Twist"](linear=v3(x=0.05, y=0.0, z=0.0),
                                                            angular=v3(x=0.0, y=0.0, z=0.0)),
                        covariance=np.zeros(36)))  # fmt: skip
                writer.write(conn, ns, store.serialize_ros1(msg, "nav_msgs/msg/Odometry"))
    result = cli("score", bag, "--experiment", write_yaml(LINE), "--out", tmp_path / "out")
    assert result.exit_code == 0, result.output
    assert result.output.count("placed by start pose") == 3
    (run,) = json.loads((tmp_path / "out/line-bag/summary.json").read_text())["runs"]
    for stats in run["robots"]:  # every robot 0.7 m behind its slot, the triangle intact
        assert stats["max_E_t"] == pytest.approx(0.7, abs=1e-9)
        assert stats["avg_E_t"] == pytest.approx(0.7, abs=1e-9)
        assert stats["max_E_f"] == pytest.approx(0.0, abs=1e-9)
        assert stats["stuck_time"] == 0
