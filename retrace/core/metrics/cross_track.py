"""Path-based, time-free errors: cross-track (reading (i)), heading to path, along-track (docs/metrics.md §3.2–3.4)."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
from numpy.typing import NDArray

from retrace.core.metrics.config import MetricsConfig
from retrace.core.metrics.path import PathProjection, TaughtPath, on_turn_on_spot, path_heading_errors
from retrace.core.metrics.statistics import ErrorStats, arc_length_weights, error_stats, weighted_error_stats
from retrace.core.metrics.trajectory import FloatArray


@dataclasses.dataclass(frozen=True)
class CrossTrackStats:
    """Cross-track statistics of signed d: time-averaged and arc-length-averaged (docs/metrics.md §3.2).

    ``mean_abs`` mean |d|, ``rms``, ``p95`` of |d| (time: numpy linear interpolation; arc:
    weighted inverted CDF), ``max_abs``, ``mean`` the signed bias (+ = left of the path).
    """

    time: ErrorStats
    arc: ErrorStats


def cross_track_stats(
    projection: PathProjection, xy_m: FloatArray, include: NDArray[np.bool_] | None = None
) -> CrossTrackStats:
    """Both averaging modes over the samples; ``include`` selects samples (weights use all)."""
    signed = projection.signed_distance_m
    weights = arc_length_weights(xy_m)
    keep = np.ones(signed.size, dtype=bool) if include is None else np.asarray(include, dtype=bool)
    return CrossTrackStats(time=error_stats(signed[keep]), arc=weighted_error_stats(signed[keep], weights[keep]))


@dataclasses.dataclass(frozen=True)
class PathHeadingStats:
    """|e_ψ| against the matched segment, degrees; turn-on-spot samples reported apart (docs/metrics.md §3.3)."""

    mean_abs_deg: float
    rms_deg: float
    max_abs_deg: float
    count: int
    turn_mean_abs_deg: float
    turn_rms_deg: float
    turn_count: int


def path_heading_stats(
    path: TaughtPath, projection: PathProjection, yaw_rad: FloatArray, speed_mps: FloatArray | None = None,
    yaw_rate_radps: FloatArray | None = None, config: MetricsConfig | None = None,
) -> tuple[PathHeadingStats, FloatArray, NDArray[np.bool_]]:
    """The statistics, the per-sample e_ψ and the per-sample turn-on-spot mask (with the speeds,
    a robot turning in place near a taught turn on the spot counts as on it)."""
    e_psi = path_heading_errors(path, projection, yaw_rad)
    turn = on_turn_on_spot(path, projection, speed_mps, yaw_rate_radps, config)
    straight, turning = error_stats(e_psi[~turn]), error_stats(e_psi[turn])
    stats = PathHeadingStats(
        mean_abs_deg=math.degrees(straight.mean_abs),
        rms_deg=math.degrees(straight.rms),
        max_abs_deg=math.degrees(straight.max_abs),
        count=straight.count,
        turn_mean_abs_deg=math.degrees(turning.mean_abs),
        turn_rms_deg=math.degrees(turning.rms),
        turn_count=turning.count,
    )
    return stats, e_psi, turn


@dataclasses.dataclass(frozen=True)
class AlongTrackStats:
    """e_s = s_k − s_d(t_k), positive = ahead of schedule (docs/metrics.md §3.4)."""

    mean_m: float
    mean_abs_m: float
    rms_m: float
    max_abs_m: float


def along_track_errors(s_repeat_m: FloatArray, s_reference_m: FloatArray) -> FloatArray:
    """Per-sample e_s; both arc lengths from the same projection rule onto the same path."""
    return np.asarray(s_repeat_m, dtype=float) - np.asarray(s_reference_m, dtype=float)


def along_track_stats(e_s_m: FloatArray) -> AlongTrackStats:
    stats = error_stats(e_s_m)
    return AlongTrackStats(stats.mean, stats.mean_abs, stats.rms, stats.max_abs)
