"""``retrace replay`` as a real process: damaged files, time window and key filters, pause /
step / resume over the control service, and as-fast-as-possible replay with back-pressure."""

from __future__ import annotations

import os
import subprocess
import sys
import time

import numpy as np
import pytest

from retrace import messages
from retrace.recording.reader import RecordingReader
from retrace.recording.writer import RecordingWriter
from tests.conftest import ROOT, wait_for
from tests.recording.recording_helpers import Collector, process_state
from tests.recording.test_files import T0, frame, odom

pytestmark = pytest.mark.slow


def odometry_recording(path, count: int) -> None:
    """``count`` odometry messages at 50 Hz from T0."""
    w = RecordingWriter(path, fsync=False)
    for i in range(count):
        w.add("retrace/r1/odom", odom(i + 1, T0 + i * 20_000_000), T0 + i * 20_000_000)
    w.close()


def test_damaged_recording_replays_the_readable_rest(processes, bus, tmp_path):
    path = tmp_path / "damaged.mcap"
    w = RecordingWriter(path, chunk_bytes=2048, fsync=False)
    for i in range(1, 121):
        t = T0 + i * 20_000_000
        w.add("retrace/r1/odom", odom(i, t), t)
        if i == 50:  # declares itself an odometry message but lacks its fields
            w.add("retrace/r1/odom", messages.encode(messages.Ping(1, t, "")).replace(b"Ping", b"Pong"), t)
        if i % 10 == 0:
            w.add("retrace/r1/camera/image", frame(i // 10, t), t)
    w.close()
    data = bytearray(path.read_bytes())
    data[len(data) * 11 // 20:len(data) * 11 // 20 + 8] = b"\x00" * 8  # damage a chunk past the middle
    damaged = tmp_path / "damaged2.mcap.part"
    damaged.write_bytes(bytes(data[: len(data) * 4 // 5]))  # and tear off the end
    readable = [m for m in RecordingReader(damaged).messages() if messages.peek_type(m.data) != "retrace.Pong"]
    collector = Collector(bus, bus.keys.all_data)
    replay = processes.start("replay", str(damaged), "--rate", "0")
    assert replay.wait(60) == 0, processes.log_of(replay)
    assert wait_for(lambda: collector.count() >= len(readable), 5)
    got = collector.snapshot()
    assert [p for _, p, _ in got] == [m.data for m in readable]
    log = processes.log_of(replay)
    assert "offset" in log and ("truncated" in log or "ends" in log)
    assert "did not decode" in log


def test_window_key_filter_and_rate(processes, bus, tmp_path):
    path = tmp_path / "run.mcap"
    w = RecordingWriter(path, fsync=False)
    for i in range(200):  # 4 s at 50 Hz
        t = T0 + i * 20_000_000
        w.add("retrace/r1/odom", odom(i + 1, t), t)
        if i % 5 == 0:
            w.add("retrace/r1/camera/image", frame(i // 5 + 1, t), t)
    w.close()
    collector = Collector(bus, bus.keys.all_data)
    replay = processes.start("replay", str(path), "--start", "1", "--end", "2", "-k", "odom", "--rate", "2")
    assert replay.wait(60) == 0, processes.log_of(replay)
    assert wait_for(lambda: collector.count() >= 50, 5)
    got = collector.snapshot()
    assert {k.rsplit("/", 1)[-1] for k, _, _ in got} == {"odom"}
    seqs = [messages.decode(messages.WheelOdometry, p).seq for _, p, _ in got]
    assert seqs == list(range(51, 101))  # [1 s, 2 s) of the recording
    span_s = (got[-1][2] - got[0][2]) / 1e9
    assert 0.4 < span_s < 0.75  # 0.98 s of recording at rate 2


def test_pause_step_resume_over_the_control_service(processes, bus, bus_env, tmp_path):
    path = tmp_path / "run.mcap"
    odometry_recording(path, 50)
    collector = Collector(bus, bus.keys.all_data)
    replay = processes.start("replay", str(path), "--start-paused")
    assert wait_for(lambda: process_state(bus, "replay") == "playing", 20), processes.log_of(replay)

    def control(*args: str) -> str:
        out = subprocess.run([sys.executable, "-m", "retrace", "replay-control", *args], cwd=ROOT,
                             env={**os.environ, **bus_env}, capture_output=True, text=True, timeout=30)
        assert out.returncode == 0, out.stderr
        return out.stdout

    time.sleep(0.3)
    assert collector.count() == 0
    assert "state=paused" in control("step", "3")
    assert wait_for(lambda: collector.count() == 3, 5)
    time.sleep(0.3)
    assert collector.count() == 3
    assert "state=playing" in control("resume")
    assert replay.wait(30) == 0, processes.log_of(replay)
    assert wait_for(lambda: collector.count() == 50, 5)
    seqs = [messages.decode(messages.WheelOdometry, p).seq for _, p, _ in collector.snapshot()]
    assert seqs == list(range(1, 51))


def test_as_fast_as_possible_pushes_back_instead_of_dropping(processes, bus, tmp_path):
    path = tmp_path / "frames.mcap"
    base = np.random.default_rng(1).integers(0, 255, (480, 640, 3), dtype=np.uint8)
    w = RecordingWriter(path, fsync=False)
    for i in range(60):
        t = T0 + i * 33_333_333
        img = messages.Image(i + 1, t, "camera", 640, 480, "bgr8", np.roll(base, i, axis=1).tobytes())
        w.add("retrace/r1/camera/image", messages.encode(img), t)
    w.close()
    received: list[int] = []

    def slow(message: messages.Image) -> None:  # a consumer slower than the replay
        time.sleep(0.01)
        received.append(message.seq)

    bus.subscribe("camera/image", messages.Image, slow)
    replay = processes.start("replay", str(path), "--rate", "0")
    assert replay.wait(60) == 0, processes.log_of(replay)
    assert wait_for(lambda: len(received) == 60, 10)
    assert received == list(range(1, 61))


def test_loop_starts_over_until_stopped(processes, bus, tmp_path):
    import signal

    path = tmp_path / "short.mcap"
    odometry_recording(path, 10)
    collector = Collector(bus, bus.keys.all_data)
    replay = processes.start("replay", str(path), "--loop", "--rate", "4")
    assert wait_for(lambda: collector.count() >= 25, 20), processes.log_of(replay)
    replay.send_signal(signal.SIGTERM)
    assert replay.wait(20) == 0
    seqs = [messages.decode(messages.WheelOdometry, p).seq for _, p, _ in collector.snapshot()]
    assert seqs[:20] == list(range(1, 11)) * 2
