"""Wheel odometry from the MCU's cumulative ``measured_travel`` (docs/jackal-rosserial.md §7.2).

Pure: feed it each Feedback's travel and velocity per side, get the integrated pose back. With
``heading_from_gyro``, the heading integrates the IMU's yaw rate instead (fed with
:meth:`WheelOdometer.add_gyro`), as the stock Jackal's EKF output ``odometry/filtered`` in effect
does: a skid-steer's wheels misjudge its turning (the 1.5 separation multiplier, and slip). A
Feedback that finds no new gyro sample since the last one falls back to the wheels' heading
change, counted in ``gyro_fallbacks``. The
first sample latches an offset per side; a change larger than the wheel could have turned since
the previous sample is treated as an encoder jump (float32 rollover, MCU reset), dropped and
folded into the offset. The ROS2 Jackal hardware interfaces use a fixed 1 rad per sample; that
floor stays, and the bound grows with the time between the samples' stamps (1.5 × the top wheel
speed × Δt), so that Feedback frames lost on the way (a corrupted frame) do not make real travel
look like a jump: at 2 m/s the wheels turn 0.41 rad per 20 ms frame, 1.2 rad across two lost ones.
Integration follows diff_drive_controller's ``odometry.cpp``:
second-order Runge–Kutta for near-straight steps, the exact arc otherwise.
"""

from __future__ import annotations

import dataclasses
import math

from retrace.core.angles import wrap_angle
from retrace.jackal.kinematics import (
    EFFECTIVE_SEPARATION_M,
    MAX_SPEED_MPS,
    MAX_YAW_RATE_RADPS,
    WHEEL_RADIUS_M,
    twist_from_wheel_speeds,
)

JUMP_THRESHOLD_RAD = 1.0
#: The fastest a wheel is ever driven: top speed plus the top yaw rate's share (31.9 rad/s).
TOP_WHEEL_SPEED_RADPS = (MAX_SPEED_MPS + MAX_YAW_RATE_RADPS * EFFECTIVE_SEPARATION_M / 2.0) / WHEEL_RADIUS_M
#: Margin of the jump bound over the top wheel speed (stamp jitter, a burst of frames).
JUMP_SPEED_MARGIN = 1.5
#: The jump bound stops growing beyond this gap between stamps (the session is lost by then).
MAX_JUMP_GAP_S = 1.0
#: IMU samples further apart than this (s) are not integrated across (a stalled link).
MAX_GYRO_GAP_S = 0.5
STRAIGHT_DTHETA_RAD = 1e-6


@dataclasses.dataclass(frozen=True)
class OdometryEstimate:
    """Pose in the odom frame, body twist and each wheel's travel (m) and speed (m/s)."""

    x_m: float
    y_m: float
    yaw_rad: float
    vx_mps: float
    omega_radps: float
    left_travel_m: float
    right_travel_m: float
    left_speed_mps: float
    right_speed_mps: float


