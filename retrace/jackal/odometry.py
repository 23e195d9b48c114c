"""Wheel odometry from the MCU's cumulative ``measured_travel`` (jackal-rosserial.md §7.2).

Pure: feed it each Feedback's travel and velocity per side, get the integrated pose back. The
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
                 jump_threshold_rad: float = JUMP_THRESHOLD_RAD) -> None:
        self.radius_m, self.separation_m = radius_m, separation_m
        self.jump_threshold_rad = jump_threshold_rad
        self.x_m = self.y_m = self.yaw_rad = 0.0
        self.position_rad = [0.0, 0.0]  # left, right, since the latch
        self.velocity_radps = [0.0, 0.0]
        self._offset_rad = [0.0, 0.0]
        self._last_travel_rad: list[float] | None = None
        self.jumps = 0
        self.rejected_samples = 0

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
        self._integrate(delta[0] * self.radius_m, delta[1] * self.radius_m)
        return self.estimate()

    def _integrate(self, ds_left_m: float, ds_right_m: float) -> None:
        d_lin = (ds_right_m + ds_left_m) / 2.0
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
