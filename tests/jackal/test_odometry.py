"""Odometry from measured_travel: a straight run and a turn on the spot integrate to the expected
pose (wheels driven by the emulator's first-order wheel model, sampled at 50 Hz like Feedback);
an arc matches the circle; encoder jumps and NaN are rejected (docs/jackal-rosserial.md §7.2)."""

from __future__ import annotations

import math
import random

import pytest

from retrace.jackal.kinematics import EFFECTIVE_SEPARATION_M, WHEEL_RADIUS_M, wheel_speeds_from_twist
from retrace.jackal.odometry import WheelOdometer
from retrace.jackal.wheel_model import FirstOrderWheels


def drive(odometer: WheelOdometer, wheels: FirstOrderWheels, vx: float, omega: float, duration_s: float,
          t0_s: float = 0.0, rate_hz: float = 50.0) -> float:
    """Command (vx, ω) for ``duration_s`` then zero until stopped, feeding the odometer at 50 Hz."""
    wheels.set_targets(*wheel_speeds_from_twist(vx, omega))
    t = t0_s
    steps = int(duration_s * rate_hz)
    for i in range(steps + int(rate_hz)):  # plus 1 s to come to rest
        if i == steps:
            wheels.read(t)
            wheels.set_targets(0.0, 0.0)
        r = wheels.read(t)
        odometer.update(r.left_travel_rad, r.right_travel_rad, r.left_velocity_radps, r.right_velocity_radps)
        t += 1.0 / rate_hz
    return t


def test_straight_run_integrates_to_the_distance_travelled() -> None:
    odo, wheels = WheelOdometer(), FirstOrderWheels(tau_s=0.05)
    drive(odo, wheels, 0.5, 0.0, 4.0)
    est = odo.estimate()
    # distance = travel × r; with the lag the wheels cover v·T exactly (the lag's area is returned
    # when they stop), so the pose is 2 m ahead, on the line
    assert est.x_m == pytest.approx(wheels.left_travel_rad * WHEEL_RADIUS_M, rel=1e-9)
    assert est.x_m == pytest.approx(2.0, abs=2e-3)
    assert est.y_m == pytest.approx(0.0, abs=1e-12) and est.yaw_rad == pytest.approx(0.0, abs=1e-12)
    assert est.vx_mps == pytest.approx(0.0, abs=1e-3)


def test_turn_on_the_spot_integrates_to_the_expected_heading() -> None:
    odo, wheels = WheelOdometer(), FirstOrderWheels(tau_s=0.05)
    omega = 1.0
    drive(odo, wheels, 0.0, omega, math.pi / 2 / omega)  # a quarter turn
    est = odo.estimate()
    expected_yaw = (wheels.right_travel_rad - wheels.left_travel_rad) * WHEEL_RADIUS_M / EFFECTIVE_SEPARATION_M
    assert est.yaw_rad == pytest.approx(expected_yaw, abs=1e-9)
    assert est.yaw_rad == pytest.approx(math.pi / 2, abs=0.03)
    assert math.hypot(est.x_m, est.y_m) < 1e-9  # on the spot


def test_arc_follows_the_circle() -> None:
    odo = WheelOdometer()
    left, right = wheel_speeds_from_twist(0.5, 0.5)
    # constant wheel speeds from the start (no lag), sampled at 50 Hz for π seconds: a half circle
    t, dt = 0.0, 0.02
    travel_l = travel_r = 0.0
    for _ in range(int(math.pi / dt) + 1):
        odo.update(travel_l, travel_r, left, right)
        travel_l += left * dt
        travel_r += right * dt
        t += dt
    est = odo.estimate()
    theta = odo.yaw_rad
    radius = 0.5 / 0.5
    assert est.x_m == pytest.approx(radius * math.sin(theta), abs=1e-9)
    assert est.y_m == pytest.approx(radius * (1 - math.cos(theta)), abs=1e-9)
    assert est.vx_mps == pytest.approx(0.5) and est.omega_radps == pytest.approx(0.5)


def test_offset_is_latched_and_jumps_are_dropped() -> None:
    odo = WheelOdometer()
    odo.update(1000.0, -50.0, 0.0, 0.0)  # MCU counters start anywhere
    assert odo.estimate().left_travel_m == 0.0
    odo.update(1000.5, -49.5, 0.0, 0.0)
    assert odo.x_m == pytest.approx(0.5 * WHEEL_RADIUS_M)
    odo.update(1000.5 + 40.0, -49.0, 0.0, 0.0)  # left jumps, right moves 0.5 rad
    assert odo.jumps == 1
    assert odo.position_rad == pytest.approx([0.5, 1.0])
    odo.update(1040.5 + 0.5, -48.5, 0.0, 0.0)  # after the jump, motion counts again
    assert odo.position_rad == pytest.approx([1.0, 1.5])


