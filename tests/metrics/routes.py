"""Synthetic routes for the metrics tests: straight lines, a U-turn and a circle, as GT trajectories."""

from __future__ import annotations

import numpy as np

from retrace.core.metrics import Trajectory


def polyline_trajectory(
    points: np.ndarray, speed_mps: float = 0.3, rate_hz: float = 50.0, t0_s: float = 0.0
) -> Trajectory:
    """Drive through ``points`` at constant speed, sampled at ``rate_hz``; yaw along the motion."""
    points = np.asarray(points, dtype=float)
    steps = np.hypot(*np.diff(points, axis=0).T)
    s = np.concatenate(([0.0], np.cumsum(steps)))
    t = np.arange(0.0, s[-1] / speed_mps, 1.0 / rate_hz)
    t = np.append(t, s[-1] / speed_mps) if t[-1] < s[-1] / speed_mps - 1e-9 else t
    s_t = speed_mps * t
    x = np.interp(s_t, s, points[:, 0])
    y = np.interp(s_t, s, points[:, 1])
    heading = np.arctan2(np.diff(points[:, 1]), np.diff(points[:, 0]))
    seg = np.clip(np.searchsorted(s, s_t, side="right") - 1, 0, len(heading) - 1)
    return Trajectory(t + t0_s, x, y, heading[seg])


def straight_points(length_m: float = 10.0, spacing_m: float = 0.01) -> np.ndarray:
    x = np.linspace(0.0, length_m, round(length_m / spacing_m) + 1)
    return np.column_stack((x, np.zeros_like(x)))


def u_turn_points(leg_m: float = 10.0, radius_m: float = 0.2, spacing_m: float = 0.01) -> np.ndarray:
    """Out along y = 0 to x = leg, a CCW semicircle of ``radius_m``, back along y = 2·radius."""
    out = np.column_stack((np.linspace(0.0, leg_m, int(leg_m / spacing_m) + 1), np.zeros(int(leg_m / spacing_m) + 1)))
    angles = np.linspace(-np.pi / 2, np.pi / 2, max(int(np.pi * radius_m / spacing_m), 8) + 1)[1:-1]
    arc = np.column_stack((leg_m + radius_m * np.cos(angles), radius_m + radius_m * np.sin(angles)))
    back_x = np.linspace(leg_m, 0.0, int(leg_m / spacing_m) + 1)
    back = np.column_stack((back_x, np.full_like(back_x, 2 * radius_m)))
    return np.vstack((out, arc, back))


def arc_points(radius_m: float, spacing_m: float, angle_rad: float) -> np.ndarray:
    """Vertices on a CCW circle about the origin, every ``spacing_m`` of arc, from angle 0."""
    count = round(angle_rad * radius_m / spacing_m)
    phi = np.arange(count + 1) * spacing_m / radius_m
    return np.column_stack((radius_m * np.cos(phi), radius_m * np.sin(phi)))
