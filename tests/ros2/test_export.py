"""``retrace export --ros2``: a real recording becomes a rosbag2 folder that rosbags' own reader
(and the mcap library) read back whole, with every stamp where it was."""

from __future__ import annotations

import math
from pathlib import Path

import cv2
import numpy as np
import pytest
from mcap.reader import make_reader
from rosbags.rosbag2 import Reader
from ruamel.yaml import YAML

from retrace import messages
from retrace.cli import export
from retrace.recording.writer import RecordingWriter
from tests.ros2 import peer

T0 = 1_800_000_000_000_000_000
JPEG = cv2.imencode(".jpg", np.full((30, 40), 128, np.uint8))[1].tobytes()


def write_run(path: Path) -> dict[str, list[tuple[int, int]]]:
    """A repeat-like recording; per key, the (stamp, log time) of each message written."""
    w = RecordingWriter(path, fsync=False, chunk_bytes=16 * 1024)  # several chunks: a torn file keeps some
    written: dict[str, list[tuple[int, int]]] = {}

    def add(key: str, message: messages.Message, log_ns: int) -> None:
        w.add(f"retrace/r1/{key}", messages.encode(message), log_ns)
        written.setdefault(key, []).append((message.stamp_ns, log_ns))

    for i in range(150):
        t = T0 + i * 20_000_000
        a = i / 150 * math.pi / 2
        add("odom", messages.WheelOdometry(i + 1, t, "odom", math.sin(a), 1 - math.cos(a), a, 0.5, 0.3,
                                           0, 0, 0.5, 0.5), t + 1000)
        add("planner/reference", messages.Reference(i + 1, t + 7, "odom", math.sin(a), 1 - math.cos(a), a, 0.5,
                                                    0.3, 0, 0, i, i / 150), t + 2000)
        add("cmd_vel", messages.VelocityCommand(i + 1, t + 11, "base_link", 0.5, 0.3, "smc"), t + 3000)
        add("cmd_vel/smc", messages.VelocityCommand(i + 1, t + 13, "base_link", 0.5, 0.3, "smc"), t + 3500)
        if i % 2 == 0:
            add("sim/ground_truth", messages.GroundTruth(i + 1, t + 3, "world", 2 + a, 1.5, a, 0.5, 0, 0.3), t + 4000)
        if i % 5 == 0:
            add("camera/image", messages.Image(i + 1, t + 5, "camera", 8, 4, "mono8", bytes(range(32))), t + 5000)
            add("planner/correction", messages.Correction(i + 1, t, "", 0.01, -0.02, 3, (2,), (1,), (0.5,)), t + 6000)
        if i % 50 == 0:
            add("front/image", messages.Image(i + 1, t + 9, "front", 40, 30, "jpeg", JPEG), t + 7000)
    w.close()
    return written


def stamp_of(ros) -> int:
    return ros.header.stamp.sec * 10**9 + ros.header.stamp.nanosec


