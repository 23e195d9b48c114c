"""From velocity commands to wheel set-points: command gate with watchdog, limits, kinematics.

Pure logic, with every time passed in. The driver feeds commands to :class:`CommandGate` as they
arrive and asks it, on its own fixed-rate loop, what to send; :class:`TwistLimiter` applies the
Jackal's acceleration and speed limits (diff_drive_controller ``speed_limiter.cpp`` order:
acceleration, then velocity); :func:`wheel_targets` does the inverse kinematics and the deadband
(docs/jackal-rosserial.md §7.1).
"""

from __future__ import annotations

import dataclasses
import math

from retrace import messages
from retrace.core.ssmr import JACKAL_LIMITS, Limits
from retrace.jackal.kinematics import EFFECTIVE_SEPARATION_M, WHEEL_RADIUS_M, wheel_speeds_from_twist

#: Both wheels under this (rad/s) → send exact zeros (ROS2 Jackal hardware interface).
DEADBAND_RADPS = 0.01
#: Longest step the limiter integrates over, so a stalled loop cannot license a big jump.
MAX_LIMITER_DT_S = 0.05


@dataclasses.dataclass(frozen=True)
class GateOutput:
    """What the gate lets through now: the twist, whether the watchdog holds it at zero, why."""

    vx_mps: float
    omega_radps: float
    tripped: bool
    age_s: float  # age of the newest accepted command (inf before the first)
    source: str


@dataclasses.dataclass
class _SourceState:
    last_seq: int
    last_wall_s: float


class CommandGate:
    """Accepts fresh commands and turns silence into zero.

    Freshness: per ``source``, a command's seq must increase. A lower or equal seq is a
    duplicate or a stale replay and is rejected — unless the source looks restarted: its seq
    is back at 1 (publishers number from 1), or it was quiet for at least ``restart_gap_s`` of
    wall time (a restarted process cannot come back faster than that). Then its seq history
    starts again.

    Watchdog: the output is zero when the newest accepted command is ``timeout_s`` old on the
    process clock *or*, with ``wall_watchdog``, on the wall clock, so that a stopped clock cannot
    hold the wheels turning on a robot. In simulation (``wall_watchdog`` off) the wheels stand
    still while sim time does, and the emulated MCU's own timeout is the backstop.
    ``check_period_s`` trips it that much early, so that a loop checking every
    ``check_period_s`` puts zero on the wire no later than ``timeout_s``.
    """

    def __init__(self, timeout_s: float = 0.25, check_period_s: float = 0.0,
                 restart_gap_s: float | None = None, wall_watchdog: bool = True) -> None:
        self.timeout_s = timeout_s
        self.check_period_s = check_period_s
        self.restart_gap_s = timeout_s if restart_gap_s is None else restart_gap_s
        self.wall_watchdog = wall_watchdog
        self._sources: dict[str, _SourceState] = {}
        self._command: messages.VelocityCommand | None = None
        self._clock_s = self._wall_s = -math.inf

    def offer(self, command: messages.VelocityCommand, clock_s: float, wall_s: float) -> str | None:
        """Take a command received at ``clock_s``/``wall_s``; None if accepted, else the reason."""
        if not (math.isfinite(command.vx_mps) and math.isfinite(command.omega_radps)):
            return "non-finite velocity"
        state = self._sources.get(command.source)
        if state is not None and command.seq <= state.last_seq:
            restarted = (command.seq == 1 and state.last_seq > 1) or (
                wall_s - state.last_wall_s >= self.restart_gap_s)
            if not restarted:
                return f"seq {command.seq} not after {state.last_seq} from {command.source!r}"
        self._sources[command.source] = _SourceState(command.seq, wall_s)
        self._command, self._clock_s, self._wall_s = command, clock_s, wall_s
        return None

    def output(self, clock_s: float, wall_s: float) -> GateOutput:
        """The twist to send at ``clock_s``/``wall_s`` (zero when tripped)."""
        limit = self.timeout_s - self.check_period_s
        clock_age = clock_s - self._clock_s
        wall_age = wall_s - self._wall_s if self.wall_watchdog else -math.inf
        age = max(clock_age, wall_age)
        command = self._command
        if command is None or clock_age >= limit or wall_age >= limit:
            return GateOutput(0.0, 0.0, True, age, command.source if command else "")
        return GateOutput(command.vx_mps, command.omega_radps, False, age, command.source)


def _clamp(value: float, low: float, high: float) -> float:
    return min(max(value, low), high)


class TwistLimiter:
    """Acceleration then speed limits on v and ω separately (no jerk limit, as on the Jackal)."""

    def __init__(self, limits: Limits = JACKAL_LIMITS) -> None:
        self.limits = limits
        self.vx_mps = 0.0
        self.omega_radps = 0.0

    def reset(self, vx_mps: float = 0.0, omega_radps: float = 0.0) -> None:
        """Jump to a twist (zero after a watchdog trip or e-stop), so recovery ramps up from it."""
        self.vx_mps, self.omega_radps = vx_mps, omega_radps

    def step(self, vx_mps: float, omega_radps: float, dt_s: float) -> tuple[float, float]:
        """Limited twist after ``dt_s`` seconds towards the requested one."""
        lim = self.limits
        if not (math.isfinite(vx_mps) and math.isfinite(omega_radps)):
            vx_mps = omega_radps = 0.0
        dt = _clamp(dt_s if math.isfinite(dt_s) else 0.0, 0.0, MAX_LIMITER_DT_S)
        dv = _clamp(vx_mps - self.vx_mps, -lim.max_accel_mps2 * dt, lim.max_accel_mps2 * dt)
        dw = _clamp(omega_radps - self.omega_radps, -lim.max_yaw_accel_radps2 * dt,
                    lim.max_yaw_accel_radps2 * dt)
        self.vx_mps = _clamp(self.vx_mps + dv, -lim.max_speed_mps, lim.max_speed_mps)
        self.omega_radps = _clamp(self.omega_radps + dw, -lim.max_yaw_rate_radps, lim.max_yaw_rate_radps)
        return self.vx_mps, self.omega_radps


def wheel_targets(vx_mps: float, omega_radps: float, radius_m: float = WHEEL_RADIUS_M,
                  separation_m: float = EFFECTIVE_SEPARATION_M,
                  deadband_radps: float = DEADBAND_RADPS) -> tuple[float, float]:
    """(left, right) wheel rad/s for a twist; zeros inside the deadband or for non-finite input."""
    left, right = wheel_speeds_from_twist(vx_mps, omega_radps, radius_m, separation_m)
    if not (math.isfinite(left) and math.isfinite(right)):
        return 0.0, 0.0
    if abs(left) < deadband_radps and abs(right) < deadband_radps:
        return 0.0, 0.0
    return left, right
