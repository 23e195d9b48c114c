"""The scripted "person" who drives the teach run in simulation: follows a planned path on the
ground truth, as a human driver follows the corridor by eye (so the taught path is where the
plan says, whatever the odometry believes). Pure pursuit on moving parts, heading control on
turns on the spot. Pure function of the pose and the follower's state.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from retrace.core.angles import wrap_angle
from retrace.sim.route_plan import PlannedPath


@dataclasses.dataclass(frozen=True)
class TeachDriveParams:
    """How the scripted driver drives: speeds, look-ahead, turn rate and tolerances."""

    speed_mps: float = 0.3
    turn_rate_radps: float = 0.5
    lookahead_m: float = 0.35
    heading_gain: float = 2.5
    heading_tolerance_rad: float = math.radians(1.0)
    goal_tolerance_m: float = 0.05


@dataclasses.dataclass(frozen=True)
class FollowerState:
    """Index of the plan sample the driver has reached; ``done`` at the end of the plan."""

    index: int = 0
    done: bool = False


def _part_end(path: PlannedPath, i: int) -> int:
    """Last sample of the moving part after sample ``i``: the one before the next turn, or the end."""
    turns_ahead = np.flatnonzero(path.turning[i + 2:])
    return i + 1 + int(turns_ahead[0]) if len(turns_ahead) else len(path.x_m) - 1


def teach_command(
    path: PlannedPath, state: FollowerState, x_m: float, y_m: float, yaw_rad: float,
    params: TeachDriveParams = TeachDriveParams(),
) -> tuple[float, float, FollowerState]:
    """(vx, ω) to command now and the follower's next state."""
    n = len(path.x_m)
    i = state.index
    if state.done or i >= n - 1:
        return 0.0, 0.0, FollowerState(n - 1, True)
    if path.turning[i + 1]:
        # a turn on the spot: rotate to the heading at the end of this turn, standing still
        j = i + 1
        while j + 1 < n and path.turning[j + 1] and path.segment[j + 1] == path.segment[i + 1]:
            j += 1
        error = wrap_angle(float(path.yaw_rad[j]) - yaw_rad)
        if abs(error) < params.heading_tolerance_rad:
            return 0.0, 0.0, FollowerState(j, j >= n - 1)
        omega = float(np.clip(params.heading_gain * error, -params.turn_rate_radps, params.turn_rate_radps))
        return 0.0, omega, state
    # moving part: advance the index to the nearest sample ahead (monotone, within this part)
    end = _part_end(path, i)
    window = slice(i, min(end, i + 100) + 1)
    d2 = (path.x_m[window] - x_m) ** 2 + (path.y_m[window] - y_m) ** 2
    i = i + int(np.argmin(d2))
    if i >= end and float(np.hypot(path.x_m[end] - x_m, path.y_m[end] - y_m)) < params.goal_tolerance_m:
        return 0.0, 0.0, FollowerState(end, end >= n - 1)
    # look-ahead point along the path
    k = i
    while k < end and math.hypot(path.x_m[k] - x_m, path.y_m[k] - y_m) < params.lookahead_m:
        k += 1
    dx, dy = float(path.x_m[k]) - x_m, float(path.y_m[k]) - y_m
    distance = math.hypot(dx, dy)
    aim_x, aim_y = dx, dy
    if k == end and distance < params.lookahead_m:
        # near the end of a part, aim past it along its last heading: pure pursuit on a point
        # that collapses onto the robot swings the heading (the end pose is where a turn starts)
        extra = params.lookahead_m - distance
        aim_x += extra * math.cos(float(path.yaw_rad[end]))
        aim_y += extra * math.sin(float(path.yaw_rad[end]))
    alpha = wrap_angle(math.atan2(aim_y, aim_x) - yaw_rad)
    speed = params.speed_mps
    if k == end:  # slow down into the end of a moving part (before a turn or the goal)
        speed = min(speed, max(0.05, 1.2 * distance))
        ahead = dx * math.cos(float(path.yaw_rad[end])) + dy * math.sin(float(path.yaw_rad[end]))
        if distance < params.goal_tolerance_m or ahead <= 0.0:  # there, or level with it
            return 0.0, 0.0, FollowerState(end, end >= n - 1)
    if abs(alpha) > math.radians(60):  # badly misaligned: turn towards the path first
        return 0.0, math.copysign(params.turn_rate_radps, alpha), FollowerState(i, False)
    omega = 2.0 * speed * math.sin(alpha) / max(math.hypot(aim_x, aim_y), 1e-3)  # pure pursuit curvature × speed
    return speed, omega, FollowerState(i, False)
