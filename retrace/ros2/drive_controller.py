"""A ROS 2 Jackal's view of its ``cmd_vel``, as Jazzy's diff_drive_controller judges it.

The controller ignores a received ``TwistStamped`` whose ``header.stamp`` is older than
``cmd_vel_timeout`` (0.5 s on the Jackal), takes a stamp of zero as "now", and brakes to zero
once the newest command it kept is that old. An unstamped ``Twist`` (Humble) counts from its
arrival. A command stamped in the future is never stale to it: the sender must never do that.
Pure: every time is passed in, on the robot's clock.
"""

from __future__ import annotations

import dataclasses
import math

from retrace.ros2.convert import BodyTwist

#: The Jackal's ``cmd_vel_timeout`` and twist_mux timeout (clearpath_common j100 configuration).
CMD_VEL_TIMEOUT_S = 0.5


@dataclasses.dataclass(frozen=True)
class DriveOutput:
    """The twist the controller drives now, and why it is zero when it is."""

    vx_mps: float
    omega_radps: float
    reason: str = ""


class StampedCommands:
    """The newest fresh command, zero when there is none or it went stale."""

    def __init__(self, timeout_s: float = CMD_VEL_TIMEOUT_S) -> None:
        self.timeout_ns = round(timeout_s * 1e9)
        self._kept: tuple[int, float, float] | None = None  # (stamp ns, vx, ω)
        self.ignored_stale = 0

    def receive(self, command: BodyTwist, now_ns: int) -> bool:
        """Take a command arriving at ``now_ns``; False if it was ignored as stale or non-finite."""
        if not (math.isfinite(command.vx_mps) and math.isfinite(command.omega_radps)):
            return False
        stamp = now_ns if not command.stamp_ns else command.stamp_ns
        if now_ns - stamp >= self.timeout_ns:
            self.ignored_stale += 1
            return False
        self._kept = (stamp, command.vx_mps, command.omega_radps)
        return True

    def output(self, now_ns: int) -> DriveOutput:
        """What the wheels are driven with at ``now_ns``."""
        if self._kept is None:
            return DriveOutput(0.0, 0.0, "no command")
        stamp, vx, omega = self._kept
        if now_ns - stamp > self.timeout_ns:
            return DriveOutput(0.0, 0.0, "command timed out")
        return DriveOutput(vx, omega)