def test_export_reads_back_whole_with_rosbags(tmp_path: Path, capsys) -> None:
    rec, out = tmp_path / "run.mcap", tmp_path / "bag"
    written = write_run(rec)
    assert export.main(["--ros2", str(out), str(rec)]) == 0
    printed = capsys.readouterr().out
    assert "skipped 30 messages on retrace/r1/planner/correction" in printed
    assert sorted(p.name for p in out.iterdir()) == ["bag.mcap", "metadata.yaml"]
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no staging left

    expected = {
        "/odom": ("nav_msgs/msg/Odometry", "odom"), "/planner/reference": ("geometry_msgs/msg/PoseStamped",
                                                                           "planner/reference"),
        "/cmd_vel": ("geometry_msgs/msg/TwistStamped", "cmd_vel"),
        "/cmd_vel/smc": ("geometry_msgs/msg/TwistStamped", "cmd_vel/smc"),
        "/sim/ground_truth": ("geometry_msgs/msg/PoseStamped", "sim/ground_truth"),
        "/camera/image": ("sensor_msgs/msg/Image", "camera/image"),
        "/front/image/compressed": ("sensor_msgs/msg/CompressedImage", "front/image"),
    }
    with Reader(out) as reader:
        types_by_topic = {c.topic: c.msgtype for c in reader.connections}
        assert types_by_topic == {**{t: v[0] for t, v in expected.items()},
                                  "/planner/reference/path": "nav_msgs/msg/Path"}
        got: dict[str, list[tuple[int, int, object]]] = {}
        for connection, timestamp, raw in reader.messages():
            ros = peer.STORE.deserialize_cdr(raw, connection.msgtype)
            got.setdefault(connection.topic, []).append((stamp_of(ros), timestamp, ros))
    # every message is there, in order, with its own stamp in the header and its log time as timestamp
    for topic, (_, key) in expected.items():
        assert [(s, t) for s, t, _ in got[topic]] == written[key], topic
    odom, heading = got["/odom"][-1][2], 149 / 150 * math.pi / 2
    assert odom.child_frame_id == "base_link" and odom.pose.pose.position.x == pytest.approx(math.sin(heading))
    assert 2 * math.atan2(odom.pose.pose.orientation.z, odom.pose.pose.orientation.w) == pytest.approx(heading)
    assert got["/cmd_vel"][0][2].twist.angular.z == 0.3 and got["/cmd_vel"][0][2].header.frame_id == "base_link"
    image = got["/camera/image"][0][2]
    assert (image.width, image.height, image.step, image.encoding, bytes(image.data)) == (8, 4, 8, "mono8",
                                                                                          bytes(range(32)))
    jpeg = got["/front/image/compressed"][0][2]
    assert jpeg.format == "jpeg" and bytes(jpeg.data) == JPEG
    paths = got["/planner/reference/path"]
    assert len(paths) == 3 and [len(p[2].poses) for p in paths] == [1, 51, 101]  # once a second of log time
    assert got["/sim/ground_truth"][0][2].header.frame_id == "world"

    # metadata.yaml: rosbag2 version 9, MCAP storage, the published type hashes
    meta = YAML(typ="safe").load((out / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["message_count"] == sum(len(v) for v in got.values())
    for entry in meta["topics_with_message_count"]:
        topic = entry["topic_metadata"]
        assert topic["type_description_hash"] == peer.PUBLISHED_HASHES[topic["type"]]
        assert topic["serialization_format"] == "cdr"
    # the MCAP itself: ros2 profile, ros2msg schemas, cdr messages
    with open(out / "bag.mcap", "rb") as f:
        mcap = make_reader(f)
        assert mcap.get_header().profile == "ros2"
        summary = mcap.get_summary()
        assert {s.encoding for s in summary.schemas.values()} == {"ros2msg"}
        assert {c.message_encoding for c in summary.channels.values()} == {"cdr"}
        assert next(s for s in summary.schemas.values() if s.name == "nav_msgs/msg/Odometry").data.startswith(
            b"std_msgs/Header header")


def test_export_refuses_to_overwrite_and_reports_bad_input(tmp_path: Path, capsys) -> None:
    rec, out = tmp_path / "run.mcap", tmp_path / "bag"
    write_run(rec)
    assert export.main(["--ros2", str(out), str(rec), "--namespace", "j100_0001"]) == 0
    with Reader(out) as reader:
        assert "/j100_0001/odom" in {c.topic for c in reader.connections}
    before = (out / "bag.mcap").read_bytes()
    assert export.main(["--ros2", str(out), str(rec)]) == 1
    assert "exists" in capsys.readouterr().err and (out / "bag.mcap").read_bytes() == before
    assert export.main(["--ros2", str(out), str(rec), "--force"]) == 0  # a rosbag2 folder may be replaced
    with Reader(out) as reader:
        assert "/odom" in {c.topic for c in reader.connections}
        total = reader.message_count
    other = tmp_path / "photos"
    other.mkdir()
    (other / "keep.txt").write_text("mine")
    assert export.main(["--ros2", str(other), str(rec), "--force"]) == 1  # anything else is never replaced
    assert "not a rosbag2 folder" in capsys.readouterr().err and (other / "keep.txt").read_text() == "mine"
    junk = tmp_path / "junk.mcap"
    junk.write_bytes(b"not an mcap at all")
    assert export.main(["--ros2", str(tmp_path / "bag2"), str(junk)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "not an MCAP file" in err and not (tmp_path / "bag2").exists()
    # a torn recording: what is readable is exported, the rest reported
    torn = tmp_path / "torn.mcap"
    torn.write_bytes(rec.read_bytes()[: rec.stat().st_size // 2])
    assert export.main(["--ros2", str(tmp_path / "bag3"), str(torn)]) == 0
    assert "offset" in capsys.readouterr().out
    with Reader(tmp_path / "bag3") as reader:
        assert 0 < reader.message_count < total
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []
