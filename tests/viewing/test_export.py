"""`retrace export --foxglove`: the channels, schemas, frames, route and logs of the live viewer,
in an MCAP file read back with the ``mcap`` package and decoded without foxglove-sdk."""

from __future__ import annotations

import math
import subprocess
import sys

import pytest
from mcap.reader import make_reader

from retrace.recording.foxglove_export import export_foxglove
from retrace.route.format import load_route
from tests.viewing.decoding import Decoder
from tests.viewing.runs import SIM_T0_NS, START, STEPS, make_route, write_run

#: Channel → (message encoding, schema name) every export of a repeat run has.
EXPECTED = {
    "/camera/image": ("protobuf", "foxglove.RawImage"),
    "/tf": ("protobuf", "foxglove.FrameTransforms"),
    "/log": ("protobuf", "foxglove.Log"),
    "/odom": ("json", "retrace.WheelOdometry/1"),
    "/odom/pose": ("protobuf", "foxglove.PoseInFrame"),
    "/odom/path": ("protobuf", "foxglove.PosesInFrame"),
    "/sim/ground_truth": ("json", "retrace.GroundTruth/1"),
    "/sim/ground_truth/pose": ("protobuf", "foxglove.PoseInFrame"),
    "/sim/ground_truth/path": ("protobuf", "foxglove.PosesInFrame"),
    "/planner/reference": ("json", "retrace.Reference/1"),
    "/planner/reference/pose": ("protobuf", "foxglove.PoseInFrame"),
    "/planner/reference/path": ("protobuf", "foxglove.PosesInFrame"),
    "/planner/correction": ("json", "retrace.Correction/1"),
    "/planner/belief/pose": ("protobuf", "foxglove.PoseInFrame"),
    "/planner/state": ("json", "retrace.PlannerState/1"),
    "/route/keyframes": ("protobuf", "foxglove.PosesInFrame"),
    "/route/scene": ("protobuf", "foxglove.SceneUpdate"),
    "/route/matched_keyframe": ("protobuf", "foxglove.RawImage"),
    "/cmd_vel": ("json", "retrace.VelocityCommand/1"),
    "/cmd_vel/smc": ("json", "retrace.VelocityCommand/1"),
    "/cmd_vel/baseline": ("json", "retrace.VelocityCommand/1"),
    "/control/active": ("json", "retrace.ActiveController/1"),
}


def read_export(path):
    """(channels: topic → (encoding, schema name)), decoded messages as (topic, log, publish, dict)."""
    decoder = Decoder()
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        channels = {}
        for c in summary.channels.values():
            schema = summary.schemas[c.schema_id]
            decoder.add(c.topic, c.message_encoding, schema.name, schema.encoding, schema.data)
            channels[c.topic] = (c.message_encoding, schema.name)
        decoded = [(c.topic, m.log_time, m.publish_time, decoder.decode(c.topic, m.data))
                   for _, c, m in reader.iter_messages(log_time_order=True)]
    return channels, decoded


@pytest.fixture
def exported(tmp_path):
    route = make_route(tmp_path / "route")
    source = write_run(tmp_path / "repeat.mcap", route)
    report = export_foxglove(source, tmp_path / "repeat.foxglove.mcap")
    return report, *read_export(report.output)


def test_every_channel_has_a_real_schema_and_decodes(exported):
    report, channels, decoded = exported
    assert channels == EXPECTED
    assert report.route is not None and report.route.name == "route"  # found from planner/state
    assert sum(1 for t, *_ in decoded if t == "/odom") == STEPS


def test_log_time_and_publish_time_are_the_stamp(exported):
    _, _, decoded = exported
    for topic, log_time, publish_time, _ in decoded:
        assert log_time == publish_time, topic
        assert SIM_T0_NS <= log_time < SIM_T0_NS + 10**10, (topic, log_time)  # sim time, not the wall clock
    for topic, log_time, _, value in decoded:
        if "stamp_ns" in value:
            assert value["stamp_ns"] == log_time, topic


def test_frames_world_odom_base_link_and_route(exported):
    _, _, decoded = exported
    links = {}
    for topic, _, _, value in decoded:
        if topic == "/tf":
            for tf in value["transforms"]:
                links.setdefault((tf["parent_frame_id"], tf["child_frame_id"]), tf)
    assert set(links) == {("odom", "base_link"), ("world", "odom"), ("odom", "route")}
    world_odom = links["world", "odom"]
    assert world_odom["translation"]["x"] == pytest.approx(START[0])
    assert world_odom["translation"]["y"] == pytest.approx(START[1])
    assert 2 * math.atan2(world_odom["rotation"]["z"], world_odom["rotation"]["w"]) == pytest.approx(START[2])


def test_route_thumbnails_belief_and_logs(exported, tmp_path):
    _, _, decoded = exported
    route = load_route(tmp_path / "route")
    keyframes = [v for t, _, _, v in decoded if t == "/route/keyframes"]
    assert len(keyframes) == 1 and len(keyframes[0]["poses"]) == len(route.keyframes)
    assert keyframes[0]["frame_id"] == "route"
    (scene,) = [v for t, _, _, v in decoded if t == "/route/scene"]
    entity = scene["entities"][0]
    assert entity["frame_id"] == "route" and len(entity["lines"]) == 1
    assert len(entity["triangles"]) == 3  # a thumbnail each metre of the 2.9 m route: at 0, 1 and 2 m
    beliefs = [v for t, _, _, v in decoded if t == "/planner/belief/pose"]
    assert beliefs[-1]["pose"]["position"]["x"] == pytest.approx(0.95, abs=1e-6)  # belief λ 9.5 → 0.95 m
    matched = [v for t, _, _, v in decoded if t == "/route/matched_keyframe"]
    assert matched and matched[0]["width"] == 115 and matched[0]["encoding"] == "mono8"
    logs = [v for t, _, _, v in decoded if t == "/log"]
    assert [(log["level"], log["name"], log["message"]) for log in logs] == [
        ("INFO", "planner/repeat", "repeating route"), ("WARNING", "controller/smc", "rejected a message")]


def test_export_command_names_the_route_and_lists_channels(tmp_path):
    route = make_route(tmp_path / "taught")
    source = write_run(tmp_path / "run.mcap", tmp_path / "elsewhere" / "taught")  # found next to the recording
    result = subprocess.run([sys.executable, "-m", "retrace", "export", "--foxglove", str(source)],
                            capture_output=True, text=True, timeout=60)
    assert result.returncode == 0, result.stderr
    assert f"(route {route})" in result.stdout and "/route/scene: 1" in result.stdout
    again = subprocess.run([sys.executable, "-m", "retrace", "export", "--foxglove", str(source)],
                           capture_output=True, text=True, timeout=60)
    assert again.returncode == 1 and "exists" in again.stderr  # nothing overwritten
