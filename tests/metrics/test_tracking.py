"""Time-indexed errors against a reference (docs/metrics.md §2, test vector 3)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from retrace.core.metrics import Trajectory
from retrace.core.metrics.cross_track import along_track_errors
from retrace.core.metrics.path import project, taught_path
from retrace.core.metrics.tracking import tracking_errors, tracking_stats
from tests.metrics.routes import straight_points


def test_vector_3_robot_half_a_second_late() -> None:
    t = np.arange(20, 401) / 20.0  # 1 s … 20 s at 20 Hz
    reference = Trajectory(np.arange(0, 401) / 20.0, 0.3 * np.arange(0, 401) / 20.0, np.zeros(401), np.zeros(401))
    robot = Trajectory(t, 0.3 * (t - 0.5), np.zeros_like(t), np.zeros_like(t))
    errors = tracking_errors(robot, reference)
    np.testing.assert_allclose(errors.e_x_m, -0.15, atol=1e-12)
    np.testing.assert_allclose(errors.e_y_m, 0.0, atol=1e-12)
    np.testing.assert_allclose(errors.e_along_m, -0.15, atol=1e-12)  # behind the reference
    np.testing.assert_allclose(errors.e_cross_m, 0.0, atol=1e-12)
    stats = tracking_stats(errors)
    assert stats.mae_x_m == pytest.approx(0.15)
    assert stats.mae_y_m == pytest.approx(0.0, abs=1e-12)
    assert stats.ref_distance_mean_m == pytest.approx(0.15)
    assert stats.ref_distance_max_m == pytest.approx(0.15)
    # Cross-track to the path is 0 and along-track error against the reference is −0.15 m.
    path = taught_path(straight_points(10.0, 0.05))
    proj = project(path, robot.xy_m)
    assert proj.distance_m.max() < 1e-12
    x_d = 0.3 * t
    s_d = project(path, np.column_stack((x_d, np.zeros_like(t)))).s_m
    e_s = along_track_errors(proj.s_m, s_d)
    # Until the reference has left the 10 m path (t ≤ 33 s here: all samples).
    np.testing.assert_allclose(e_s, -0.15, atol=1e-12)


def test_body_frame_split_follows_the_reference_heading() -> None:
    # Reference heading +90° (driving along +y); robot 0.1 m ahead and 0.05 m to the right (+x).
    reference = Trajectory([0.0, 1.0], [0.0, 0.0], [0.0, 1.0], [math.pi / 2, math.pi / 2])
    robot = Trajectory([0.5], [0.05], [0.6], [math.pi / 2 + 0.1])
    errors = tracking_errors(robot, reference)
    assert errors.e_along_m[0] == pytest.approx(0.1)
    assert errors.e_cross_m[0] == pytest.approx(-0.05)  # right of the reference
    assert errors.e_yaw_rad[0] == pytest.approx(0.1)
    assert errors.e_ref_m[0] == pytest.approx(math.hypot(0.05, 0.1))


def test_heading_error_wraps_and_mae_is_in_degrees() -> None:
    reference = Trajectory([0.0, 1.0], [0.0, 0.0], [0.0, 0.0], [math.radians(179), math.radians(179)])
    robot = Trajectory([0.0, 1.0], [0.0, 0.0], [0.0, 0.0], [math.radians(-179), math.radians(177)])
    stats = tracking_stats(tracking_errors(robot, reference))
    assert stats.mae_yaw_deg == pytest.approx(2.0)  # +2° across ±180°, and −2°


def test_reference_distance_between_the_mae_bounds() -> None:
    # docs/metrics.md's consistency check: (MAE_x + MAE_y)/√2 ≤ mean |(e_x, e_y)| ≤ MAE_x + MAE_y.
    rng = np.random.default_rng(3)
    for _ in range(20):
        t = np.arange(200) * 0.05
        reference = Trajectory(t, 0.3 * t, np.zeros_like(t), np.zeros_like(t))
        robot = Trajectory(t, 0.3 * t + rng.normal(0, 0.02, t.size), rng.normal(0, 0.03, t.size), np.zeros_like(t))
        s = tracking_stats(tracking_errors(robot, reference))
        assert (s.mae_x_m + s.mae_y_m) / math.sqrt(2) <= s.ref_distance_mean_m <= s.mae_x_m + s.mae_y_m
        assert s.ref_distance_rms_m >= s.ref_distance_mean_m
