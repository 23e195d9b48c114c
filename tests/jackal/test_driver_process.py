"""The driver as its own OS process against the emulator on a real pty (emulator in this process).

Every timing is measured where it matters: at the emulator, when it hands targets to its wheels.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import random
import statistics
import struct
import threading
import time
from pathlib import Path

import msgpack
import pytest

from retrace import messages
from retrace.bus import keys
from retrace.jackal import jackal_messages as jm
from retrace.jackal.kinematics import wheel_speeds_from_twist
from tests.conftest import wait_for
from tests.jackal.conftest import ODD_IDS, CommandStream, drives_after

pytestmark = pytest.mark.slow

WATCHDOG_S = 0.25
DRIVE_PERIOD_S = 0.02


def start_driver(processes, link: Path, *extra: str):
    return processes.start("jackal-driver", "--port", str(link), *extra)


def wait_driving(emu, commands, vx: float, omega: float = 0.0, timeout_s: float = 15.0) -> tuple[float, float]:
    """Stream (vx, ω) until the emulator applies matching targets; return them."""
    since = time.monotonic()
    commands.set(vx, omega)
    expect = wheel_speeds_from_twist(vx, omega)

    def matching() -> bool:
        recent = drives_after(emu, max(since, time.monotonic() - 0.1))
        return any(abs(a.left_radps - expect[0]) < 1e-3 and abs(a.right_radps - expect[1]) < 1e-3
                   for a in recent)

    assert wait_for(matching, timeout_s), f"emulator never applied {expect}: {emu.applied_targets()[-3:]}"
    return expect


def test_handshake_kinematics_odometry_and_watchdog(emulators, processes, commands, driver_view, tmp_path):
    emu = emulators(ODD_IDS)
    driver = start_driver(processes, tmp_path / "jackal")
    # handshake with ids the driver cannot know in advance
    left, right = wait_driving(emu, commands, 0.5)
    assert left == pytest.approx(5.102, abs=1e-3) and right == pytest.approx(5.102, abs=1e-3)
    assert emu.counts["handshakes"] >= 1 and emu.counts["unknown_topic_frames_in"] == 0
    # a turning command: both sides per the inverse kinematics (ω·ws/2 split)
    left, right = wait_driving(emu, commands, 0.3, 0.8)
    assert right - left == pytest.approx(0.8 * 0.563385 / 0.098, rel=1e-4)
    # limits: 5 m/s is clamped to 2 m/s → 20.41 rad/s
    commands.set(3.0, 0.0)
    assert wait_for(lambda: any(abs(a.left_radps - 2.0 / 0.098) < 1e-3
                                for a in drives_after(emu, time.monotonic() - 0.1)), 5)
    assert max(a.left_radps for a in emu.applied_targets()) <= 2.0 / 0.098 + 1e-6
    # odometry flows at ≈ the feedback rate, in the odom frame, and moves forward
    n0, t0 = len(driver_view.odom), time.monotonic()
    time.sleep(1.0)
    rate = (len(driver_view.odom) - n0) / (time.monotonic() - t0)
    assert 30 < rate < 70
    last = driver_view.odom[-1]
    assert last.frame_id == "odom" and last.x_m > 0.5 and last.vx_mps > 1.0
    # watchdog, measured at the emulator: last command published → zero targets applied
    latencies = []
    for _ in range(3):
        wait_driving(emu, commands, 0.5)
        t_last = commands.pause()
        assert wait_for(lambda t=t_last: any(a.left_radps == 0.0 and a.right_radps == 0.0
                                             for a in drives_after(emu, t)), 3)
        t_zero = next(a.time_s for a in drives_after(emu, t_last) if a.left_radps == a.right_radps == 0.0)
        latencies.append(t_zero - t_last)
        # and it stays at zero: the driver keeps streaming zeros at 50 Hz
        time.sleep(0.2)
        later = drives_after(emu, t_zero)
        assert later and all(a.left_radps == a.right_radps == 0.0 for a in later)
        assert len([a for a in later if a.reason == "drive"]) >= 5
    print(f"watchdog latencies (s): {[round(x, 3) for x in latencies]}")
    assert min(latencies) > WATCHDOG_S - 0.05  # not tripping on fresh commands
    assert statistics.median(latencies) < WATCHDOG_S + DRIVE_PERIOD_S
    assert max(latencies) < WATCHDOG_S + 0.15  # a loaded machine may delay one
    assert driver_view.latest_status() is not None and driver_view.latest_status().watchdog_tripped
    counters = driver_view.counters()
    assert counters.get("handshakes", 0) >= 1 and counters.get("watchdog_trips", 0) >= 3
    assert counters.get("checksum_errors", 0) == 0
    assert driver.poll() is None


def test_injected_faults_are_counted_and_survived(emulators, processes, commands, driver_view, tmp_path):
    emu = emulators(ODD_IDS)
    driver = start_driver(processes, tmp_path / "jackal")
    wait_driving(emu, commands, 0.4)
    assert wait_for(lambda: len(driver_view.odom) > 10, 5)
    f = emu.faults
    f.corrupt_length_checksum = 5
    f.corrupt_body_checksum = 5
    f.garbage_before_frames = 10
    f.split_frames = 10
    assert wait_for(lambda: f.split_frames == 0 and f.garbage_before_frames == 0, 5)
    f.unknown_topic_frames = 3
    x_before = driver_view.odom[-1].x_m
    f.jump_encoders(50.0, -80.0)  # reset/rollover: must not teleport the pose
    assert wait_for(lambda: driver_view.counters().get("encoder_jumps", 0) >= 2, 5)
    recent = driver_view.odom[-60:]
    # unguarded, the jump would move x by 1.5 m and turn the robot by 22 rad
    assert max(abs(b.x_m - a.x_m) for a, b in itertools.pairwise(recent)) < 0.3
    assert all(abs(o.yaw_rad) < 0.05 for o in recent)
    assert wait_for(lambda: driver_view.odom[-1].x_m > x_before + 0.05, 3)  # still integrating
    counters = driver_view.counters()
    assert counters["checksum_errors"] >= 8  # a corrupted frame may hide inside garbage's fake header
    assert counters["resyncs"] >= 10 and counters["garbage_bytes"] > 0
    assert wait_for(lambda: driver_view.counters().get("unknown_topic_frames", 0) >= 3, 5)
    # stale / duplicated and malformed commands never reach the wheels
    stale_seq = commands.pub.next_seq() - 10
    commands.pub.put(messages.VelocityCommand(stale_seq, 0, "", 1.5, 0.0, "test"))
    nan_payload = msgpack.packb({"type": messages.VelocityCommand.SCHEMA, "v": 1, "seq": 10**9, "stamp_ns": 0,
                                 "frame_id": "", "vx_mps": float("nan"), "omega_radps": 0.0, "source": "x"})
    driver_view.bus.session.put(driver_view.bus.keys.data(keys.CMD_VEL), nan_payload)
    assert wait_for(lambda: driver_view.counters().get("rejected_commands", 0) >= 1
                    and driver_view.counters().get("rejected", 0) >= 1, 5)
    time.sleep(0.1)
    fast = wheel_speeds_from_twist(1.5, 0.0)[0]
    assert not any(abs(a.left_radps - fast) < 0.5 for a in emu.applied_targets())
    # still driving, with the right speeds, on the same session
    wait_driving(emu, commands, -0.3, 0.2)
    assert driver_view.latest_status().mcu_connected
    assert driver.poll() is None


def test_estop_driver_fault_and_mode_in_status(emulators, processes, commands, driver_view, tmp_path):
    emu = emulators(ODD_IDS)
    start_driver(processes, tmp_path / "jackal")
    wait_driving(emu, commands, 0.5)
    assert wait_for(lambda: driver_view.latest_status() and driver_view.latest_status().mode == "velocity", 5)
    emu.faults.estop = True
    assert wait_for(lambda: driver_view.latest_status().estop, 3)
    status = driver_view.latest_status()
    assert "estop" in status.faults and status.battery_v == pytest.approx(26.0)
    # the driver holds zero while e-stopped, even with commands streaming
    t = time.monotonic() + 0.1
    time.sleep(0.4)
    assert all(a.left_radps == 0.0 for a in drives_after(emu, t))
    assert wait_for(lambda: "mode_mismatch" in driver_view.latest_status().faults, 3)
    emu.faults.estop = False
    assert wait_for(lambda: not driver_view.latest_status().estop, 3)
    wait_driving(emu, commands, 0.5)  # ramps back up on fresh commands
    emu.faults.driver_fault_left = True
    assert wait_for(lambda: "driver_fault_left" in driver_view.latest_status().faults, 3)
    emu.faults.driver_fault_left = False
    emu.faults.overcurrent = True
    assert wait_for(lambda: "mode_mismatch" in driver_view.latest_status().faults, 3)


def test_md5_mismatch_refuses_to_drive_until_fixed(emulators, processes, commands, driver_view, tmp_path):
    emu = emulators(ODD_IDS)
    emu.faults.md5_mismatch = {"cmd_drive"}
    emu.faults.ignore_topic_requests = 1  # the driver must retry the request too
    start_driver(processes, tmp_path / "jackal")
    commands.set(0.5, 0.0)
    assert wait_for(lambda: emu.counts["handshakes"] >= 1, 10)
    assert wait_for(lambda: driver_view.latest_status() is not None
                    and "md5_mismatch:cmd_drive" in driver_view.latest_status().faults, 5)
    time.sleep(1.0)
    assert emu.counts["drive_frames"] == 0  # not even zeros on a mismatched layout
    assert emu.counts["topic_requests_ignored"] == 1
    assert driver_view.counters().get("md5_mismatches", 0) >= 1
    emu.faults.md5_mismatch = set()  # firmware fixed: the periodic re-request picks it up
    wait_driving(emu, commands, 0.5, timeout_s=8)


def test_recovers_from_silence_and_from_the_port_vanishing(emulators, processes, commands, driver_view,
                                                          tmp_path):
    link = tmp_path / "jackal"
    emu = emulators(ODD_IDS)
    driver = start_driver(processes, link)
    wait_driving(emu, commands, 0.5)
    # the MCU hangs: the driver notices the silence and handshakes again when it answers
    handshakes = emu.counts["handshakes"]
    emu.faults.silent = True
    assert wait_for(lambda: not driver_view.latest_status().mcu_connected, 5)
    assert "feedback_stale" in driver_view.latest_status().faults or \
        "no_session" in driver_view.latest_status().faults
    time.sleep(1.2)
    emu.faults.silent = False
    assert wait_for(lambda: emu.counts["handshakes"] > handshakes, 5)
    wait_driving(emu, commands, 0.2)
    assert wait_for(lambda: driver_view.latest_status().mcu_connected, 3)
    assert driver_view.counters().get("sessions_lost", 0) >= 1
    # the port disappears (USB unplugged) and comes back as a new device at the same path
    emu.stop()
    assert not link.exists()
    assert wait_for(lambda: "port_closed" in driver_view.latest_status().faults, 5)
    time.sleep(0.5)
    emu2 = emulators(ODD_IDS, link=link)
    wait_driving(emu2, commands, 0.3, timeout_s=10)
    assert wait_for(lambda: driver_view.latest_status().mcu_connected, 5)
    counters = driver_view.counters()
    assert counters["port_opens"] >= 2 and counters["port_errors"] >= 1
    assert driver.poll() is None
    # odometry continued across the new session (offsets re-latched, no jump to the new counters)
    xs = [o.x_m for o in driver_view.odom]
    assert max(abs(b - a) for a, b in itertools.pairwise(xs)) < 0.3


def test_time_sync_loss_unconfigures_and_the_driver_resyncs(emulators, processes, commands, driver_view,
                                                             tmp_path):
    """The unconfigure path (the MCU hears no time replies) and the host's sync timer (no time
    requests from the MCU), both with short timers so the test stays short."""
    config = dataclasses.replace(ODD_IDS, time_request_period_s=0.4, unconfigure_after_s=1.0)
    emu = emulators(config)
    start_driver(processes, tmp_path / "jackal", "--sync-timeout-s", "1.5")
    wait_driving(emu, commands, 0.3)
    emu.faults.ignore_time_replies = True  # → the emulator unconfigures and falls silent
    assert wait_for(lambda: emu.counts["unconfigured"] >= 1, 5)
    assert wait_for(lambda: driver_view.counters().get("lost_silence", 0) >= 1, 5)
    emu.faults.ignore_time_replies = False
    wait_driving(emu, commands, 0.4)
    emu.faults.stop_time_requests = True  # Feedback flows, but the sync timer runs out
    assert wait_for(lambda: driver_view.counters().get("lost_sync", 0) >= 1, 6)
    emu.faults.stop_time_requests = False
    wait_driving(emu, commands, 0.2)
    assert emu.counts["handshakes"] >= 3


def random_frame(rng: random.Random) -> tuple[int, bytes]:
    """A valid-looking frame: right framing, plausible topic ids, random or random-valued layouts."""
    topic = rng.choice([0, 1, 7, 10, ODD_IDS.feedback_id, ODD_IDS.status_id, ODD_IDS.imu_id,
                        rng.randrange(100, 300), rng.randrange(0, 0xFFFF)])
    kind = rng.randrange(4)
    if kind == 0:
        return topic, bytes(rng.randrange(256) for _ in range(rng.randrange(0, 200)))
    if kind == 1:  # a Feedback layout with random float32 bit patterns (NaN, inf, huge)
        def rnd_f32() -> float:
            return struct.unpack("<f", struct.pack("<I", rng.getrandbits(32)))[0]
        sides = [jm.DriveFeedback(*(rnd_f32() for _ in range(6)), rng.random() < 0.5) for _ in range(2)]
        return ODD_IDS.feedback_id, jm.Feedback(jm.Header(rng.getrandbits(32)), *sides,
                                                 rnd_f32(), rnd_f32(), rng.randrange(-128, 128),
                                                 rng.randrange(-128, 128)).encode()
    if kind == 2:  # a TopicInfo that tries to remap cmd_drive outside any handshake
        return rng.choice([0, 1]), jm.TopicInfo(rng.randrange(0, 0xFFFF), "cmd_drive", "jackal_msgs/Drive",
                                                jm.MD5_DRIVE, 512).encode()
    return topic, jm.Status(hardware_id="x" * rng.randrange(0, 50)).encode()[: rng.randrange(0, 120)]


def test_fuzz_random_bytes_and_frames(emulators, processes, commands, driver_view, tmp_path):
    rng = random.Random(7)
    emu = emulators(ODD_IDS)
    driver = start_driver(processes, tmp_path / "jackal")
    wait_driving(emu, commands, 0.3)
    end = time.monotonic() + 3.0
    sent = 0
    while time.monotonic() < end:
        if rng.random() < 0.5:
            emu.inject_raw(bytes(rng.randrange(256) for _ in range(rng.randrange(1, 300))))
        else:
            emu.inject_frame(*random_frame(rng))
        sent += 1
        time.sleep(0.005)
    assert sent > 100
    assert driver.poll() is None, processes.log_of(driver)[-3000:]
    # the driver still drives correctly (same or a new session), and never sent non-finite or
    # over-limit targets, nor obeyed a TopicInfo that arrived outside a handshake
    wait_driving(emu, commands, -0.4, 0.5, timeout_s=10)
    applied = emu.applied_targets()
    assert all(math.isfinite(a.left_radps) and math.isfinite(a.right_radps) for a in applied)
    assert all(abs(a.left_radps) < 35 and abs(a.right_radps) < 35 for a in applied)
    assert emu.counts["non_finite_drives"] == 0 and emu.counts["unknown_topic_frames_in"] == 0
    counters = driver_view.counters()
    assert counters["garbage_bytes"] > 1000 and counters.get("decode_errors", 0) > 10
    assert counters.get("unexpected_topic_info", 0) > 0
    assert all(math.isfinite(o.x_m) for o in driver_view.odom)
    assert "Traceback" not in processes.log_of(driver)


class SimClock:
    """Publishes sim/clock at 200 Hz of wall time, ``rate`` × faster than real time."""

    def __init__(self, bus, rate: float) -> None:
        self.pub = bus.publisher(keys.SIM_CLOCK, messages.Clock, command=True)
        self.rate, self.sim_ns = rate, 1_000_000_000
        self.running = threading.Event()
        self.running.set()
        self.quit = threading.Event()
        self.thread = threading.Thread(target=self._loop, daemon=True)
        self.thread.start()

    def _loop(self) -> None:
        while not self.quit.wait(0.005):
            if self.running.is_set():
                self.sim_ns += int(0.005 * self.rate * 1e9)
                self.pub.put(messages.Clock(self.pub.next_seq(), self.sim_ns, "", self.rate))

    def close(self) -> None:
        self.quit.set()
        self.thread.join(2)


def test_sim_time_watchdog_counts_sim_time_and_commands_carry_it(emulators, processes, bus, driver_view, tmp_path):
    """Under --sim-time the watchdog counts sim time: a fast sim zeroes the wheels sooner in wall
    time, and a sim clock held still (a lockstep simulator waiting for the driver) does not trip
    it, for the simulated robot stands still with its clock (its MCU's own timeout is the
    backstop). Commands must carry the sim clock: wall-clock stamps are refused as from the future."""
    emu = emulators(ODD_IDS)
    clock = SimClock(bus, rate=4.0)
    commands = CommandStream(bus, rate_hz=200.0, stamp=lambda: clock.sim_ns)  # 50 Hz of sim time
    try:
        start_driver(processes, tmp_path / "jackal", "--sim-time")
        wait_driving(emu, commands, 0.5)
        t_last = commands.pause()
        assert wait_for(lambda: any(a.left_radps == 0.0 for a in drives_after(emu, t_last)), 3)
        fast = next(a.time_s for a in drives_after(emu, t_last) if a.left_radps == 0.0) - t_last
        assert fast < 0.2  # 0.25 s of sim time at 4× is about 60 ms of wall time
        wait_driving(emu, commands, 0.5)
        clock.running.clear()  # the clock holds (lockstep): no sim time passes, no trip
        t_last = commands.pause()
        time.sleep(0.6)
        assert not [a for a in drives_after(emu, t_last) if a.reason == "drive" and a.left_radps == 0.0]
        clock.running.set()  # time moves again: 0.25 s of it later, zero
        assert wait_for(lambda: any(a.reason == "drive" and a.left_radps == 0.0
                                    for a in drives_after(emu, t_last + 0.6)), 3)
        wall = CommandStream(bus, source="wall", rate_hz=50.0)  # stamped on the wall clock: refused
        try:
            wall.set(0.5)
            assert wait_for(lambda: driver_view.counters().get("future_commands_refused", 0) > 10, 10)
        finally:
            wall.close()
    finally:
        commands.close()
        clock.close()


def test_against_the_mcu_emulator_process(processes, bus, commands, driver_view, tmp_path):
    """Both ends as `retrace` processes: `retrace mcu-emulator --link` and the driver on that link."""
    link = tmp_path / "jackal"
    emulator = processes.start("mcu-emulator", "--link", str(link), "--feedback-id", "131",
                               "--cmd-drive-id", "107")
    assert wait_for(link.exists, 15), processes.log_of(emulator)
    start_driver(processes, link)
    commands.set(0.5, 0.0)
    assert wait_for(lambda: driver_view.odom and driver_view.odom[-1].vx_mps > 0.45, 20)
    assert driver_view.latest_status().mcu_connected

    def emulator_drive_frames() -> int:
        replies = bus.request(bus.keys.service_pattern("status", kind="mcu_emulator"), messages.ProcessStatus)
        return replies[0].counters.get("drive_frames", 0) if replies else 0

    assert wait_for(lambda: emulator_drive_frames() > 10, 5)


def test_imu_heading_follows_the_gyro_and_falls_back_to_the_wheels(emulators, processes, commands, driver_view,
                                                                   tmp_path):
    """`--heading imu`: the MCU's imu/data_raw yaw rate is the heading. Standing still with a gyro
    biased 0.2 rad/s, the heading turns at 0.2 rad/s (the wheels say it does not turn); when the
    IMU stops, the wheels take over and the fallbacks are counted."""
    emu = emulators(dataclasses.replace(ODD_IDS, imu_rate_hz=50.0))
    emu.faults.gyro_bias_radps = 0.2
    start_driver(processes, tmp_path / "jackal", "--heading", "imu")
    wait_driving(emu, commands, 0.0)
    assert wait_for(lambda: len(driver_view.odom) > 5 and driver_view.counters().get("imu_frames", 0) > 10, 15)
    yaw0, t0 = driver_view.odom[-1].yaw_rad, time.monotonic()
    time.sleep(1.5)
    turned = driver_view.odom[-1].yaw_rad - yaw0
    assert turned / (time.monotonic() - t0) == pytest.approx(0.2, rel=0.25)
    assert driver_view.odom[-1].x_m == pytest.approx(0.0, abs=1e-6)
    emu.faults.imu_silent = True
    assert wait_for(lambda: driver_view.counters().get("gyro_fallbacks", 0) > 10, 10)
    yaw1 = driver_view.odom[-1].yaw_rad
    time.sleep(0.5)
    assert driver_view.odom[-1].yaw_rad == pytest.approx(yaw1, abs=1e-6)  # wheels: not turning
