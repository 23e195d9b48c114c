"""Trajectory validation and fixed-rate resampling (docs/metrics.md §1)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from retrace.core.angles import wrap_angle
from retrace.core.metrics import Trajectory, resample
from retrace.core.metrics.trajectory import Commands, interpolate_poses, travelled_m


def test_wrap_maps_to_half_open_interval_including_minus_pi() -> None:
    wrapped = wrap_angle([math.pi, -math.pi, 3 * math.pi, 0.5, -0.5 - 2 * math.pi])
    np.testing.assert_allclose(wrapped, [-math.pi, -math.pi, -math.pi, 0.5, -0.5], atol=1e-12)
    assert np.all(wrapped < math.pi)
    # a number and an array of it wrap to the same bits (the planner wraps floats, metrics arrays)
    for angle in (0.1, -3.0, 7.5, math.pi, 1e-17):
        assert wrap_angle(angle) == wrap_angle(np.array([angle]))[0]


def test_resample_is_on_the_fixed_grid_and_linear_in_position() -> None:
    t = np.array([0.0, 0.013, 0.4, 1.0])
    traj = Trajectory(t, 2.0 * t, -t, np.zeros(4))
    out = resample(traj, 20.0)
    np.testing.assert_allclose(out.t_s, np.arange(21) / 20.0)
    np.testing.assert_allclose(out.x_m, 2.0 * out.t_s)
    np.testing.assert_allclose(out.y_m, -out.t_s)


def test_resample_takes_the_shortest_way_round_for_heading() -> None:
    # From +170° to −170°: the short way passes through 180°, not through 0°.
    traj = Trajectory([0.0, 1.0], [0.0, 0.0], [0.0, 0.0], [math.radians(170), math.radians(-170)])
    _, _, yaw = interpolate_poses(traj, [0.5, 0.25])
    assert abs(wrap_angle(yaw[0] - math.pi)) < 1e-9
    assert math.degrees(yaw[1]) == pytest.approx(175.0)


def test_resample_limits_and_errors() -> None:
    traj = Trajectory([0.0, 1.0, 2.0], [0, 1, 2], [0, 0, 0], [0, 0, 0])
    part = resample(traj, 10.0, t_start_s=0.55, t_end_s=1.0)
    np.testing.assert_allclose(part.t_s, [0.55, 0.65, 0.75, 0.85, 0.95])
    with pytest.raises(ValueError):
        resample(traj, 0.0)
    with pytest.raises(ValueError):
        resample(traj, 10.0, t_start_s=1.5, t_end_s=1.0)


@pytest.mark.parametrize(
    ("t", "x"),
    [
        ([0.0, 0.0], [0.0, 1.0]),  # repeated stamp
        ([0.0, 1.0], [0.0, float("nan")]),  # NaN pose
        ([0.0, 1.0], [0.0]),  # length mismatch
    ],
)
def test_trajectory_rejects_bad_input(t: list[float], x: list[float]) -> None:
    with pytest.raises(ValueError):
        Trajectory(t, x, np.zeros(len(t)), np.zeros(len(t)))


def test_commands_validation_and_travelled() -> None:
    with pytest.raises(ValueError):
        Commands([0.0, 1.0], [0.0, float("inf")], [0.0, 0.0])
    np.testing.assert_allclose(travelled_m(np.array([[0, 0], [3, 4], [3, 5]])), [0.0, 5.0, 6.0])
