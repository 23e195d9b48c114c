"""The host session state machine without I/O: handshake with announced ids, md5 refusal,
retries, loss of sync, TopicInfo outside a handshake, and random frames thrown at it."""

from __future__ import annotations

import random

from retrace.jackal import jackal_messages as jm
from retrace.jackal import rosserial
from retrace.jackal.host_session import HANDSHAKING, REFUSED, SYNCED, HostSession, SessionConfig
from retrace.jackal.rosserial import Frame, FrameParser


def announce(session: HostSession, now_s: float, drive_id: int = 110, feedback_id: int = 140,
             drive_md5: str = jm.MD5_DRIVE) -> None:
    """What ros_lib answers to a topic request, fed to the session."""
    frames = [Frame(10, jm.Time().encode())]
    for kind, tid, spec, md5 in ((0, feedback_id, jm.FEEDBACK, jm.MD5_FEEDBACK), (0, 141, jm.STATUS, jm.MD5_STATUS),
                                 (1, drive_id, jm.CMD_DRIVE, drive_md5),
                                 (1, 111, jm.WIFI_CONNECTED, jm.MD5_BOOL)):
        frames.append(Frame(kind, jm.TopicInfo(tid, spec.name, spec.message_type, md5).encode()))
    for f in frames:
        session.on_frame(f, now_s, 1_000_000_000)


def feedback_frame(topic: int = 140) -> Frame:
    return Frame(topic, jm.Feedback(jm.Header(), jm.DriveFeedback(), jm.DriveFeedback()).encode())


def test_handshake_learns_ids_and_frames_drives_on_them() -> None:
    s = HostSession()
    assert s.begin(0.0) == [rosserial.encode_frame(0)]
    assert s.drive_frame(1.0, 1.0) is None  # no session, no drive
    announce(s, 0.1, drive_id=222)
    assert s.state == SYNCED and s.drive_topic_id == 222
    frame = FrameParser().feed(s.drive_frame(5.0, -5.0))[0]
    assert frame.topic_id == 222 and jm.Drive.decode(frame.payload) == jm.Drive(0, 5.0, -5.0)
    assert FrameParser().feed(s.wifi_frame(True))[0].topic_id == 111


def test_time_requests_are_answered_with_the_given_time() -> None:
    s = HostSession()
    s.begin(0.0)
    r = s.on_frame(Frame(10, jm.Time().encode()), 0.0, 1_700_000_000_500_000_000)
    assert r.writes == [bytes.fromhex("FF FE 08 00 F7 0A 00 00 F1 53 65 00 65 CD 1D FD")]


def test_md5_mismatch_refuses_and_retries() -> None:
    s = HostSession(SessionConfig(refused_retry_s=2.0))
    s.begin(0.0)
    announce(s, 0.1, drive_md5="0" * 32)
    assert s.state == REFUSED and s.mismatches == ("cmd_drive",)
    assert s.drive_frame(0.0, 0.0) is None  # not even zeros
    assert s.poll(1.0) == []
    assert s.poll(2.1) == [rosserial.encode_frame(0)]  # asks again
    announce(s, 2.2)
    assert s.state == SYNCED and s.mismatches == ()


def test_retries_the_request_and_resyncs_on_silence() -> None:
    s = HostSession(SessionConfig(request_retry_s=1.0, silence_s=1.0, sync_timeout_s=5.0))
    s.begin(0.0)
    assert s.poll(0.5) == [] and s.poll(1.0) == [rosserial.encode_frame(0)]
    announce(s, 1.1)
    for i in range(50):
        s.on_frame(feedback_frame(), 1.1 + i * 0.02, 0)
    assert s.poll(2.0) == [] and s.synced
    assert not s.feedback_stale(2.09) and s.feedback_stale(2.2)
    writes = s.poll(3.2)  # > 1 s without Feedback
    assert s.state == HANDSHAKING and writes[-1] == rosserial.encode_frame(0)
    assert jm.Drive.decode(FrameParser().feed(writes[0])[0].payload) == jm.Drive(0, 0.0, 0.0)
    assert s.counts["lost_silence"] == 1


def test_sync_timeout_needs_both_clocks() -> None:
    s = HostSession(SessionConfig(silence_s=100.0, sync_timeout_s=5.0))
    s.begin(0.0)
    announce(s, 0.0)
    s.on_frame(feedback_frame(), 6.0, 0, clock_s=2.0)
    assert s.poll(6.0, clock_s=2.0) == []  # slow sim: only 2 s of its time went by
    assert s.poll(6.0, clock_s=5.5) and s.counts["lost_sync"] == 1


