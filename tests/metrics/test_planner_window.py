"""Planner-quality metrics (docs/metrics.md §7) and the evaluation window (docs/metrics.md §1.1)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from retrace.core.metrics import Commands, MetricsConfig, Trajectory
from retrace.core.metrics.planner_quality import (
    PlannerFrames,
    belief_arc_length,
    belief_index,
    planner_quality,
    true_keyframe_index,
)
from retrace.core.metrics.window import (
    END_DATA,
    END_FINISHED,
    END_STATIONARY,
    END_TIMEOUT,
    START_COMMAND,
    START_GT_MOTION,
    START_REFERENCE,
    after_first_metres,
    window_end,
    window_start,
)

KEYFRAME_S = np.arange(11) * 0.2  # keyframes every 0.2 m along a 2 m path


def test_true_index_belief_index_and_belief_arc_length() -> None:
    np.testing.assert_array_equal(
        true_keyframe_index([0.0, 0.09, 0.11, 0.5, 2.5, -1.0], KEYFRAME_S), [0, 0, 1, 2, 10, 0]
    )
    np.testing.assert_array_equal(belief_index([3, 3, 3], [0.49, 0.5, 0.9], 11), [2, 3, 3])
    np.testing.assert_allclose(belief_arc_length([3, 3, 3], [-0.2, 0.25, 1.5], KEYFRAME_S), [0.4, 0.45, 0.6])


def test_planner_quality_accuracy_and_localisation_error() -> None:
    s_true = np.array([0.0, 0.2, 0.4, 0.6, 0.8])  # i* = 0…4
    frames = PlannerFrames(
        t_s=np.arange(5.0),
        image_index=[0, 2, 4, 2, -1],  # exact, +1, +2, −1, none
        goal_index=[1, 1, 3, 3, 5],
        progress=[0.0, 0.75, 0.5, 1.0, 0.25],  # ŝ = 0.0, 0.15, 0.5, 0.6, 0.85
        heading_correction_rad=[0.1, -0.1, 0.0, 0.0, 0.0],
        along_path_correction_m=[0.0, 0.0, -0.02, 0.0, 0.0],
    )
    quality = planner_quality(frames, s_true, KEYFRAME_S, travelled_m=0.8)
    assert quality.image_exact == pytest.approx(1 / 5)
    assert quality.image_within_one == pytest.approx(3 / 5)
    # Belief indices: 0, 1, 3, 3, 4 against i* 0…4.
    assert quality.belief_exact == pytest.approx(4 / 5)
    assert quality.belief_within_one == pytest.approx(1.0)
    e_loc = np.array([0.0, -0.05, 0.1, 0.0, 0.05])
    assert quality.localisation_bias_m == pytest.approx(e_loc.mean())
    assert quality.localisation_mean_abs_m == pytest.approx(np.abs(e_loc).mean())
    assert quality.localisation_rms_m == pytest.approx(math.sqrt(np.mean(e_loc**2)))
    assert quality.localisation_max_abs_m == pytest.approx(0.1)
    assert quality.start_within_one
    assert quality.heading_correction_rad_per_m == pytest.approx(0.2 / 0.8)
    assert quality.along_correction_m_per_m == pytest.approx(0.02 / 0.8)


def test_window_start_rules() -> None:
    t = np.arange(0, 200) * 0.05
    x = np.where(t < 2.0, 0.0, 0.3 * (t - 2.0))
    gt = Trajectory(t, x, np.zeros_like(t), np.zeros_like(t))
    assert window_start(gt, reference_start_s=1.0) == (1.0, START_REFERENCE)
    commands = Commands([0.0, 1.0, 1.5, 1.55], [0.0, 0.0, 0.3, 0.3], [0.0, 0.0, 0.0, 0.0])
    assert window_start(gt, commands=commands) == (1.5, START_COMMAND)
    start, rule = window_start(gt)
    assert rule == START_GT_MOTION and start == pytest.approx(2.0)


def stopping_run(stop_at_m: float, path_length_m: float = 3.0) -> tuple[Trajectory, np.ndarray]:
    """0.3 m/s until ``stop_at_m``, then 3 s still (20 Hz)."""
    t = np.arange(0, int((stop_at_m / 0.3 + 3.0) * 20) + 1) / 20.0
    x = np.minimum(0.3 * t, stop_at_m)
    return Trajectory(t, x, np.zeros_like(t), np.zeros_like(t)), x


def test_window_end_rules() -> None:
    gt, progress = stopping_run(2.85)  # 95 % of 3 m, stops at t = 9.5 s
    t_end, rule = window_end(gt, progress, 3.0, 0.0)
    assert rule == END_STATIONARY and t_end == pytest.approx(9.5)
    assert window_end(gt, progress, 3.0, 0.0, finished_s=9.0) == (9.0, END_FINISHED)
    assert window_end(gt, progress, 3.0, 0.0, timeout_s=5.0) == (5.0, END_TIMEOUT)
    early, early_progress = stopping_run(2.0)  # stops at 67 %: not the end
    assert window_end(early, early_progress, 3.0, 0.0)[1] == END_DATA
    brief = Trajectory(gt.t_s[:200], gt.x_m[:200], gt.y_m[:200], gt.yaw_rad[:200])  # only 0.45 s still
    assert window_end(brief, progress[:200], 3.0, 0.0)[1] == END_DATA
    config = MetricsConfig(stationary_duration_s=0.4)
    assert window_end(brief, progress[:200], 3.0, 0.0, config=config)[1] == END_STATIONARY


def test_after_first_metres() -> None:
    np.testing.assert_array_equal(after_first_metres(np.array([0.0, 0.3, 0.5, 0.7]), 0.5), [False, False, True, True])
