"""Command limits: the robot's speed and acceleration limits and the commanded maximum speed.

A tracking law follows a reference that itself runs at the commanded maximum speed, so a command
capped exactly there could never make up a lag (one start-up or one turn behind, it would stay
behind for the rest of the straight). The speed limit of the commands is therefore the commanded
maximum plus ``catch_up_fraction`` of it (never above the robot's limit); a law that only drives
at ``max_speed_mps`` (the baseline's v_max) is unaffected, and ``catch_up_fraction = 0`` makes the
commanded maximum a hard limit.

``limit`` clips a raw command to the speed limits, then ramps it from the previous command within
the acceleration limits. Starting the ramp from the command currently applied to the robot is what
makes a controller switch bumpless (no step beyond the acceleration limits).
"""

from __future__ import annotations

import dataclasses
import math

from retrace.core.ssmr import JACKAL_LIMITS, Limits

#: Inputs beyond these are absurd for a Jackal-class robot and are refused (not clamped).
MAX_ABS_POSITION_M = 1.0e4
MAX_ABS_SPEED_MPS = 10.0
MAX_ABS_YAW_RATE_RADPS = 20.0
MAX_ABS_ACCEL_MPS2 = 100.0
MAX_ABS_YAW_ACCEL_RADPS2 = 200.0
#: Headroom above the commanded maximum speed for catching up with the reference (fraction of it).
DEFAULT_CATCH_UP_FRACTION = 0.2


@dataclasses.dataclass(frozen=True)
class Command:
    """Body-frame velocity command (vx_r, ω_r) for the robot's velocity loop."""

    vx_mps: float = 0.0
    omega_radps: float = 0.0

    def is_finite(self) -> bool:
        """True if both components are finite numbers."""
        return math.isfinite(self.vx_mps) and math.isfinite(self.omega_radps)


ZERO = Command(0.0, 0.0)


@dataclasses.dataclass(frozen=True)
class CommandLimits:
    """Commanded maximum speed (never above the robot's), catch-up headroom, acceleration limits."""

    max_speed_mps: float = 0.35
    max_yaw_rate_radps: float = JACKAL_LIMITS.max_yaw_rate_radps
    max_accel_mps2: float = JACKAL_LIMITS.max_accel_mps2
    max_yaw_accel_radps2: float = JACKAL_LIMITS.max_yaw_accel_radps2
    catch_up_fraction: float = DEFAULT_CATCH_UP_FRACTION
    robot_max_speed_mps: float = JACKAL_LIMITS.max_speed_mps

    @classmethod
    def for_robot(cls, max_speed_mps: float, robot: Limits = JACKAL_LIMITS,
                  catch_up_fraction: float = DEFAULT_CATCH_UP_FRACTION) -> CommandLimits:
        """The robot's limits with the commanded maximum speed (never above the robot's)."""
        return cls(min(max_speed_mps, robot.max_speed_mps), robot.max_yaw_rate_radps,
                   robot.max_accel_mps2, robot.max_yaw_accel_radps2, catch_up_fraction, robot.max_speed_mps)

    @property
    def speed_limit_mps(self) -> float:
        """|vx| bound of the commands: the commanded maximum plus the catch-up headroom."""
        return min(self.max_speed_mps * (1.0 + self.catch_up_fraction), self.robot_max_speed_mps)

    def updated(self, changes: dict[str, float]) -> CommandLimits:
        """A validated copy with ``changes`` applied, the commanded maximum never above the robot's."""
        new = dataclasses.replace(self, **changes)
        new = dataclasses.replace(new, max_speed_mps=min(new.max_speed_mps, new.robot_max_speed_mps))
        new.validate()
        return new

    def validate(self) -> None:
        """Raise ValueError unless every limit is positive and finite and the headroom in [0, 1]."""
        for name, value in dataclasses.asdict(self).items():
            if name == "catch_up_fraction":
                if not (math.isfinite(value) and 0.0 <= value <= 1.0):
                    raise ValueError(f"limit {name}={value} must be within [0, 1]")
            elif not (math.isfinite(value) and value > 0):
                raise ValueError(f"limit {name}={value} must be positive and finite")


def _clamp(value: float, bound: float) -> float:
    return max(-bound, min(bound, value))


def clip(command: Command, limits: CommandLimits) -> Command:
    """The command with each component clipped to its speed limit (vx: with the catch-up headroom)."""
    return Command(_clamp(command.vx_mps, limits.speed_limit_mps),
                   _clamp(command.omega_radps, limits.max_yaw_rate_radps))


def ramp(command: Command, previous: Command, limits: CommandLimits, dt_s: float) -> Command:
    """Move from ``previous`` towards ``command`` by at most the acceleration limits × dt."""
    dv = limits.max_accel_mps2 * dt_s
    dw = limits.max_yaw_accel_radps2 * dt_s
    return Command(previous.vx_mps + _clamp(command.vx_mps - previous.vx_mps, dv),
                   previous.omega_radps + _clamp(command.omega_radps - previous.omega_radps, dw))


def limit(command: Command, previous: Command, limits: CommandLimits, dt_s: float) -> Command:
    """Clip to the speed limits, then ramp from ``previous``; a non-finite command becomes zero."""
    if not command.is_finite():
        command = ZERO
    if not previous.is_finite():
        previous = ZERO
    return clip(ramp(clip(command, limits), clip(previous, limits), limits, dt_s), limits)
