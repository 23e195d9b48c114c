"""``retrace sim`` and ``retrace camera --source sim --sim-time`` as real processes on a real bus,
and the real driver moving the simulated robot over the emulated MCU's pty."""

from __future__ import annotations

import math
import os
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from retrace import messages
from retrace.bus import keys
from tests.conftest import wait_for


class Collector:
    """Thread-safe lists of received messages per stream."""

    def __init__(self) -> None:
        self.lock = threading.Lock()
        self.items: dict[str, list[messages.Message]] = {}

    def callback(self, name: str):
        def on_message(msg: messages.Message) -> None:
            with self.lock:
                self.items.setdefault(name, []).append(msg)
        return on_message

    def get(self, name: str) -> list:
        with self.lock:
            return list(self.items.get(name, []))


def _drive(bus, collector: Collector, vx: float, omega: float, sim_seconds: float, source: str) -> None:
    """Publish a 20 Hz VelocityCommand stream stamped with sim time for ``sim_seconds`` of sim time."""
    pub = bus.publisher(keys.CMD_VEL, messages.VelocityCommand, command=True)
    clock = collector.get("clock")
    start_ns = clock[-1].stamp_ns
    deadline = time.monotonic() + 30
    while time.monotonic() < deadline:
        now_ns = collector.get("clock")[-1].stamp_ns
        if now_ns - start_ns >= sim_seconds * 1e9:
            return
        pub.put(messages.VelocityCommand(pub.next_seq(), now_ns, "", vx, omega, source))
        time.sleep(0.05)
    raise AssertionError("sim clock did not advance")


def test_sim_and_camera_processes_publish_truth_clock_and_images(processes, bus) -> None:
    collector = Collector()
    bus.subscribe(keys.SIM_GROUND_TRUTH, messages.GroundTruth, collector.callback("truth"))
    bus.subscribe(keys.SIM_CLOCK, messages.Clock, collector.callback("clock"))
    bus.subscribe(keys.CAMERA_IMAGE, messages.Image, collector.callback("image"))
    sim = processes.start("sim", "--direct", "--rate", "2", "--seed", "4", "--terrain", "indoor")
    cam = processes.start("camera", "--source", "sim", "--sim-time", "--rate-hz", "10", "--appearance-seed", "1")
    assert wait_for(lambda: len(collector.get("image")) >= 3, 40), processes.log_of(sim) + processes.log_of(cam)
    start = collector.get("truth")[-1]
    _drive(bus, collector, 0.5, 0.0, 2.0, "test")
    assert wait_for(lambda: collector.get("truth")[-1].vx_mps < 0.01, 20)  # command timeout stops it
    truth, clock, images = collector.get("truth"), collector.get("clock"), collector.get("image")
    end = truth[-1]
    # the robot moved along its heading (the route's first leg is +x) by about 2 s × 0.5 m/s
    assert 0.6 < end.x_m - start.x_m < 1.2 and abs(end.y_m - start.y_m) < 0.15
    assert end.frame_id == "world" and end.terrain == "indoor"
    stamps = [c.stamp_ns for c in clock]
    assert stamps == sorted(stamps) and stamps[0] >= 1_000_000_000 and clock[-1].rate == 2.0
    truth_stamps = {t.stamp_ns for t in truth}
    assert all(img.width == 115 and img.height == 44 and img.encoding == "mono8" for img in images)
    assert sum(img.stamp_ns in truth_stamps for img in images) >= len(images) - 2  # stamped with the pose
    frames = [np.frombuffer(img.data, np.uint8) for img in images[-3:]]
    assert frames[0].std() > 5 and not np.array_equal(frames[0], frames[-1])
    # about 10 images per sim second (the camera ticks on sim time; allow a loaded machine to drop some)
    span_s = (images[-1].stamp_ns - images[0].stamp_ns) / 1e9
    assert len(images) <= 10 * span_s + 3


