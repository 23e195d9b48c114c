"""Time-indexed tracking errors against a reference trajectory (docs/metrics.md §2).

Errors are actual minus reference; absolute statistics equal the paper's desired-minus-actual.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from retrace.core.angles import wrap_angle
from retrace.core.metrics.statistics import ErrorStats, error_stats
from retrace.core.metrics.trajectory import FloatArray, Trajectory, interpolate_poses


@dataclasses.dataclass(frozen=True, eq=False)
class TrackingErrors:
    """Per-sample errors of a repeat against r(t) at the repeat's sample times."""

    t_s: FloatArray
    e_x_m: FloatArray
    e_y_m: FloatArray
    e_yaw_rad: FloatArray
    #: |(e_x, e_y)|: reading (ii) of the paper's "distance error".
    e_ref_m: FloatArray
    #: Along the reference heading, > 0 ahead of the reference.
    e_along_m: FloatArray
    #: Across the reference heading, > 0 left of the reference.
    e_cross_m: FloatArray


def tracking_errors(repeat: Trajectory, reference: Trajectory) -> TrackingErrors:
    """e = q − r(t_k) for every repeat sample; r is interpolated (held past its ends)."""
    x_d, y_d, yaw_d = interpolate_poses(reference, repeat.t_s)
    e_x = repeat.x_m - x_d
    e_y = repeat.y_m - y_d
    e_yaw = wrap_angle(repeat.yaw_rad - yaw_d)
    cos_d, sin_d = np.cos(yaw_d), np.sin(yaw_d)
    return TrackingErrors(
        t_s=repeat.t_s.copy(),
        e_x_m=e_x,
        e_y_m=e_y,
        e_yaw_rad=e_yaw,
        e_ref_m=np.hypot(e_x, e_y),
        e_along_m=cos_d * e_x + sin_d * e_y,
        e_cross_m=-sin_d * e_x + cos_d * e_y,
    )


@dataclasses.dataclass(frozen=True)
class TrackingStats:
    """MAE (the SMC paper's x, y, θ "mae"), reference-distance and body-frame statistics."""

    mae_x_m: float
    mae_y_m: float
    mae_yaw_deg: float
    #: std of |e_x|, |e_y| (the paper's "±"), per sample.
    std_abs_x_m: float
    std_abs_y_m: float
    rms_x_m: float
    rms_y_m: float
    rms_yaw_deg: float
    #: Reading (ii): |(e_x, e_y)| — mean, RMS, P95 (numpy linear), max.
    ref_distance_mean_m: float
    ref_distance_rms_m: float
    ref_distance_p95_m: float
    ref_distance_max_m: float
    ref_along_mean_m: float
    ref_along_rms_m: float
    ref_cross_mean_m: float
    ref_cross_rms_m: float
    sample_count: int


def tracking_stats(errors: TrackingErrors) -> TrackingStats:
    """Unweighted (time-averaged) statistics over the fixed-rate samples."""
    ex, ey, ref = error_stats(errors.e_x_m), error_stats(errors.e_y_m), error_stats(errors.e_ref_m)
    eyaw = error_stats(errors.e_yaw_rad)
    along, cross = error_stats(errors.e_along_m), error_stats(errors.e_cross_m)
    return TrackingStats(
        mae_x_m=ex.mean_abs,
        mae_y_m=ey.mean_abs,
        mae_yaw_deg=math.degrees(eyaw.mean_abs),
        std_abs_x_m=ex.std_abs,
        std_abs_y_m=ey.std_abs,
        rms_x_m=ex.rms,
        rms_y_m=ey.rms,
        rms_yaw_deg=math.degrees(eyaw.rms),
        ref_distance_mean_m=ref.mean_abs,
        ref_distance_rms_m=ref.rms,
        ref_distance_p95_m=ref.p95,
        ref_distance_max_m=ref.max_abs,
        ref_along_mean_m=along.mean,
        ref_along_rms_m=along.rms,
        ref_cross_mean_m=cross.mean,
        ref_cross_rms_m=cross.rms,
        sample_count=ex.count,
    )


__all__ = ["ErrorStats", "TrackingErrors", "TrackingStats", "tracking_errors", "tracking_stats"]
