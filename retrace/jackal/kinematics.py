"""Jackal differential-drive kinematics: body twist ↔ wheel speeds (docs/jackal-rosserial.md §8).

The effective separation is the URDF track times jackal_control's wheel_separation_multiplier
(0.37559 m × 1.5), which is what the stock driver uses to turn cmd_vel into wheel speeds.
"""

from __future__ import annotations

WHEEL_RADIUS_M = 0.098
TRACK_M = 0.37559
SEPARATION_MULTIPLIER = 1.5
EFFECTIVE_SEPARATION_M = TRACK_M * SEPARATION_MULTIPLIER  # 0.563385 m
#: The Jackal's velocity limits, jackal_control's control.yaml (docs/jackal-rosserial.md §7.1).
MAX_SPEED_MPS = 2.0
MAX_YAW_RATE_RADPS = 4.0


def wheel_speeds_from_twist(
    vx_mps: float, omega_radps: float,
    radius_m: float = WHEEL_RADIUS_M, separation_m: float = EFFECTIVE_SEPARATION_M,
) -> tuple[float, float]:
    """(left, right) wheel speeds in rad/s for a body twist (vx forward, ω CCW)."""
    half = separation_m / 2.0
    return (vx_mps - omega_radps * half) / radius_m, (vx_mps + omega_radps * half) / radius_m


def twist_from_wheel_speeds(
    left_radps: float, right_radps: float,
    radius_m: float = WHEEL_RADIUS_M, separation_m: float = EFFECTIVE_SEPARATION_M,
) -> tuple[float, float]:
    """(vx, ω) of the body from (left, right) wheel speeds in rad/s."""
    left, right = left_radps * radius_m, right_radps * radius_m
    return (left + right) / 2.0, (right - left) / separation_m
