"""Reference trajectory for a tracking controller, moving along the corrected taught path.

The reference point σ (a path parameter λ) advances at the commanded speed, slows with a
constant deceleration to stand still at turns on the spot and at the end of the route, turns
on the spot at up to ``turn_rate_radps`` with v = 0 (ω ramped by ``turn_accel_radps2``), and
is kept between ``reference_trail_m`` behind the robot's along-path position (none in a turn on
the spot) and a lookahead ahead of it. ω = κ·v on driving segments; a = Δv/Δt;
α = dκ/ds·v² + κ·a with dκ/ds a central difference over the
path (smoothed over ±``CURVATURE_STEP_M``).

The trail keeps the reference unbiased. Held at the robot, it took every forward jump of the
robot's believed position (image corrections, odometry noise) and none of the backward ones, so
it ran ahead of the robot by 1.0 cm (median) at 0.6 m/s in simulation, which reading (ii) of the
tracking error counts.
"""

from __future__ import annotations

import dataclasses
import math

from retrace.core.localisation.path import TaughtPath
from retrace.core.planner_config import PlannerConfig

#: Half-width of the central difference used for dκ/ds (m).
CURVATURE_STEP_M = 0.05
#: How far short of a turn's end (in λ) the reference waits for the robot to finish the turn.
TURN_HOLD = 1e-6
#: The longest the reference waits there (s of stamps), then it goes on regardless.
TURN_HOLD_MAX_S = 1.0
#: Longest step between odometry messages that is integrated as such (s).
MAX_STEP_S = 0.2


@dataclasses.dataclass(frozen=True)
class ReferenceState:
    """Where the reference is on the path and how fast it moves (carried between samples)."""

    sigma: float
    speed_mps: float = 0.0
    stamp_ns: int | None = None
    turn_rate_radps: float = 0.0  # magnitude while turning on the spot
    held_since_ns: int | None = None  # waiting at the end of a turn since


@dataclasses.dataclass(frozen=True)
class ReferenceSample:
    """One reference for the controller, in the taught frame until mapped to odom."""

    x_m: float
    y_m: float
    yaw_rad: float
    vx_mps: float
    omega_radps: float
    ax_mps2: float
    alpha_radps2: float
    route_index: int
    progress: float
    stop: bool = False


def braking_speed(distance: float, accel: float, dt: float) -> float:
    """Largest speed that can still stop within ``distance`` slowing by accel·dt per step of dt.

    Solves v²/(2a) + v·dt/2 = d: the discrete-time version of v = √(2ad), so that the last step
    before the stop is at most a·dt and the speed reaches zero within the acceleration limit.
    """
    if distance <= 0.0:
        return 0.0
    return accel * (math.sqrt(0.25 * dt * dt + 2.0 * distance / accel) - 0.5 * dt)


def _curvature_slope(path: TaughtPath, sigma: float) -> float:
    ahead = path.advance(sigma, CURVATURE_STEP_M, 0.0, stop_at_turns=True)
    behind = max(0.0, sigma - (CURVATURE_STEP_M / max(path.arc_lengths[path.split(sigma)[0]], 1e-6)))
    s_ahead, s_behind = path.arc_at(ahead), path.arc_at(behind)
    if s_ahead - s_behind < 1e-6:
        return 0.0
    return (path.curvature_at(ahead) - path.curvature_at(behind)) / (s_ahead - s_behind)


def hold_sample(path: TaughtPath, sigma: float) -> ReferenceSample:
    """A standing-still reference at σ with ``stop`` set (lost, finished, not started)."""
    s = path.sample(sigma)
    return ReferenceSample(s.x_m, s.y_m, s.yaw_rad, 0.0, 0.0, 0.0, 0.0,
                           round(sigma), sigma / max(path.count - 1, 1), True)


