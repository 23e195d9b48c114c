"""Keyframe-indexed errors: Hungarian assignment, ±20 % window, 30° gate, signs (docs/metrics.md §4)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from retrace.core.metrics import Trajectory
from retrace.core.metrics.keyframes import (
    assign_keyframes,
    assignment_cost,
    keyframe_errors,
    keyframe_stats,
    relocalisation_jumps,
)


def poses(x: np.ndarray, y: np.ndarray, yaw: np.ndarray) -> Trajectory:
    x = np.asarray(x, dtype=float)
    return Trajectory(np.arange(x.size, dtype=float), x, np.broadcast_to(y, x.shape), np.broadcast_to(yaw, x.shape))


def test_lateral_error_is_teach_minus_repeat_in_the_teach_frame() -> None:
    keyframes = poses(np.arange(10.0), 0.0, 0.0)
    repeat = poses(np.arange(10.0) + 0.02, 0.1, 0.05)  # 0.1 m to the left, 2 cm ahead, yawed
    errors = keyframe_errors(keyframes, repeat)
    np.testing.assert_array_equal(errors.repeat_index, np.arange(10))
    np.testing.assert_allclose(errors.lateral_m, -0.1)
    np.testing.assert_allclose(errors.along_m, -0.02)
    np.testing.assert_allclose(errors.orientation_rad, -0.05)
    stats = keyframe_stats(errors)
    assert stats.rms_lateral_m == pytest.approx(0.1)
    assert stats.rms_orientation_deg == pytest.approx(math.degrees(0.05))
    assert stats.distance_mean_m == pytest.approx(math.hypot(0.1, 0.02))
    # Rotated teach frame: a keyframe heading +90° turns a world +x offset into a lateral one.
    turned = keyframe_errors(
        poses([0.0, 0.0, 0.0], [0.0, 1.0, 2.0], math.pi / 2), poses([0.1] * 3, [0, 1, 2], math.pi / 2)
    )
    np.testing.assert_allclose(turned.lateral_m, 0.1, atol=1e-12)  # teach minus repeat: repeat is right
    np.testing.assert_allclose(turned.along_m, 0.0, atol=1e-12)


def test_heading_gate_rejects_a_closer_sample_facing_the_other_way() -> None:
    keyframes = poses(np.arange(10.0), 0.0, 0.0)
    x = np.repeat(np.arange(10.0), 2) + np.tile([0.05, 0.2], 10)
    yaw = np.tile([math.pi, 0.0], 10)  # the closer sample of each pair faces backwards
    repeat = poses(x, 0.0, yaw)
    assignment = assign_keyframes(keyframes, repeat)
    np.testing.assert_array_equal(assignment.repeat_index, 2 * np.arange(10) + 1)
    assert assignment.admissible.all()


def test_index_window_keeps_keyframes_to_their_part_of_the_route() -> None:
    # The repeat passes the route twice: lap 1 exactly, lap 2 1 cm to the side.
    keyframes = poses(np.arange(10.0), 0.0, 0.0)
    repeat = poses(np.tile(np.arange(10.0), 2), np.repeat([0.0, 0.01], 10), 0.0)
    _, admissible = assignment_cost(keyframes, repeat)
    # Keyframe i may use repeat indices [round((i/10 − 0.2)·20), round((i/10 + 0.2)·20)).
    for i in range(10):
        allowed = np.flatnonzero(admissible[i])
        assert allowed.min() == max(0, 2 * i - 4) and allowed.max() == min(19, 2 * i + 3)
    errors = keyframe_errors(keyframes, repeat)
    last = np.flatnonzero(errors.keyframe_index == 9)[0]
    assert errors.repeat_index[last] == 19  # lap 2: lap 1's x = 9 (index 9) is outside the window
    assert errors.distance_m[last] == pytest.approx(0.01)


def test_assignment_is_one_to_one() -> None:
    keyframes = poses([0.0, 0.1, 0.2, 5.0, 5.1], 0.0, 0.0)
    repeat = poses([0.1, 0.15, 5.05, 5.06, 9.0], 0.0, 0.0)
    assignment = assign_keyframes(keyframes, repeat)
    assert len(set(assignment.repeat_index.tolist())) == assignment.repeat_index.size


def test_relocalisation_jump_excludes_the_keyframe() -> None:
    keyframes = poses([0.0, 0.2, 0.4, 1.4, 1.6], 0.0, 0.0)
    np.testing.assert_array_equal(relocalisation_jumps(keyframes), [False, False, False, True, False])
    errors = keyframe_errors(keyframes, poses(np.linspace(0, 1.6, 40), 0.0, 0.0))
    assert not errors.used[errors.keyframe_index == 3].any()
    assert keyframe_stats(errors).excluded_count >= 1