class WheelOdometer:
    """Integrates wheel travel into a pose; no clock, no I/O."""

    def __init__(self, radius_m: float = WHEEL_RADIUS_M, separation_m: float = EFFECTIVE_SEPARATION_M,
                 jump_threshold_rad: float = JUMP_THRESHOLD_RAD, heading_from_gyro: bool = False,
                 top_wheel_speed_radps: float = TOP_WHEEL_SPEED_RADPS) -> None:
        self.radius_m, self.separation_m = radius_m, separation_m
        self.jump_threshold_rad = jump_threshold_rad
        self.top_wheel_speed_radps = top_wheel_speed_radps
        self.heading_from_gyro = heading_from_gyro
        self.gyro_yaw_rad = 0.0  # the integrated yaw rate
        self._gyro_last: tuple[float, float] | None = None  # (stamp s, rate) of the last sample
        self._gyro_yaw_used_rad = 0.0  # gyro_yaw_rad when the last Feedback used it
        self._gyro_fresh = False
        self.gyro_gaps = 0
        self.gyro_fallbacks = 0
        self.x_m = self.y_m = self.yaw_rad = 0.0
        self.position_rad = [0.0, 0.0]  # left, right, since the latch
        self.velocity_radps = [0.0, 0.0]
        self._offset_rad = [0.0, 0.0]
        self._last_travel_rad: list[float] | None = None
        self._last_stamp_s: float | None = None
        self.jumps = 0
        self.rejected_samples = 0

    def add_gyro(self, stamp_s: float, yaw_rate_radps: float) -> None:
        """One IMU sample (its stamp, z angular velocity): trapezoid since the previous one. A
        non-finite rate is ignored; a gap over MAX_GYRO_GAP_S (or time going back) is not
        integrated across, only counted."""
        if not (math.isfinite(stamp_s) and math.isfinite(yaw_rate_radps)):
            self.rejected_samples += 1
            return
        if self._gyro_last is not None:
            dt = stamp_s - self._gyro_last[0]
            if 0.0 < dt <= MAX_GYRO_GAP_S:
                self.gyro_yaw_rad += 0.5 * (self._gyro_last[1] + yaw_rate_radps) * dt
                self._gyro_fresh = True
            else:
                self.gyro_gaps += 1
        self._gyro_last = (stamp_s, yaw_rate_radps)

    def relatch(self) -> None:
        """Forget the last travel (new rosserial session): the next sample re-latches the offsets,
        so the pose continues from where it was whatever the MCU's counters did meanwhile."""
        self._last_travel_rad = None
        self._last_stamp_s = None

    def jump_bound_rad(self, stamp_s: float | None) -> float:
        """The largest travel per side accepted from the previous sample to one stamped ``stamp_s``:
        1 rad, or what the wheel turns at 1.5 × its top speed in the time between the stamps
        (at most MAX_JUMP_GAP_S of it). Without both stamps, 1 rad."""
        if stamp_s is None or self._last_stamp_s is None or not math.isfinite(stamp_s):
            return self.jump_threshold_rad
        gap_s = min(max(stamp_s - self._last_stamp_s, 0.0), MAX_JUMP_GAP_S)
        return max(self.jump_threshold_rad, JUMP_SPEED_MARGIN * self.top_wheel_speed_radps * gap_s)

    def update(self, left_travel_rad: float, right_travel_rad: float,
               left_velocity_radps: float, right_velocity_radps: float,
               stamp_s: float | None = None) -> OdometryEstimate:
        """Integrate one Feedback sample (``stamp_s``: its header stamp, which scales the jump
        guard); non-finite samples are counted and ignored."""
        travel = [left_travel_rad, right_travel_rad]
        if not all(math.isfinite(v) for v in (*travel, left_velocity_radps, right_velocity_radps)):
            self.rejected_samples += 1
            return self.estimate()
        bound_rad = self.jump_bound_rad(stamp_s)
        self._last_stamp_s = stamp_s if stamp_s is not None and math.isfinite(stamp_s) else None
        if self._last_travel_rad is None:
            self._offset_rad = [travel[i] - self.position_rad[i] for i in range(2)]
            self._last_travel_rad = travel
            self.velocity_radps = [left_velocity_radps, right_velocity_radps]
            self._gyro_yaw_used_rad, self._gyro_fresh = self.gyro_yaw_rad, False
            return self.estimate()
        delta = [0.0, 0.0]
        for i in range(2):
            step = travel[i] - self._last_travel_rad[i]
            if abs(step) >= bound_rad:
                self._offset_rad[i] += step  # jump guard: drop the sample, keep the position
                self.jumps += 1
            else:
                new_position = travel[i] - self._offset_rad[i]
                delta[i] = new_position - self.position_rad[i]
                self.position_rad[i] = new_position
        self._last_travel_rad = travel
        self.velocity_radps = [left_velocity_radps, right_velocity_radps]
        d_theta = None
        if self.heading_from_gyro:
            if self._gyro_fresh:
                d_theta = self.gyro_yaw_rad - self._gyro_yaw_used_rad
            else:
                self.gyro_fallbacks += 1
            self._gyro_yaw_used_rad, self._gyro_fresh = self.gyro_yaw_rad, False
        self._integrate(delta[0] * self.radius_m, delta[1] * self.radius_m, d_theta)
        return self.estimate()

    def _integrate(self, ds_left_m: float, ds_right_m: float, d_theta: float | None = None) -> None:
        """One step along the arc; ``d_theta`` (the gyro's) replaces the wheels' heading change."""
        d_lin = (ds_right_m + ds_left_m) / 2.0
        if d_theta is None:
            d_theta = (ds_right_m - ds_left_m) / self.separation_m
        if abs(d_theta) < STRAIGHT_DTHETA_RAD:  # 2nd-order Runge–Kutta
            heading = self.yaw_rad + d_theta / 2.0
            self.x_m += d_lin * math.cos(heading)
            self.y_m += d_lin * math.sin(heading)
        else:  # exact arc of radius Δlin/Δθ
            radius = d_lin / d_theta
            new_yaw = self.yaw_rad + d_theta
            self.x_m += radius * (math.sin(new_yaw) - math.sin(self.yaw_rad))
            self.y_m -= radius * (math.cos(new_yaw) - math.cos(self.yaw_rad))
        self.yaw_rad = wrap_angle(self.yaw_rad + d_theta)

    def estimate(self) -> OdometryEstimate:
        """The current pose and twist (twist from the measured wheel velocities)."""
        vx, omega = twist_from_wheel_speeds(*self.velocity_radps, self.radius_m, self.separation_m)
        return OdometryEstimate(
            self.x_m, self.y_m, self.yaw_rad, vx, omega,
            self.position_rad[0] * self.radius_m, self.position_rad[1] * self.radius_m,
            self.velocity_radps[0] * self.radius_m, self.velocity_radps[1] * self.radius_m,
        )
