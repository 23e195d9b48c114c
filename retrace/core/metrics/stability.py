"""Stability criteria S1–S3 and the drift diagnostic (docs/metrics.md §6.2)."""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import NDArray

from retrace.core.metrics.config import MetricsConfig
from retrace.core.metrics.trajectory import FloatArray

NAN = float("nan")


def settling_distance(travelled_m: FloatArray, distance_m: FloatArray, tolerance_m: float, hold_m: float) -> float:
    """Distance travelled until |d| ≤ tol and stays ≤ tol for the next ``hold_m`` (or to the end).

    NaN when it never settles.
    """
    travelled = np.asarray(travelled_m, dtype=float)
    bad = np.abs(np.asarray(distance_m, dtype=float)) > tolerance_m
    n = bad.size
    if n == 0:
        return NAN
    # next_bad[k]: index of the first bad sample at or after k (n if none).
    index = np.where(bad, np.arange(n), n)
    next_bad = np.minimum.accumulate(index[::-1])[::-1]
    travelled_at_next_bad = np.append(travelled, np.inf)[next_bad]
    # The first bad sample after k must lie beyond the hold distance (or not exist).
    settled = ~bad & (travelled_at_next_bad > travelled + hold_m)
    hits = np.flatnonzero(settled)
    return float(travelled[hits[0]]) if hits.size else NAN


def max_backtrack_m(s_m: FloatArray) -> float:
    """Largest drop of the progress s_k below its running maximum."""
    s = np.asarray(s_m, dtype=float)
    if s.size == 0:
        return NAN
    return float(np.max(np.maximum.accumulate(s) - s))


def drift_slope_m_per_100m(s_m: FloatArray, distance_m: FloatArray) -> float:
    """Least-squares slope of |d| against the path arc length s, metres of |d| per 100 m of path."""
    x = np.asarray(s_m, dtype=float)
    y = np.abs(np.asarray(distance_m, dtype=float))
    if x.size < 2 or np.ptp(x) <= 0.0:
        return NAN
    slope = np.polyfit(x, y, 1)[0]
    return float(slope * 100.0)


@dataclasses.dataclass(frozen=True)
class StabilityReport:
    """S1 bounded, S2 convergence (only for off-path starts), S3 progress, and diagnostics."""

    s1_bounded: bool
    #: None when the run did not start off-path (S2 does not apply).
    s2_converged: bool | None
    s3_progress: bool
    settling_distance_m: float
    max_cross_track_m: float
    max_path_heading_error_rad: float
    max_backtrack_m: float
    progress_fraction: float
    drift_m_per_100m: float

    @property
    def stable(self) -> bool:
        return self.s1_bounded and self.s3_progress and self.s2_converged is not False


def stability(
    travelled_m: FloatArray,
    distance_m: FloatArray,
    s_m: FloatArray,
    path_heading_error_rad: FloatArray,
    turn_on_spot: NDArray[np.bool_],
    path_length_m: float,
    include: NDArray[np.bool_] | None = None,
    config: MetricsConfig | None = None,
    turn_sweep_excess_rad: FloatArray | None = None,
) -> StabilityReport:
    """Evaluate S1–S3 over the window's samples; ``include`` is the after-L0 mask for S1's |d|.

    On turns on the spot S1 bounds, instead of e_ψ, how far the heading strays outside the turn's
    sweep (``turn_sweep_excess_rad``, when given). The drift trend is fitted against the
    progress s over the samples after settling.
    """
    config = config or MetricsConfig()
    d = np.abs(np.asarray(distance_m, dtype=float))
    keep = np.ones(d.size, dtype=bool) if include is None else np.asarray(include, dtype=bool)
    max_d = float(d[keep].max()) if keep.any() else NAN
    e_psi = np.abs(np.asarray(path_heading_error_rad, dtype=float))[~np.asarray(turn_on_spot, dtype=bool)]
    max_psi = float(e_psi.max()) if e_psi.size else 0.0
    if turn_sweep_excess_rad is not None:
        on_turn = np.abs(np.asarray(turn_sweep_excess_rad, dtype=float))[np.asarray(turn_on_spot, dtype=bool)]
        max_psi = max(max_psi, float(on_turn.max()) if on_turn.size else 0.0)
    s1 = max_d <= config.success.max_cross_track_m and max_psi <= config.max_path_heading_error_rad
    settle = settling_distance(travelled_m, d, config.settling_tolerance_m, config.settling_hold_m)
    off_path_start = d.size > 0 and d[0] > config.settling_tolerance_m
    s2 = (not np.isnan(settle)) if off_path_start else None
    # a turn on the spot is a small loop of the taught path (the centre circles the ICR), where
    # the projection can step back a loop's length without the robot going back: skip it
    turning = np.asarray(turn_on_spot, dtype=bool)
    s_all = np.asarray(s_m, dtype=float)
    backtrack = max_backtrack_m(s_all[~turning] if turning.size == s_all.size and (~turning).any() else s_all)
    progress = float(np.max(s_m) / path_length_m) if d.size and path_length_m > 0 else NAN
    s3 = backtrack <= config.max_backtrack_m and progress >= config.min_progress_fraction
    travelled = np.asarray(travelled_m, dtype=float)
    after = travelled >= (0.0 if np.isnan(settle) else settle)
    drift = drift_slope_m_per_100m(np.asarray(s_m, dtype=float)[after], d[after])
    return StabilityReport(
        s1_bounded=bool(s1),
        s2_converged=s2,
        s3_progress=bool(s3),
        settling_distance_m=settle,
        max_cross_track_m=max_d,
        max_path_heading_error_rad=max_psi,
        max_backtrack_m=backtrack,
        progress_fraction=progress,
        drift_m_per_100m=drift,
    )
