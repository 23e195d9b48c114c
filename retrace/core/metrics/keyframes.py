"""Keyframe-indexed errors in the style of Dall'Osto et al. — reading (iii) (docs/metrics.md §4).

Follows QVPR/teach-repeat ``scripts/ground_truth_post_processing.py`` as docs/metrics.md describes
it: Hungarian assignment on squared distance, ±20 % index window, 30° heading gate, teach
minus repeat in the teach frame.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray
from scipy.optimize import linear_sum_assignment

from retrace.core.angles import wrap_angle
from retrace.core.metrics.config import MetricsConfig
from retrace.core.metrics.trajectory import FloatArray, Trajectory


@dataclasses.dataclass(frozen=True, eq=False)
class KeyframeAssignment:
    """Pairs (keyframe i, repeat sample j) and whether each pair met the window and gate."""

    keyframe_index: NDArray[np.intp]
    repeat_index: NDArray[np.intp]
    #: False where the pair carried the penalty cost (outside window or heading gate).
    admissible: NDArray[np.bool_]


def assignment_cost(
    keyframes: Trajectory, repeat: Trajectory, config: MetricsConfig | None = None
) -> tuple[FloatArray, NDArray[np.bool_]]:
    """(N, M_r) cost: squared distance, or the penalty outside the window / heading gate."""
    config = config or MetricsConfig()
    n, m = len(keyframes), len(repeat)
    diff_x = keyframes.x_m[:, None] - repeat.x_m[None, :]
    diff_y = keyframes.y_m[:, None] - repeat.y_m[None, :]
    cost = diff_x**2 + diff_y**2
    fraction = np.arange(n) / n
    lo = np.round((fraction - config.keyframe_window_fraction) * m)
    hi = np.round((fraction + config.keyframe_window_fraction) * m)
    column = np.arange(m)[None, :]
    in_window = (column >= lo[:, None]) & (column < hi[:, None])
    # |wrap(θ_K − θ_q)| ≤ gate  ⇔  cos(θ_K − θ_q) ≥ cos(gate), as outer products (no (N, M) wrap).
    cos_diff = np.outer(np.cos(keyframes.yaw_rad), np.cos(repeat.yaw_rad)) + np.outer(
        np.sin(keyframes.yaw_rad), np.sin(repeat.yaw_rad)
    )
    heading_ok = cos_diff >= np.cos(config.keyframe_heading_gate_rad) - 1e-12
    admissible = in_window & heading_ok
    return np.where(admissible, cost, config.keyframe_penalty_cost), admissible


def assign_keyframes(
    keyframes: Trajectory, repeat: Trajectory, config: MetricsConfig | None = None
) -> KeyframeAssignment:
    """One-to-one assignment minimising total cost (scipy's linear_sum_assignment)."""
    cost, admissible = assignment_cost(keyframes, repeat, config)
    rows, cols = linear_sum_assignment(cost)
    return KeyframeAssignment(rows.astype(np.intp), cols.astype(np.intp), admissible[rows, cols])


def relocalisation_jumps(keyframes: Trajectory, config: MetricsConfig | None = None) -> NDArray[np.bool_]:
    """Keyframes whose GT jumped ≥ the threshold from the previous one (to be excluded)."""
    config = config or MetricsConfig()
    steps = np.hypot(np.diff(keyframes.x_m), np.diff(keyframes.y_m))
    return np.concatenate(([False], steps >= config.keyframe_gt_jump_m))


@dataclasses.dataclass(frozen=True, eq=False)
class KeyframeErrors:
    """Per assigned pair: along-path e[0], lateral e[1], orientation, and distance."""

    keyframe_index: NDArray[np.intp]
    repeat_index: NDArray[np.intp]
    along_m: FloatArray
    lateral_m: FloatArray
    orientation_rad: FloatArray
    distance_m: FloatArray
    #: Pairs used in the summaries: admissible and not after a relocalisation jump.
    used: NDArray[np.bool_]


def keyframe_errors(keyframes: Trajectory, repeat: Trajectory, config: MetricsConfig | None = None) -> KeyframeErrors:
    """e = R(−θ_K)·(p_K − p_q) (teach minus repeat, teach frame) for each assigned pair."""
    assignment = assign_keyframes(keyframes, repeat, config)
    i, j = assignment.keyframe_index, assignment.repeat_index
    dx = keyframes.x_m[i] - repeat.x_m[j]
    dy = keyframes.y_m[i] - repeat.y_m[j]
    c, s = np.cos(keyframes.yaw_rad[i]), np.sin(keyframes.yaw_rad[i])
    used = assignment.admissible & ~relocalisation_jumps(keyframes, config)[i]
    return KeyframeErrors(
        keyframe_index=i,
        repeat_index=j,
        along_m=c * dx + s * dy,
        lateral_m=-s * dx + c * dy,
        orientation_rad=wrap_angle(keyframes.yaw_rad[i] - repeat.yaw_rad[j]),
        distance_m=np.hypot(dx, dy),
        used=used,
    )


@dataclasses.dataclass(frozen=True)
class KeyframeStats:
    """RMS lateral and orientation (the script's summaries) and the keyframe distance error."""

    rms_lateral_m: float
    rms_orientation_deg: float
    #: Meaningless when the repeat is sampled more densely than the teach (script's note).
    rms_along_m: float
    distance_mean_m: float
    distance_rms_m: float
    distance_max_m: float
    pair_count: int
    excluded_count: int


def keyframe_stats(errors: KeyframeErrors) -> KeyframeStats:
    u = errors.used
    nan = float("nan")

    def rms(values: FloatArray) -> float:
        return float(np.sqrt(np.mean(values[u] ** 2))) if u.any() else nan

    return KeyframeStats(
        rms_lateral_m=rms(errors.lateral_m),
        rms_orientation_deg=math.degrees(rms(errors.orientation_rad)),
        rms_along_m=rms(errors.along_m),
        distance_mean_m=float(errors.distance_m[u].mean()) if u.any() else nan,
        distance_rms_m=rms(errors.distance_m),
        distance_max_m=float(errors.distance_m[u].max()) if u.any() else nan,
        pair_count=int(u.sum()),
        excluded_count=int((~u).sum()),
    )
