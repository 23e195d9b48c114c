"""A reference brought to the odometry's stamp: the arc it moves along, and what it does in the loop."""

from __future__ import annotations

import math

import pytest

from retrace import messages
from retrace.core.control.errors import TrackingReference, TrackingState
from retrace.core.control.law import SmcLaw
from retrace.core.control.limits import CommandLimits
from retrace.processes.controller.node import reference_at_odometry


def _unicycle(ref: TrackingReference, dt_s: float, steps: int = 20000) -> tuple[float, float, float]:
    """(x, y, θ) after ``dt_s`` at constant (v, ω), by many small Euler steps."""
    x, y, yaw = ref.x_m, ref.y_m, ref.yaw_rad
    h = dt_s / steps
    for _ in range(steps):
        x += ref.vx_mps * math.cos(yaw + 0.5 * ref.omega_radps * h) * h
        y += ref.vx_mps * math.sin(yaw + 0.5 * ref.omega_radps * h) * h
        yaw += ref.omega_radps * h
    return x, y, yaw


def test_no_time_and_a_stop_leave_the_reference_where_it_is() -> None:
    ref = TrackingReference(1.0, 2.0, 0.3, 0.5, 0.4)
    assert ref.advanced(0.0) is ref
    stop = TrackingReference(1.0, 2.0, 0.3, 0.5, 0.4, stop=True)
    assert stop.advanced(0.05) is stop


@pytest.mark.parametrize("v, w, dt", [(0.6, 0.0, 0.02), (0.35, 0.8, 0.05), (0.6, -1.2, -0.04), (0.0, 1.0, 0.03)])
def test_the_reference_moves_along_its_own_arc(v: float, w: float, dt: float) -> None:
    ref = TrackingReference(1.0, -2.0, 2.9, v, w)
    moved = ref.advanced(dt)
    x, y, yaw = _unicycle(ref, dt)
    assert (moved.x_m, moved.y_m) == pytest.approx((x, y), abs=1e-9)
    assert math.remainder(moved.yaw_rad - yaw, math.tau) == pytest.approx(0.0, abs=1e-9)
    assert -math.pi <= moved.yaw_rad < math.pi
    back = moved.advanced(-dt)
    assert (back.x_m, back.y_m, back.yaw_rad) == pytest.approx((ref.x_m, ref.y_m, ref.yaw_rad), abs=1e-12)


def test_the_velocities_ramp_with_their_derivatives() -> None:
    moved = TrackingReference(0.0, 0.0, 0.0, 0.3, 0.1, ax_mps2=0.5, alpha_radps2=-1.0).advanced(0.02)
    assert (moved.vx_mps, moved.omega_radps) == pytest.approx((0.31, 0.08))
    assert (moved.ax_mps2, moved.alpha_radps2) == (0.5, -1.0)


def test_the_controller_brings_the_planners_answer_to_the_odometrys_stamp() -> None:
    ref = messages.Reference(7, 1_000_000_000, "odom", 2.0, 0.0, 0.0, 0.6, 0.0, 0.0, 0.0, 12, 0.3)
    odom = messages.WheelOdometry(9, 1_020_000_000, "odom", 2.0, 0.0, 0.0, 0.6, 0.0, 0.0, 0.0, 0.6, 0.6)
    assert reference_at_odometry(ref, odom).x_m == pytest.approx(2.0 + 0.6 * 0.02)
    same = messages.WheelOdometry(9, 1_000_000_000, "odom", 2.0, 0.0, 0.0, 0.6, 0.0, 0.0, 0.0, 0.6, 0.6)
    assert reference_at_odometry(ref, same).x_m == 2.0


@pytest.mark.parametrize("aligned", [False, True])
def test_a_reference_one_odometry_message_late_is_not_chased(aligned: bool) -> None:
    """The SMC is handed, at each 50 Hz tick, the reference for the previous odometry stamp (the
    planner's answer to the newest one is still on its way). Compared as it is, the robot trails
    the true reference by the extra v·20 ms; brought to the odometry's stamp, it does not."""
    law = SmcLaw(CommandLimits.for_robot(0.6))
    dt, v = 0.02, 0.6
    x = vx = 0.0
    lags = []
    for k in range(1, 1000):  # 20 s; the robot's velocity loop is a first-order lag of 0.1 s
        t = k * dt
        late = TrackingReference(v * (t - dt), 0.0, 0.0, v, 0.0)  # stamped one message before the odometry
        ref = late.advanced(dt) if aligned else late
        command = law.step(TrackingState(x, 0.0, 0.0, vx, 0.0), ref, dt)
        vx += (command.vx_mps - vx) * dt / 0.1
        x += vx * dt
        if t > 10.0:
            lags.append(v * (t + dt) - x)
    lag_m = sum(lags) / len(lags)
    on_time = SmcLaw(CommandLimits.for_robot(0.6))
    x = vx = 0.0
    for k in range(1, 1000):
        t = k * dt
        command = on_time.step(TrackingState(x, 0.0, 0.0, vx, 0.0), TrackingReference(v * t, 0.0, 0.0, v, 0.0), dt)
        vx += (command.vx_mps - vx) * dt / 0.1
        x += vx * dt
    on_time_lag_m = v * (t + dt) - x
    if aligned:
        assert lag_m == pytest.approx(on_time_lag_m, abs=1e-4)
    else:
        assert lag_m - on_time_lag_m == pytest.approx(v * dt, rel=0.05)