@pytest.mark.skipif(not os.path.exists("/dev/ptmx"), reason="needs ptys")
def test_real_driver_drives_the_simulated_robot_over_the_pty(processes, bus, tmp_path: Path) -> None:
    link = tmp_path / "jackal"
    collector = Collector()
    bus.subscribe(keys.SIM_GROUND_TRUTH, messages.GroundTruth, collector.callback("truth"))
    bus.subscribe(keys.SIM_CLOCK, messages.Clock, collector.callback("clock"))
    bus.subscribe(keys.ODOM, messages.WheelOdometry, collector.callback("odom"))
    sim = processes.start("sim", "--pty-link", str(link), "--seed", "2", "--terrain", "indoor",
                          "--start-pose", "2.0,5.0,1.5707963")
    assert wait_for(link.exists, 20), processes.log_of(sim)
    driver = processes.start("jackal-driver", "--port", str(link), "--sim-time")
    assert wait_for(lambda: len(collector.get("odom")) > 5, 30), processes.log_of(sim) + processes.log_of(driver)
    start = collector.get("truth")[-1]
    assert abs(start.x_m - 2.0) < 1e-6 and abs(start.y_m - 5.0) < 1e-6
    _drive(bus, collector, 0.4, 0.0, 2.5, "teleop")
    assert wait_for(lambda: abs(collector.get("truth")[-1].vx_mps) < 0.01, 20)  # watchdog stopped it
    moved = collector.get("truth")[-1]
    # heading +y: it went north about 2.5 s × 0.4 m/s (less the lag), hardly sideways
    assert 0.6 < moved.y_m - start.y_m < 1.2, (start, moved)
    assert abs(moved.x_m - start.x_m) < 0.1
    odom = collector.get("odom")[-1]
    assert 0.6 < math.hypot(odom.x_m, odom.y_m) < 1.3  # the driver's wheel odometry saw it too
    _drive(bus, collector, 0.0, 1.0, 1.5, "teleop")
    assert wait_for(lambda: abs(collector.get("truth")[-1].omega_radps) < 0.01, 20)
    turned = collector.get("truth")[-1]
    assert 0.6 < turned.yaw_rad - moved.yaw_rad < 1.8  # CCW positive


def test_a_simulated_camera_latency_delays_frames_but_keeps_their_pose_stamps(processes, bus) -> None:
    """--latency-ms 100: each frame still carries the stamp of the pose it shows, and reaches the bus
    about 100 ms of sim time after it (the planner meets frames as a real camera gives them)."""
    clock: list[int] = []
    seen: list[tuple[int, int]] = []  # (image stamp, newest clock stamp when it arrived)
    truth = Collector()
    bus.subscribe(keys.SIM_CLOCK, messages.Clock, lambda c: clock.append(c.stamp_ns))
    bus.subscribe(keys.SIM_GROUND_TRUTH, messages.GroundTruth, truth.callback("truth"))
    bus.subscribe(keys.CAMERA_IMAGE, messages.Image, lambda img: seen.append((img.stamp_ns, clock[-1] if clock else 0)))
    sim = processes.start("sim", "--direct", "--rate", "2", "--seed", "4", "--terrain", "indoor")
    cam = processes.start("camera", "--source", "sim", "--sim-time", "--rate-hz", "10", "--latency-ms", "100")
    assert wait_for(lambda: len(seen) >= 25, 40), processes.log_of(sim) + processes.log_of(cam)
    frames = seen[3:]
    lags_ms = sorted((rx - stamp) / 1e6 for stamp, rx in frames)
    assert 90 <= lags_ms[len(lags_ms) // 2] <= 140, lags_ms
    truth_stamps = {t.stamp_ns for t in truth.get("truth")}
    assert sum(stamp in truth_stamps for stamp, _ in frames) >= len(frames) - 2
    stamps = [stamp for stamp, _ in frames]
    periods_s = np.diff(stamps) / 1e9
    assert stamps == sorted(stamps) and 0.08 <= float(np.median(periods_s)) <= 0.12  # still 10 Hz