def test_topic_info_outside_a_handshake_is_ignored() -> None:
    s = HostSession(SessionConfig(topic_window_s=1.0))
    s.begin(0.0)
    announce(s, 0.1)
    s.on_frame(Frame(1, jm.TopicInfo(300, "cmd_drive", "jackal_msgs/Drive", jm.MD5_DRIVE).encode()), 5.0, 0)
    assert s.drive_topic_id == 110 and s.counts["unexpected_topic_info"] == 1


def test_feedback_only_decoded_on_the_announced_id() -> None:
    s = HostSession()
    s.begin(0.0)
    announce(s, 0.1, feedback_id=150)
    assert s.on_frame(feedback_frame(125), 0.2, 0).messages == []  # the stock id means nothing
    assert isinstance(s.on_frame(feedback_frame(150), 0.2, 0).messages[0], jm.Feedback)
    r = s.on_frame(Frame(150, b"\x00" * 10), 0.3, 0)
    assert r.error and s.counts["decode_errors"] == 1


def test_random_frames_never_raise_and_never_unlock_driving() -> None:
    rng = random.Random(3)
    s = HostSession()
    s.begin(0.0)
    t = 0.0
    for _ in range(5000):
        topic = rng.choice([0, 1, 7, 10, 100, 125, 126, rng.randrange(0x10000)])
        payload = bytes(rng.randrange(256) for _ in range(rng.randrange(0, 120)))
        s.on_frame(Frame(topic, payload), t, 0)
        s.poll(t)
        t += 0.001
        assert s.state in (HANDSHAKING, REFUSED)  # random bytes never form a valid cmd_drive answer
        assert s.drive_frame(1.0, 1.0) is None
    assert s.counts["decode_errors"] > 1000


def imu_frame(topic: int = 142) -> Frame:
    return Frame(topic, jm.Imu(jm.Header(), angular_velocity=(0.0, 0.0, 0.5)).encode())


def test_a_lost_status_topic_info_is_asked_for_again_while_driving() -> None:
    """One corrupted frame in the handshake loses the status TopicInfo: the session drives (it has
    cmd_drive and feedback) but asks for the topics again every second until status is announced."""
    s = HostSession(SessionConfig(request_retry_s=1.0, silence_s=100.0, sync_timeout_s=100.0))
    s.begin(0.0)
    s.on_frame(Frame(0, jm.TopicInfo(140, "feedback", jm.FEEDBACK.message_type, jm.MD5_FEEDBACK).encode()), 0.1, 0)
    s.on_frame(Frame(1, jm.TopicInfo(110, "cmd_drive", jm.CMD_DRIVE.message_type, jm.MD5_DRIVE).encode()), 0.1, 0)
    assert s.synced and s.drive_frame(1.0, 1.0) is not None
    assert s.missing == ("status",)
    status = Frame(141, jm.Status(jm.Header()).encode())
    assert s.on_frame(status, 0.2, 0).messages == []  # an id nobody announced: not decoded
    assert s.poll(0.9) == []
    assert s.poll(1.0) == [rosserial.encode_frame(0)]  # asks again, still driving
    assert s.synced and s.drive_topic_id == 110 and s.counts["topic_rerequests"] == 1
    announce(s, 1.05)  # the MCU answers with every topic
    assert s.missing == () and isinstance(s.on_frame(status, 1.1, 0).messages[0], jm.Status)
    assert s.poll(2.5) == [] and s.counts["topic_rerequests"] == 1


def test_an_imu_with_the_wrong_md5_is_not_decoded() -> None:
    """imu/data_raw announced with an md5 that is not sensor_msgs/Imu's: its frames are not
    decoded (their layout is unknown), the mismatch is reported, driving goes on."""
    s = HostSession(SessionConfig(wanted=("status", "imu/data_raw")))
    s.begin(0.0)
    announce(s, 0.1)
    s.on_frame(Frame(0, jm.TopicInfo(142, jm.IMU.name, jm.IMU.message_type, "0" * 32).encode()), 0.1, 0)
    assert s.synced and s.mismatches == ("imu/data_raw",) and s.missing == ()
    assert s.on_frame(imu_frame(), 0.2, 0).messages == [] and s.counts["imu_frames"] == 0
    assert s.drive_frame(1.0, 1.0) is not None
    s.on_frame(Frame(0, jm.TopicInfo(142, jm.IMU.name, jm.IMU.message_type, jm.MD5_IMU).encode()), 0.3, 0)
    assert s.mismatches == () and isinstance(s.on_frame(imu_frame(), 0.4, 0).messages[0], jm.Imu)
