"""`fpfm score` validates a bag and its topic map before writing anything: each bad input is one
line, exit 2, and no results folder (issue 27's attacks on score; docs/outputs.md)."""

from __future__ import annotations

import os
import struct
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml
from conftest import MINIMAL

pytest.importorskip("rosbags")

FPFM = [sys.executable, "-m", "fpfm_cli"]
EXPERIMENT = MINIMAL | {"name": "mini", "duration": 2.0, "runs": 1}
EPOCH = 1_700_000_000  # [s] the recordings' bag time of t = 0


def write_bag(path, seconds=3.0, odom_type="nav_msgs/msg/Odometry", gains=None, nan_at=None):
    """An MCAP recording of 3 robots' /tb3_{i}/odom at 20 Hz from EPOCH for ``seconds``, on their
    start poses' line; ``gains`` per message (a list) on /tb3_0/gains; robot 1's pose NaN at
    message ``nan_at``."""
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore

    store = get_typestore(Stores.ROS2_HUMBLE)
    ty = store.types
    with Writer(path, version=8, storage_plugin=StoragePlugin.MCAP) as writer:
        conns = [writer.add_connection(f"/tb3_{i}/odom", odom_type, typestore=store)
                 for i in range(3)]  # fmt: skip
        gain = gains and writer.add_connection(
            "/tb3_0/gains", "std_msgs/msg/Float64MultiArray", typestore=store
        )
        for k in range(int(seconds * 20) + 1):
            ns = EPOCH * 10**9 + k * 50_000_000
            stamp = ty["builtin_interfaces/msg/Time"](sec=ns // 10**9, nanosec=ns % 10**9)
            for i, conn in enumerate(conns):
                if odom_type == "std_msgs/msg/String":
                    msg = ty["std_msgs/msg/String"](data="x")
                else:
                    x = np.nan if (i, k) == (0, nan_at) else -0.7 + 0.005 * k
                    point = ty["geometry_msgs/msg/Point"](x=x, y=0.3 * (i - 1), z=0.0)
                    quat = ty["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=0.0, w=1.0)
                    v3 = ty["geometry_msgs/msg/Vector3"](x=0.0, y=0.0, z=0.0)
                    msg = ty["nav_msgs/msg/Odometry"](
                        header=ty["std_msgs/msg/Header"](stamp=stamp, frame_id="odom"),
                        child_frame_id="base_footprint",
                        pose=ty["geometry_msgs/msg/PoseWithCovariance"](
                            pose=ty["geometry_msgs/msg/Pose"](position=point, orientation=quat),
                            covariance=np.zeros(36)),
                        twist=ty["geometry_msgs/msg/TwistWithCovariance"](
                            twist=ty["geometry_msgs/msg/Twist"](linear=v3, angular=v3),
                            covariance=np.zeros(36)))  # fmt: skip
                writer.write(conn, ns, store.serialize_cdr(msg, conn.msgtype))
            if gain:
                data = np.array(gains[k % len(gains)], dtype=np.float64)
                msg = ty["std_msgs/msg/Float64MultiArray"](
                    layout=ty["std_msgs/msg/MultiArrayLayout"](dim=[], data_offset=0), data=data
                )
                writer.write(gain, ns, store.serialize_cdr(msg, gain.msgtype))
    return path


def score(tmp_path, bag, *args) -> subprocess.CompletedProcess:
    experiment = tmp_path / "mini.yaml"
    experiment.write_text(yaml.safe_dump(EXPERIMENT))
    return subprocess.run([*FPFM, "score", bag, "--experiment", experiment, *map(str, args),
                           "--out", tmp_path / "out"], capture_output=True, text=True,
                          timeout=120)  # fmt: skip


def refused(done: subprocess.CompletedProcess, tmp_path, *words: str) -> None:
    lines = [x for x in done.stderr.splitlines() if x.startswith("error")]
    assert done.returncode == 2, done.stderr
    assert len(lines) == 1 and "Traceback" not in done.stderr, done.stderr
    for word in words:
        assert word in lines[0], lines[0]
    assert not (tmp_path / "out").exists() or not list((tmp_path / "out").iterdir())


def test_a_good_recording_scores(tmp_path) -> None:
    done = score(tmp_path, write_bag(tmp_path / "bag", gains=[[1.0, 2.0, 3.0]]))
    assert done.returncode == 0, done.stderr
    assert (tmp_path / "out" / "mini-bag" / "summary.json").is_file()


@pytest.mark.parametrize(
    ("bag", "words"),
    [
        ({"odom_type": "std_msgs/msg/String"}, ["/tb3_0/odom", "nav_msgs/msg/Odometry messages"]),
        ({"gains": [[]]}, ["/tb3_0/gains message 1", "expected 3 values, found 0"]),
        ({"gains": [[1.0]]}, ["expected 3 values, found 1"]),
        ({"gains": [[1.0, 2.0, 3.0], [1.0, 2.0]]}, ["message 2", "found 2"]),
        ({"nan_at": 5}, ["/tb3_0/odom message 6", "expected finite values"]),
        ({"seconds": 1.0}, ["reports for 1.000 s after t0", "lasts 2 s"]),
    ],
)
def test_a_bad_bag_is_one_line_and_writes_nothing(tmp_path, bag, words) -> None:
    refused(score(tmp_path, write_bag(tmp_path / "bag", **bag)), tmp_path, *words)


@pytest.mark.parametrize("t0", ["nan", "inf", "1e300", "-1e300"])
def test_a_t0_that_is_no_bag_time_is_one_line(tmp_path, t0) -> None:
    bag = write_bag(tmp_path / "bag")
    refused(score(tmp_path, bag, "--t0", t0), tmp_path, "--t0", "expected a bag time")


@pytest.mark.parametrize(
    ("robots", "t0", "words"),
    [
        ([{"odom": f"/tb3_{i}/odom"} for i in range(3)], ".nan", ["t0", "expected a bag time"]),
        ([{"odom": "/tb3_0/odom", "frame_offset": [".nan", 0, 0]}] * 3, None, ["frame_offset"]),
        ([{"odom": "/tb3_0/odom", "frame_offset": [".inf", 0, 0]}] * 3, None, ["frame_offset"]),
        ([{"odom": "/tb3_0/odom", "frame_offset": ["true", 0, 0]}] * 3, None, ["frame_offset"]),
        ([{"odom": "/tb3_0/odom"}] * 3, None, ["one per robot", "/tb3_0/odom"]),
    ],
)
def test_a_bad_topic_map_is_one_line(tmp_path, robots, t0, words) -> None:
    bag = write_bag(tmp_path / "bag")
    text = yaml.safe_dump({"robots": robots}).replace("'.nan'", ".nan").replace("'.inf'", ".inf")
    text = text.replace("'true'", "true") + (f"t0: {t0}\n" if t0 else "")
    (tmp_path / "topics.yaml").write_text(text)
    refused(score(tmp_path, bag, "--topics", tmp_path / "topics.yaml"), tmp_path, *words)


def test_a_fifo_as_bag_is_one_line_at_once(tmp_path) -> None:
    fifo = tmp_path / "bag.mcap"
    os.mkfifo(fifo)  # no writer: opening it would wait for one
    refused(score(tmp_path, fifo), tmp_path, "bag.mcap", "a bag file or folder of files")


def _records(data: bytes) -> list[tuple[int, bytes]]:
    """An MCAP file's records after its magic: (opcode, body), footer included."""
    found, at = [], 8
    while at < len(data) - 8:
        (length,) = struct.unpack_from("<Q", data, at + 1)
        found.append((data[at], data[at + 9 : at + 9 + length]))
        at += 9 + length
    return found


def _record(opcode: int, body: bytes) -> bytes:
    return bytes([opcode]) + struct.pack("<Q", len(body)) + body


def zstd_bomb(good: Path, path: Path, zeros: int, declared: int) -> Path:
    """``good``'s schemas and channels, then a zstd chunk of ``zeros`` zero bytes that
    declares ``declared`` of them (a few KB on disk)."""
    try:  # as rosbags imports it
        from compression import zstd
    except ImportError:
        from backports import zstd

    magic = good.read_bytes()[:8]
    head = b"".join(_record(op, body) for op, body in _records(good.read_bytes()) if op in (3, 4))
    data = zstd.compress(bytes(zeros))
    chunk = struct.pack("<QQQI", 0, 2**62, declared, 0) + struct.pack("<I", 4) + b"zstd"
    chunk += struct.pack("<Q", len(data)) + data
    footer = _record(0x0F, bytes(4)) + _record(0x02, bytes(20))
    path.write_bytes(magic + _record(1, _records(good.read_bytes())[0][1]) + head
                     + _record(6, chunk) + footer + magic)  # fmt: skip
    return path


@pytest.mark.parametrize(
    ("declared", "words"),
    [
        (10**8, ["declares 100,000,000 bytes from", "1000 times its compressed size"]),
        (10**5, ["declares 100,000 bytes, decompresses to more"]),
    ],
)
def test_a_zstd_bomb_is_one_line_at_once(tmp_path, declared, words) -> None:
    """A few KB whose chunk decompresses to 1e8 zeros (it took 24 s and 7.3 GB)."""
    (good,) = write_bag(tmp_path / "bag").glob("*.mcap")
    bomb = zstd_bomb(good, tmp_path / "bomb.mcap", 10**8, declared)
    start = time.monotonic()
    refused(score(tmp_path, bomb), tmp_path, "bomb.mcap: chunk at byte", *words)
    assert time.monotonic() - start < 20


def test_a_record_longer_than_the_bag_is_one_line(tmp_path) -> None:
    (good,) = write_bag(tmp_path / "bag").glob("*.mcap")
    data = bytearray(good.read_bytes())
    struct.pack_into("<Q", data, 8 + 1, 2**63)  # the header record's length
    (tmp_path / "long.mcap").write_bytes(data)
    words = ["long.mcap: record at byte 8 declares 9,223,372,036,854,775,808 bytes, more than"]
    refused(score(tmp_path, tmp_path / "long.mcap"), tmp_path, *words)


def ros1_bomb(path: Path, zeros: int, declared: int) -> Path:
    """A ROS 1 bag (format 2.0) of a bag header and one bz2 chunk of ``zeros`` zero bytes
    that declares ``declared`` of them."""
    import bz2

    def record(fields: dict[bytes, bytes], data: bytes) -> bytes:
        header = b"".join(
            struct.pack("<I", len(name) + 1 + len(value)) + name + b"=" + value
            for name, value in fields.items()
        )
        return struct.pack("<I", len(header)) + header + struct.pack("<I", len(data)) + data

    head = {b"op": b"\x03", b"index_pos": bytes(8), b"conn_count": bytes(4)}
    chunk = {b"op": b"\x05", b"compression": b"bz2", b"size": struct.pack("<I", declared)}
    path.write_bytes(
        b"#ROSBAG V2.0\n" + record(head, b" " * 4000) + record(chunk, bz2.compress(bytes(zeros)))
    )
    return path


@pytest.mark.parametrize(
    ("declared", "words"),
    [
        (10**8, ["declares 100,000,000 bytes from"]),
        (10**5, ["declares 100,000 bytes, decompresses"]),
    ],
)
def test_a_ros1_bz2_bomb_is_one_line_at_once(tmp_path, declared, words) -> None:
    bomb = ros1_bomb(tmp_path / "bomb.bag", 10**8, declared)
    refused(score(tmp_path, bomb), tmp_path, "bomb.bag: chunk at byte 4", *words)


def test_a_uniform_map_chunk_compressed_thousands_of_times_is_read(tmp_path) -> None:
    """A latched 2000 x 2000 all-unknown map compresses ~5000x into one zstd chunk: a valid
    bag, below the size past which the ratio is bounded."""
    from fpfm_cli.ros.bag_bounds import RATIO_FROM, _check_chunk

    zstd = pytest.importorskip("backports.zstd")
    size = 4_005_289  # bytes of the map's messages in one chunk
    data = zstd.compress(bytes(size))
    assert size > 1000 * len(data) and size < RATIO_FROM
    _check_chunk(43, size, data, "zstd")  # no error


@pytest.mark.parametrize("mode", ["file", "message"])
def test_a_rosbag2_compressed_by_file_or_message_is_refused_in_one_line(tmp_path, mode) -> None:
    """rosbags decompresses these whole (a 155 KB file-mode bag wrote 4.97 GB): refused."""
    import yaml

    folder = write_bag(tmp_path / "bag")
    meta = yaml.safe_load((folder / "metadata.yaml").read_text())
    about = meta["rosbag2_bagfile_information"]
    about |= {"compression_mode": mode, "compression_format": "zstd"}
    (folder / "metadata.yaml").write_text(yaml.safe_dump(meta))
    refused(
        score(tmp_path, folder), tmp_path, f"compression_mode {mode} (zstd)", "ros2 bag convert"
    )
