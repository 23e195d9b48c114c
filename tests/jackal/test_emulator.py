"""The MCU emulator on a real pty, ticked by hand on its own clock (as the simulator does), with
a pyserial host at the other end: ros_lib handshake order, rates, time sync, timeouts, faults."""

from __future__ import annotations

import math
import os
import struct
from pathlib import Path

import pytest
import serial

from retrace.jackal import jackal_messages as jm
from retrace.jackal import rosserial
from retrace.jackal.emulator import EmulatorConfig, McuEmulator
from retrace.jackal.rosserial import FrameParser, encode_frame
from retrace.jackal.wheel_model import FirstOrderWheels

CONFIG = EmulatorConfig(feedback_id=140, status_id=141, cmd_drive_id=110, wifi_id=111)


class Host:
    """The test's end of the pty: writes frames, collects (time, frame) as the emulator ticks."""

    def __init__(self, emu: McuEmulator, link: Path) -> None:
        self.emu = emu
        self.port = serial.Serial(str(link), 115200, timeout=0)
        self.parser = FrameParser()
        self.frames: list[tuple[float, rosserial.Frame]] = []

    def send(self, topic: int, payload: bytes = b"") -> None:
        self.port.write(encode_frame(topic, payload))

    def run(self, t0: float, t1: float, dt: float = 0.002) -> None:
        t = t0
        while t < t1 - 1e-9:
            self.emu.tick(t)
            self.frames += [(t, f) for f in self.parser.feed(self.port.read(65536))]
            t += dt

    def on(self, topic: int, since: float = -1.0) -> list[tuple[float, rosserial.Frame]]:
        return [(t, f) for t, f in self.frames if f.topic_id == topic and t >= since]


@pytest.fixture
def rig(tmp_path: Path):
    emu = McuEmulator(FirstOrderWheels(tau_s=0.05), CONFIG)
    link = tmp_path / "jackal"
    emu.open(str(link))
    host = Host(emu, link)
    try:
        yield emu, host
    finally:
        host.port.close()
        emu.stop()


def handshake(host: Host, t: float = 0.0) -> None:
    host.send(0)
    host.run(t, t + 0.01)


def test_link_points_to_a_pty_and_vanishes_on_stop(tmp_path: Path) -> None:
    emu = McuEmulator(FirstOrderWheels())
    link = tmp_path / "jackal"
    path = emu.open(str(link))
    assert os.readlink(link) == path and path.startswith("/dev/pts/")
    emu.stop()
    assert not link.exists()


def test_handshake_order_and_nothing_before_it(rig) -> None:
    emu, host = rig
    host.run(0.0, 0.5)
    assert host.frames == []  # no publishing on ids ≥ 100 before a topic request
    handshake(host, 0.5)
    topics = [f.topic_id for _, f in host.frames]
    assert topics[:7] == [10, 0, 0, 0, 0, 1, 1]
    infos = [jm.TopicInfo.decode(f.payload) for _, f in host.frames[1:7]]
    assert [(i.name, i.topic_id) for i in infos] == [
        ("feedback", 140), ("status", 141), ("imu/data_raw", 127), ("navsat/nmea_sentence", 128),
        ("cmd_drive", 110), ("wifi_connected", 111)]
    assert all(i.buffer_size == 512 for i in infos)
    assert infos[4].md5sum == jm.MD5_DRIVE and infos[0].md5sum == jm.MD5_FEEDBACK
    assert emu.configured


def test_feedback_at_50_hz_status_at_1_hz_and_time_requests(rig) -> None:
    emu, host = rig
    handshake(host)
    host.run(0.01, 12.0, dt=0.004)  # the host never answers the time requests
    feedback = host.on(140, since=0.01)
    fb_times = [t for t, _ in feedback]
    before = [t for t in fb_times if t < 11.0]
    assert len(before) == pytest.approx(50 * 11.0, abs=3)
    status_times = [t for t, _ in host.on(141)]
    assert len([t for t in status_times if t < 11.0]) == pytest.approx(11, abs=1)
    requests = [t for t, _ in host.on(10)]
    assert requests[0] < 0.01 and requests[1] == pytest.approx(2.5, abs=0.01)
    # 11 s without a time reply: unconfigured, silent
    assert not emu.configured and max(fb_times) < 11.1


def test_time_replies_keep_it_configured_and_set_its_stamps(rig) -> None:
    emu, host = rig
    handshake(host)
    for k in range(6):
        host.send(10, jm.Time(1_700_000_000 + k * 3, 0).encode())
        host.run(k * 3.0 + 0.01, (k + 1) * 3.0)
    assert emu.configured
    _, last = host.on(140)[-1]
    stamp = jm.Feedback.decode(last.payload).header.stamp
    assert 1_700_000_015 <= stamp.sec <= 1_700_000_018


