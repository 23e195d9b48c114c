"""Three gaps an independently written MCU found in the driver, each checked on the real process
against the emulator on a real pty: a status TopicInfo lost in the handshake, an IMU announced
with the wrong md5, and Feedback frames lost at 2 m/s that the encoder jump guard mistook for
jumps."""

from __future__ import annotations

import dataclasses
import time

import pytest

from retrace.jackal.kinematics import WHEEL_RADIUS_M
from tests.conftest import wait_for
from tests.jackal.conftest import ODD_IDS
from tests.jackal.test_driver_process import start_driver, wait_driving

pytestmark = pytest.mark.slow


def test_a_lost_status_topic_info_shows_as_a_fault_until_asked_for_again(emulators, processes, commands,
                                                                         driver_view, tmp_path):
    """Without status the driver would show 0.0 V and no fault for the whole session, so an
    e-stop would be invisible. It shows ``no_status`` and asks for the topics again."""
    emu = emulators(ODD_IDS)
    emu.faults.corrupt_topic_info = {"status"}  # one corrupted frame in the first handshake
    start_driver(processes, tmp_path / "jackal")
    wait_driving(emu, commands, 0.3)  # it drives meanwhile: cmd_drive and feedback were announced
    assert wait_for(lambda: any("no_status" in s.faults and s.mcu_connected for s in driver_view.status), 5)
    assert wait_for(lambda: driver_view.latest_status().battery_v == pytest.approx(26.0), 5)
    assert "no_status" not in driver_view.latest_status().faults
    assert driver_view.counters().get("topic_rerequests", 0) >= 1
    emu.faults.estop = True  # and an e-stop is seen now
    assert wait_for(lambda: "estop" in driver_view.latest_status().faults, 3)


def test_an_imu_with_the_wrong_md5_does_not_steer_the_heading(emulators, processes, commands, driver_view,
                                                              tmp_path):
    """``--heading imu`` with imu/data_raw announced under another type: its frames are not decoded
    (a gyro biased 0.2 rad/s would otherwise turn the standing robot's heading), the mismatch
    and the missing IMU are faults, and the wheels keep the heading."""
    emu = emulators(dataclasses.replace(ODD_IDS, imu_rate_hz=50.0))
    emu.faults.md5_mismatch = {"imu/data_raw"}
    emu.faults.gyro_bias_radps = 0.2
    start_driver(processes, tmp_path / "jackal", "--heading", "imu")
    wait_driving(emu, commands, 0.0)
    assert wait_for(lambda: len(driver_view.odom) > 50, 10)
    yaw0 = driver_view.odom[-1].yaw_rad
    time.sleep(1.0)
    assert driver_view.odom[-1].yaw_rad == pytest.approx(yaw0, abs=1e-6)
    faults = driver_view.latest_status().faults
    assert "md5_mismatch:imu/data_raw" in faults and "no_imu" in faults
    counters = driver_view.counters()
    assert counters.get("imu_frames", 0) == 0 and counters.get("gyro_fallbacks", 0) > 40
    assert emu.counts["imu_sent"] > 40


def test_lost_feedback_frames_at_2_mps_keep_the_travel(emulators, processes, commands, driver_view, tmp_path):
    """20 % of the MCU's frames corrupted while driving at 2 m/s: two or three Feedback frames lost
    in a row exceed 1 rad of wheel travel, which is real travel, not an encoder jump."""
    emu = emulators(ODD_IDS)
    start_driver(processes, tmp_path / "jackal")
    wait_driving(emu, commands, 0.0)
    assert wait_for(lambda: len(driver_view.odom) > 10, 5)
    start_odom = driver_view.odom[-1].left_travel_m
    start_wheel = emu.wheels.read(time.monotonic()).left_travel_rad * WHEEL_RADIUS_M
    emu.faults.corrupt_fraction = 0.2
    wait_driving(emu, commands, 2.0)
    time.sleep(2.5)
    commands.set(0.0, 0.0)
    assert wait_for(lambda: abs(driver_view.odom[-1].left_speed_mps) < 1e-3, 5)
    time.sleep(0.3)
    travelled = emu.wheels.read(time.monotonic()).left_travel_rad * WHEEL_RADIUS_M - start_wheel
    kept = (driver_view.odom[-1].left_travel_m - start_odom) / travelled
    counters = driver_view.counters()
    assert travelled > 4.0 and emu.counts["corrupted_body"] > 20, (travelled, emu.counts)
    # the fixed 1 rad guard kept 82-89 % here; a session lost to a starved process may cost a little
    assert 0.97 < kept < 1.01, (kept, counters)
    assert counters.get("encoder_jumps", 0) == 0, counters