def test_float32_rollover_like_jump_and_nan_are_rejected() -> None:
    odo = WheelOdometer()
    odo.update(0.0, 0.0, 0.0, 0.0)
    odo.update(3.0e38, -3.0e38, 0.0, 0.0)
    assert odo.jumps == 2 and odo.x_m == 0.0 and odo.yaw_rad == 0.0
    odo.update(math.nan, 0.0, 0.0, 0.0)
    odo.update(0.0, 0.0, math.inf, 0.0)
    assert odo.rejected_samples == 2
    assert all(math.isfinite(v) for v in (odo.x_m, odo.y_m, odo.yaw_rad))


def test_relatch_keeps_the_pose_across_an_mcu_reset() -> None:
    odo = WheelOdometer()
    odo.update(0.0, 0.0, 0.0, 0.0)
    odo.update(0.8, 0.8, 0.0, 0.0)
    x = odo.x_m
    odo.relatch()  # new session: the MCU restarted its counters at 0.1
    odo.update(0.1, 0.1, 0.0, 0.0)
    assert odo.x_m == x
    odo.update(0.3, 0.3, 0.0, 0.0)
    assert odo.x_m == pytest.approx(x + 0.2 * WHEEL_RADIUS_M)


def test_gyro_heading_replaces_the_wheels_and_falls_back_without_it() -> None:
    """Wheels driving straight while the gyro says 0.5 rad/s: the heading is the gyro's and the
    path curves with it. Without fresh gyro samples the wheels' heading change is used, counted."""
    odo, wheels = WheelOdometer(heading_from_gyro=True), FirstOrderWheels(tau_s=0.05)
    wheels.set_targets(*wheel_speeds_from_twist(0.5, 0.0))
    for i in range(101):  # 2 s at 50 Hz, the IMU at the same rate
        t = i / 50.0
        odo.add_gyro(t, 0.5)
        r = wheels.read(t)
        odo.update(r.left_travel_rad, r.right_travel_rad, r.left_velocity_radps, r.right_velocity_radps)
    est = odo.estimate()
    assert est.yaw_rad == pytest.approx(1.0, abs=0.02) and est.y_m > 0.2  # turned with the gyro
    assert odo.gyro_fallbacks == 0
    wheels.set_targets(*wheel_speeds_from_twist(0.0, 1.0))  # now the wheels turn, the IMU is silent
    for i in range(101, 151):
        r = wheels.read(i / 50.0)
        odo.update(r.left_travel_rad, r.right_travel_rad, r.left_velocity_radps, r.right_velocity_radps)
    assert odo.gyro_fallbacks == 50 and odo.estimate().yaw_rad > est.yaw_rad + 0.5
    odo.add_gyro(10.0, 0.0)  # after a gap: not integrated across it
    assert odo.gyro_gaps == 1 and odo.gyro_yaw_rad == pytest.approx(1.0, abs=0.02)
    odo.add_gyro(10.02, float("nan"))
    assert odo.rejected_samples == 1


def lossy_straight(odometer: WheelOdometer, loss: float, seed: int, stamped: bool, vx: float = 2.0,
                   duration_s: float = 20.0) -> float:
    """Drive straight at ``vx`` with each 50 Hz Feedback lost with probability ``loss`` (a
    corrupted frame); the fraction of the true travel the odometer kept."""
    rng, wheels = random.Random(seed), FirstOrderWheels()
    wheels.set_targets(*wheel_speeds_from_twist(vx, 0.0))
    steps = int(duration_s * 50)
    for i in range(steps + 1):
        t = i / 50.0
        r = wheels.read(t)
        if 0 < i < steps and rng.random() < loss:
            continue
        odometer.update(r.left_travel_rad, r.right_travel_rad, r.left_velocity_radps, r.right_velocity_radps,
                        t if stamped else None)
    return odometer.x_m / (wheels.read(duration_s).left_travel_rad * WHEEL_RADIUS_M)


def test_lost_feedback_frames_do_not_look_like_encoder_jumps() -> None:
    """At 2 m/s a wheel turns 0.41 rad per Feedback; two frames lost in a row make 1.2 rad, which
    a fixed 1 rad guard throws away (here 12 % of the travel with 20 % of the frames lost). The
    bound scaled by the time between the stamps keeps it all, and still drops a real jump."""
    fixed = [lossy_straight(WheelOdometer(), 0.2, seed, stamped=False) for seed in range(5)]
    scaled = [lossy_straight(WheelOdometer(), 0.2, seed, stamped=True) for seed in range(5)]
    assert max(fixed) < 0.95  # the scenario bites without stamps
    assert min(scaled) > 0.999
    odo = WheelOdometer()
    odo.update(0.0, 0.0, 0.0, 0.0, 10.0)
    odo.update(0.4, 0.4, 20.0, 20.0, 10.02)
    odo.update(1.6, 1.6, 20.0, 20.0, 10.08)  # three periods later: real travel, kept
    odo.update(501.6, 2.0, 20.0, 20.0, 10.10)  # an MCU reset / rollover on the left: dropped
    assert odo.jumps == 1 and odo.position_rad == pytest.approx([1.6, 2.0])
    assert odo.jump_bound_rad(10.12) == pytest.approx(1.0)  # one period: the 1 rad floor
    assert odo.jump_bound_rad(1e9) == pytest.approx(1.5 * odo.top_wheel_speed_radps)  # capped at 1 s
