"""ROS1 serialisation of the Jackal's messages: layouts and sizes (docs/jackal-rosserial.md §5), the
genmsg md5 rule, and strict decoding of malformed payloads."""

from __future__ import annotations

import math
import struct

import pytest

from retrace.jackal import jackal_messages as jm


def test_genmsg_md5_rule_reproduces_the_std_msgs_sums() -> None:
    assert jm.genmsg_md5(["time data"]) == jm.MD5_TIME
    assert jm.genmsg_md5(["bool data"]) == jm.MD5_BOOL
    assert jm.genmsg_md5(["uint32 seq", "time stamp", "string frame_id"]) == jm.MD5_HEADER


def test_drive_layout() -> None:
    payload = jm.Drive(jm.MODE_VELOCITY, 5.102, -1.5).encode()
    assert len(payload) == 9 and struct.unpack("<b2f", payload)[0] == 0
    back = jm.Drive.decode(payload)
    assert back.mode == 0 and back.left == pytest.approx(5.102, abs=1e-6) and back.right == -1.5


@pytest.mark.parametrize("frame_id", ["", "base_link", "ümlaut"])
def test_feedback_layout_and_roundtrip(frame_id: str) -> None:
    left = jm.DriveFeedback(1.5, 0.25, 30.0, 31.0, 5.0, 123.5, False)
    right = jm.DriveFeedback(1.0, -0.25, 32.0, 33.0, -5.0, -7.25, True)
    fb = jm.Feedback(jm.Header(7, jm.Time(10, 20), frame_id), left, right, 40.0, 41.0, 0, -1)
    payload = fb.encode()
    n = len(frame_id.encode())
    assert len(payload) == 76 + n
    assert struct.unpack_from("<f", payload, 16 + n + 20)[0] == 123.5  # left measured_travel
    assert payload[41 + n + 24] == 1  # right driver_fault
    assert struct.unpack_from("<2b", payload, 74 + n) == (0, -1)
    assert jm.Feedback.decode(payload) == fb


def test_status_layout_and_roundtrip() -> None:
    st = jm.Status(jm.Header(1, jm.Time(5, 6), "x"), "abc123", (100, 5), (20, 7), True, True, True,
                   26.5, 12.0, 5.0, 1.0, 0.5, 2.0, 3.5, 4.0, 12.75)
    payload = st.encode()
    assert len(payload) == 79 + 1 + 6
    assert struct.unpack_from("<3?", payload, 36 + 1 + 6) == (True, True, True)
    assert struct.unpack_from("<d", payload, 71 + 1 + 6)[0] == 12.75
    assert jm.Status.decode(payload) == st


def test_topic_info_and_log_roundtrip() -> None:
    info = jm.TopicInfo(140, "/feedback", "jackal_msgs/Feedback", jm.MD5_FEEDBACK, 1024)
    assert jm.TopicInfo.decode(info.encode()) == info and info.name == "feedback"
    log = jm.Log(2, "motor hot")
    assert jm.Log.decode(log.encode()) == log


def test_time_conversions() -> None:
    t = jm.Time.from_ns(1_700_000_000_500_000_000)
    assert (t.sec, t.nsec) == (1700000000, 500000000) and t.to_ns() == 1_700_000_000_500_000_000


@pytest.mark.parametrize("cls,payload", [
    (jm.Drive, b"\x00\x00\x00"),
    (jm.Drive, b"\x00" * 10),
    (jm.Time, b"\x00" * 7),
    (jm.Bool, b""),
    (jm.TopicInfo, b"\x64\x00\xff\xff\xff\x7f"),  # a string length past the payload
    (jm.Feedback, b"\x00" * 75),
    (jm.Feedback, b"\x00" * 77),
    (jm.Status, b"\x00" * 78),
    (jm.Log, b"\x01"),
])
def test_malformed_payloads_raise_decode_errors(cls, payload: bytes) -> None:
    with pytest.raises(jm.RosDecodeError):
        cls.decode(payload)


def test_non_finite_floats_decode_as_floats_for_the_driver_to_reject() -> None:
    payload = struct.pack("<b2f", 0, math.nan, math.inf)
    d = jm.Drive.decode(payload)
    assert math.isnan(d.left) and math.isinf(d.right)


def test_imu_layout_and_roundtrip() -> None:
    imu = jm.Imu(jm.Header(7, jm.Time(3, 500), "imu_link"), angular_velocity=(0.01, -0.02, 0.3),
                 linear_acceleration=(0.1, 0.0, 9.81))
    data = imu.encode()
    assert len(data) == 312 + len("imu_link")  # §5.7
    assert jm.Imu.decode(data) == imu
    with pytest.raises(jm.RosDecodeError):
        jm.Imu.decode(data[:-8])
