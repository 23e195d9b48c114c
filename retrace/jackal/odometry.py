"""Wheel odometry from the MCU's cumulative ``measured_travel`` (docs/jackal-rosserial.md §7.2).

Pure: feed it each Feedback's travel and velocity per side, get the integrated pose back. With
``heading_from_gyro``, the heading integrates the IMU's yaw rate instead (fed with
:meth:`WheelOdometer.add_gyro`), as the stock Jackal's EKF output ``odometry/filtered`` in effect
does: a skid-steer's wheels misjudge its turning (the 1.5 separation multiplier, and slip). A
Feedback that finds no new gyro sample since the last one falls back to the wheels' heading
change, counted in ``gyro_fallbacks``. The
first sample latches an offset per side; a per-sample change of 1 rad or more is treated as an
encoder jump (float32 rollover, MCU reset), dropped and folded into the offset, as the ROS2
Jackal hardware interfaces do. Integration follows diff_drive_controller's ``odometry.cpp``:
second-order Runge–Kutta for near-straight steps, the exact arc otherwise.
"""

from __future__ import annotations

import dataclasses
import math

from retrace.core.ssmr import wrap_angle
from retrace.jackal.kinematics import EFFECTIVE_SEPARATION_M, WHEEL_RADIUS_M, twist_from_wheel_speeds

JUMP_THRESHOLD_RAD = 1.0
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
                 jump_threshold_rad: float = JUMP_THRESHOLD_RAD, heading_from_gyro: bool = False) -> None:
        self.radius_m, self.separation_m = radius_m, separation_m
        self.jump_threshold_rad = jump_threshold_rad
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

    def update(self, left_travel_rad: float, right_travel_rad: float,
               left_velocity_radps: float, right_velocity_radps: float) -> OdometryEstimate:
        """Integrate one Feedback sample; non-finite samples are counted and ignored."""
        travel = [left_travel_rad, right_travel_rad]
        if not all(math.isfinite(v) for v in (*travel, left_velocity_radps, right_velocity_radps)):
            self.rejected_samples += 1
            return self.estimate()
        if self._last_travel_rad is None:
            self._offset_rad = [travel[i] - self.position_rad[i] for i in range(2)]
            self._last_travel_rad = travel
            self.velocity_radps = [left_velocity_radps, right_velocity_radps]
            self._gyro_yaw_used_rad, self._gyro_fresh = self.gyro_yaw_rad, False
            return self.estimate()
        delta = [0.0, 0.0]
        for i in range(2):
            step = travel[i] - self._last_travel_rad[i]
            if abs(step) >= self.jump_threshold_rad:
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