def advance_reference(
    path: TaughtPath, state: ReferenceState, stamp_ns: int, robot_lambda: float, config: PlannerConfig,
) -> tuple[ReferenceState, ReferenceSample]:
    """Move the reference to ``stamp_ns`` and sample it; deterministic in the stamps."""
    rc = config.reference  # speeds, accelerations, look-ahead, trail
    dt = 0.0 if state.stamp_ns is None else min(max((stamp_ns - state.stamp_ns) * 1e-9, 0.0), MAX_STEP_S)
    floor = path.retreat(robot_lambda, rc.trail_m)  # the reference may trail the robot this far
    sigma = max(state.sigma, floor)
    i, _ = path.split(sigma)
    end = path.count - 1.0
    turn_rate = 0.0
    held_since: int | None = None
    if path.turning[i] and sigma < end:
        # Turn on the spot: ω ramps up and down with turn_accel, v = 0.
        speed = 0.0
        remaining = path.turn_remaining_rad(sigma)  # to the end of the turn, or where it reverses
        allowed = min(rc.turn_rate_radps, braking_speed(remaining, rc.turn_accel_radps2, dt))
        allowed = max(allowed, min(rc.creep_speed_mps, rc.turn_accel_radps2 * dt))
        turn_rate = min(allowed, state.turn_rate_radps + rc.turn_accel_radps2 * dt)
        sigma = path.advance(sigma, 0.0, turn_rate * dt, stop_at_turns=False)
        # the reference waits where the turn ends or reverses until the robot has turned that far
        last = path.turn_run_end[i]
        run_end = last + 1.0
        if not path.turn_finished(robot_lambda, last) and sigma >= run_end - TURN_HOLD:
            # held just short of the end (so it stays on this turn), standing still: ω_d = 0. A
            # robot that settles short of the end (its heading is not what the SMC regulates) is
            # waited for TURN_HOLD_MAX_S at most.
            held_since = stamp_ns if state.held_since_ns is None else state.held_since_ns
            if (stamp_ns - held_since) * 1e-9 < TURN_HOLD_MAX_S:
                sigma, turn_rate = run_end - TURN_HOLD, 0.0
    else:
        to_stop = path.distance_to_stop(sigma, config.states.loop)
        allowed = min(rc.speed_mps, braking_speed(to_stop, rc.accel_mps2, dt))
        curvature = abs(path.sample(sigma).curvature_1pm)
        if curvature > 1e-9:
            allowed = min(allowed, rc.max_omega_radps / curvature)
        # The last step into a stop is at most accel·dt, so v reaches 0 within the acceleration limit.
        allowed = max(allowed, min(rc.creep_speed_mps, rc.accel_mps2 * dt)) if to_stop > 1e-6 else 0.0
        speed = min(allowed, state.speed_mps + rc.accel_mps2 * dt)
        sigma = path.advance(sigma, speed * dt, 0.0, stop_at_turns=True)
    limit = path.advance(robot_lambda, rc.lookahead_m, rc.lookahead_rad, stop_at_turns=False)
    sigma = min(max(sigma, floor), max(limit, robot_lambda))
    s = path.sample(sigma)
    previous_omega = (math.copysign(state.turn_rate_radps, path.yaw_spans[i]) if state.turn_rate_radps
                      else path.sample(state.sigma).curvature_1pm * state.speed_mps)
    if s.turning and sigma < end:
        speed = 0.0
        vx = 0.0
        omega = math.copysign(turn_rate, path.yaw_spans[s.segment])
        accel = (0.0 - state.speed_mps) / dt if dt > 0 else 0.0
        alpha = (omega - previous_omega) / dt if dt > 0 else 0.0
    else:
        turn_rate = 0.0
        vx = s.direction * speed
        omega = s.curvature_1pm * speed
        accel = (speed - state.speed_mps) / dt if dt > 0 else 0.0
        alpha = _curvature_slope(path, sigma) * speed * speed + s.curvature_1pm * accel
        if abs(omega) > rc.max_omega_radps:
            omega = math.copysign(rc.max_omega_radps, omega)
    sample = ReferenceSample(s.x_m, s.y_m, s.yaw_rad, vx, omega, s.direction * accel, alpha,
                             round(sigma), sigma / max(path.count - 1, 1), False)
    held = held_since is not None and sigma == path.turn_run_end[i] + 1.0 - TURN_HOLD
    return ReferenceState(sigma, speed, stamp_ns, turn_rate, held_since if held else None), sample
