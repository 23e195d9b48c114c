"""Tracking errors of the paper, eqs. (3)–(5): world errors, body-frame errors ε and their rates.

The desired trajectory is assumed to obey the same kinematics (eq. 1) as the robot, with the
controller's ICR offset ``x0_m``; that is how eq. (5) is derived. Pure functions on floats.
"""

from __future__ import annotations

import dataclasses
import math

from retrace.core.angles import wrap_angle


@dataclasses.dataclass(frozen=True)
class TrackingState:
    """What a controller knows of the robot: pose in the odom frame and body velocities."""

    x_m: float
    y_m: float
    yaw_rad: float
    vx_mps: float
    omega_radps: float


@dataclasses.dataclass(frozen=True)
class TrackingReference:
    """A sample of the desired trajectory: pose, velocities and their time derivatives."""

    x_m: float
    y_m: float
    yaw_rad: float
    vx_mps: float
    omega_radps: float
    ax_mps2: float = 0.0
    alpha_radps2: float = 0.0
    stop: bool = False

    def advanced(self, dt_s: float) -> TrackingReference:
        """This sample moved ``dt_s`` along its own motion (negative: back): an arc at its speed and
        yaw rate, the velocities ramped by their derivatives. It brings a reference stamped a few
        milliseconds off to the stamp of the odometry it is compared with; a stop stays put."""
        if dt_s == 0.0 or self.stop:
            return self
        v, w = self.vx_mps, self.omega_radps
        dyaw = w * dt_s
        # chord of the arc: length v·dt·sinc(dyaw/2), at the mean heading (exact for constant v, ω)
        half = 0.5 * dyaw
        chord = v * dt_s * (math.sin(half) / half if abs(half) > 1e-9 else 1.0)
        heading = self.yaw_rad + half
        return dataclasses.replace(
            self, x_m=self.x_m + chord * math.cos(heading), y_m=self.y_m + chord * math.sin(heading),
            yaw_rad=wrap_angle(self.yaw_rad + dyaw), vx_mps=v + self.ax_mps2 * dt_s,
            omega_radps=w + self.alpha_radps2 * dt_s)


@dataclasses.dataclass(frozen=True)
class BodyErrors:
    """ε1 (along the heading), ε2 (to the left), ε3 (heading) of eq. (4) and their rates (eq. 5)."""

    e1_m: float
    e2_m: float
    e3_rad: float
    e1_dot_mps: float
    e2_dot_mps: float
    e3_dot_radps: float


def world_errors(state: TrackingState, ref: TrackingReference) -> tuple[float, float, float]:
    """Eq. (3): q^e = q^d − q, the heading error wrapped to [−π, π)."""
    return (ref.x_m - state.x_m, ref.y_m - state.y_m, wrap_angle(ref.yaw_rad - state.yaw_rad))


def body_errors(state: TrackingState, ref: TrackingReference, x0_m: float) -> BodyErrors:
    """Eqs. (4)–(5): the errors rotated into the robot's frame and their time derivatives."""
    ex, ey, e3 = world_errors(state, ref)
    c, s = math.cos(state.yaw_rad), math.sin(state.yaw_rad)
    e1 = c * ex + s * ey  # eq. (4)
    e2 = -s * ex + c * ey
    vx, w = state.vx_mps, state.omega_radps
    vd, wd = ref.vx_mps, ref.omega_radps
    c3, s3 = math.cos(e3), math.sin(e3)
    e1_dot = w * e2 + vd * c3 + wd * x0_m * s3 - vx  # eq. (5), first row
    e2_dot = (x0_m - e1) * w + vd * s3 - wd * x0_m * c3  # eq. (5), second row
    e3_dot = wd - w  # eq. (5), third row
    return BodyErrors(e1, e2, e3, e1_dot, e2_dot, e3_dot)
