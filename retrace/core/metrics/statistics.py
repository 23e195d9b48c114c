"""Summary statistics of error samples, unweighted and weighted (docs/metrics.md §3.2)."""

from __future__ import annotations

import dataclasses

import numpy as np
from numpy.typing import ArrayLike

NAN = float("nan")


@dataclasses.dataclass(frozen=True)
class ErrorStats:
    """mean |e|, RMS, P95 of |e|, max |e|, signed mean and std of |e| over n samples."""

    # ``scalar``: the name of the figure in a run's scalars (report.py; the section adds its unit)
    mean_abs: float = dataclasses.field(metadata={"scalar": "mean"})
    rms: float = dataclasses.field(metadata={"scalar": "rms"})
    p95: float = dataclasses.field(metadata={"scalar": "p95"})
    max_abs: float = dataclasses.field(metadata={"scalar": "max"})
    mean: float = dataclasses.field(metadata={"scalar": "bias"})
    std_abs: float = dataclasses.field(metadata={"scalar": "std"})
    count: int


EMPTY_STATS = ErrorStats(NAN, NAN, NAN, NAN, NAN, NAN, 0)


def error_stats(errors: ArrayLike) -> ErrorStats:
    """Time-averaged statistics; P95 is numpy.percentile's linear interpolation."""
    e = np.asarray(errors, dtype=float)
    if e.size == 0:
        return EMPTY_STATS
    a = np.abs(e)
    return ErrorStats(
        mean_abs=float(a.mean()),
        rms=float(np.sqrt(np.mean(e * e))),
        p95=float(np.percentile(a, 95)),
        max_abs=float(a.max()),
        mean=float(e.mean()),
        std_abs=float(a.std()),
        count=int(e.size),
    )


def _weighted(values: ArrayLike, weights: ArrayLike, what: str) -> tuple[np.ndarray, np.ndarray]:
    v, w = np.asarray(values, dtype=float), np.asarray(weights, dtype=float)
    if v.shape != w.shape:
        raise ValueError(f"{what} and weights must have the same shape")
    return v, w


def weighted_percentile(values: ArrayLike, weights: ArrayLike, q: float) -> float:
    """Inverted-CDF percentile: the first sorted value whose cumulative weight ≥ q/100·ΣW."""
    v, w = _weighted(values, weights, "values")
    total = w.sum()
    if v.size == 0 or not total > 0.0:
        return NAN
    order = np.argsort(v, kind="stable")
    cumulative = np.cumsum(w[order])
    index = int(np.searchsorted(cumulative, q / 100.0 * total, side="left"))
    return float(v[order][min(index, v.size - 1)])


def weighted_error_stats(errors: ArrayLike, weights: ArrayLike) -> ErrorStats:
    """Weighted statistics (arc-length averaging); max is over samples of positive weight."""
    e, w = _weighted(errors, weights, "errors")
    total = w.sum()
    if e.size == 0 or not total > 0.0:
        return EMPTY_STATS
    a = np.abs(e)
    mean_abs = float(np.sum(w * a) / total)
    return ErrorStats(
        mean_abs=mean_abs,
        rms=float(np.sqrt(np.sum(w * e * e) / total)),
        p95=weighted_percentile(a, w, 95.0),
        max_abs=float(a[w > 0.0].max()),
        mean=float(np.sum(w * e) / total),
        std_abs=float(np.sqrt(np.sum(w * (a - mean_abs) ** 2) / total)),
        count=int(np.count_nonzero(w > 0.0)),
    )


def arc_length_weights(xy_m: ArrayLike) -> np.ndarray:
    """w_k = (|q_k − q_{k−1}| + |q_{k+1} − q_k|)/2, one-sided at the ends; Σw = distance travelled."""
    xy = np.asarray(xy_m, dtype=float)
    if len(xy) < 2:
        return np.zeros(len(xy))
    steps = np.hypot(*np.diff(xy, axis=0).T)
    w = np.zeros(len(xy))
    w[:-1] += steps / 2.0
    w[1:] += steps / 2.0
    return w