def test_drive_moves_the_wheels_with_a_lag_then_times_out(rig) -> None:
    records = []
    emu, host = rig
    emu.on_drive = lambda t, left, right: records.append((t, left, right))
    handshake(host)
    host.send(110, jm.Drive(jm.MODE_VELOCITY, 5.0, -2.0).encode())
    host.run(0.01, 0.3)
    fb = [jm.Feedback.decode(f.payload) for _, f in host.on(140)]
    t_fb, t_drive = host.on(140)[-1][0], records[0][0]
    lag = 1.0 - math.exp(-(t_fb - t_drive) / 0.05)  # first-order response from rest
    assert fb[-1].left.measured_velocity == pytest.approx(5.0 * lag, rel=1e-5)
    assert fb[-1].right.measured_velocity == pytest.approx(-2.0 * lag, rel=1e-5)
    assert fb[-1].actual_mode == jm.MODE_VELOCITY == fb[-1].commanded_mode
    assert fb[-1].left.measured_travel > fb[-5].left.measured_travel
    host.run(0.3, 1.0)  # > 0.5 s without cmd_drive
    zero = [a for a in emu.applied_targets() if a.reason == "timeout"]
    assert zero and zero[0].time_s == pytest.approx(0.51, abs=0.01)
    assert jm.Feedback.decode(host.on(140)[-1][1].payload).actual_mode == jm.MODE_NONE
    assert records[0][1:] == (5.0, -2.0) and records[-1][1:] == (0.0, 0.0)


def test_pwm_and_none_modes(rig) -> None:
    emu, host = rig
    handshake(host)
    host.send(110, jm.Drive(jm.MODE_PWM, 0.5, -2.0).encode())
    host.run(0.01, 0.05)
    assert emu.applied_targets()[-1].left_radps == pytest.approx(10.0)
    assert emu.applied_targets()[-1].right_radps == pytest.approx(-20.0)
    host.send(110, jm.Drive(jm.MODE_NONE, 9.0, 9.0).encode())
    host.run(0.05, 0.08)
    assert emu.applied_targets()[-1].left_radps == 0.0


def test_raw_mode_passes_control_bytes_unchanged(rig) -> None:
    emu, host = rig
    handshake(host)
    # a payload full of bytes a cooked tty would eat or translate (docs/jackal-rosserial.md §10 pitfall)
    value = struct.unpack("<f", bytes((0x0A, 0x0D, 0x11, 0x13)))[0]
    other = struct.unpack("<f", bytes((0x03, 0x7F, 0x04, 0x41)))[0]
    host.send(110, jm.Drive(jm.MODE_VELOCITY, value, other).encode())
    host.run(0.01, 0.03)
    assert emu.counts["checksum_errors_in"] == 0 and emu.counts["drive_frames"] == 1
    assert emu.targets_radps == (value, other)


def test_estop_publishes_status_at_once_and_zeros_the_wheels(rig) -> None:
    emu, host = rig
    handshake(host)
    host.send(110, jm.Drive(jm.MODE_VELOCITY, 5.0, 5.0).encode())
    host.run(0.01, 0.3)
    emu.faults.estop = True
    host.run(0.3, 0.31)
    _, frame = host.on(141, since=0.3)[0]
    status = jm.Status.decode(frame.payload)
    assert status.driver_external_stop_stopped and not status.drivers_active
    assert emu.applied_targets()[-1].reason == "estop" and emu.applied_targets()[-1].left_radps == 0.0
    host.send(110, jm.Drive(jm.MODE_VELOCITY, 5.0, 5.0).encode())
    host.run(0.31, 0.4)
    assert emu.applied_targets()[-1].left_radps == 0.0  # commands ignored while stopped
    assert jm.Feedback.decode(host.on(140)[-1][1].payload).actual_mode == jm.MODE_NONE


def test_output_faults_reach_the_host_parser(rig) -> None:
    emu, host = rig
    handshake(host)
    emu.faults.corrupt_length_checksum = 2
    emu.faults.corrupt_body_checksum = 3
    host.run(0.01, 0.2)
    assert host.parser.counts["length_checksum_errors"] == 2
    assert host.parser.counts["body_checksum_errors"] == 3
    emu.faults.split_frames = 1
    n = len(host.on(140))
    emu.tick(0.2)
    assert len(host.parser.feed(host.port.read(4096))) == 0 and host.parser.pending_bytes > 0
    host.run(0.202, 0.21)
    assert len(host.on(140)) > n
    emu.faults.unknown_topic_frames = 2
    emu.faults.garbage_before_frames = 3
    host.run(0.21, 0.4)
    assert len(host.on(250)) == 2 and host.parser.counts["garbage_bytes"] > 0


def test_md5_mismatch_ignored_requests_and_silence(rig) -> None:
    emu, host = rig
    emu.faults.md5_mismatch = {"feedback"}
    emu.faults.ignore_topic_requests = 1
    handshake(host)
    assert host.frames == [] and emu.counts["topic_requests_ignored"] == 1
    handshake(host, 0.01)
    info = jm.TopicInfo.decode(host.on(0)[0][1].payload)
    assert info.name == "feedback" and info.md5sum != jm.MD5_FEEDBACK
    emu.faults.silent = True
    n = len(host.frames)
    host.send(0)
    host.run(0.02, 1.0)
    assert len(host.frames) == n


def test_encoder_jump_shows_in_travel(rig) -> None:
    emu, host = rig
    handshake(host)
    host.run(0.01, 0.05)
    emu.faults.jump_encoders(100.0, 0.0)
    host.run(0.05, 0.1)
    fb = jm.Feedback.decode(host.on(140)[-1][1].payload)
    assert fb.left.measured_travel == pytest.approx(100.0) and fb.right.measured_travel == 0.0


def test_incomplete_host_frame_is_dropped_after_20_ms(rig) -> None:
    emu, host = rig
    handshake(host)
    frame = encode_frame(110, jm.Drive(0, 3.0, 3.0).encode())
    host.port.write(frame[:6])
    host.run(0.01, 0.05)
    host.port.write(frame[6:])  # too late: ros_lib has reset its parser
    host.run(0.05, 0.07)
    assert emu.counts["frame_timeouts"] == 1 and emu.counts["drive_frames"] == 0
