"""Cross-track statistics: arc-length weighting and the weighted P95 (docs/metrics.md §3.2)."""

from __future__ import annotations

import numpy as np
import pytest

from retrace.core.metrics.cross_track import cross_track_stats
from retrace.core.metrics.path import project, taught_path
from retrace.core.metrics.statistics import (
    arc_length_weights,
    error_stats,
    weighted_error_stats,
    weighted_percentile,
)
from tests.metrics.routes import straight_points


def test_arc_length_weights_are_half_steps_one_sided_at_the_ends() -> None:
    w = arc_length_weights(np.array([[0.0, 0.0], [1.0, 0.0], [3.0, 0.0], [3.0, 0.0]]))
    np.testing.assert_allclose(w, [0.5, 1.5, 1.0, 0.0])
    assert w.sum() == pytest.approx(3.0)  # the distance travelled


def test_weighted_percentile_is_the_inverted_cdf() -> None:
    values = np.arange(1.0, 101.0)
    assert weighted_percentile(values, np.ones(100), 95) == 95.0
    assert np.percentile(values, 95) == pytest.approx(95.05)  # the unweighted rule differs
    assert weighted_percentile([1.0, 2.0, 3.0, 4.0], [1, 1, 1, 97], 95) == 4.0
    assert weighted_percentile([1.0, 2.0, 3.0, 4.0], [97, 1, 1, 1], 95) == 1.0
    assert weighted_percentile([4.0, 1.0, 3.0, 2.0], [97, 1, 1, 1], 95) == 4.0  # order-independent
    assert np.isnan(weighted_percentile([1.0], [0.0], 95))


def test_weighted_stats_by_hand() -> None:
    stats = weighted_error_stats([0.1, -0.3, 0.2], [1.0, 3.0, 0.0])
    assert stats.mean_abs == pytest.approx((0.1 + 0.9) / 4)
    assert stats.rms == pytest.approx(np.sqrt((0.01 + 3 * 0.09) / 4))
    assert stats.mean == pytest.approx((0.1 - 0.9) / 4)
    assert stats.max_abs == pytest.approx(0.3)  # the zero-weight sample does not count
    assert stats.p95 == pytest.approx(0.3)
    plain = error_stats([0.1, -0.3, 0.2])
    assert plain.mean_abs == pytest.approx(0.2)
    assert plain.max_abs == pytest.approx(0.3)


def test_standing_still_dilutes_the_time_mean_but_not_the_arc_mean() -> None:
    path = taught_path(straight_points(10.0, 0.05))
    # Driving along x at y = 0.2 for 5 m, then standing at (5, 0) for many samples, then on.
    moving_x = np.linspace(0.0, 5.0, 101)
    drive = np.column_stack((moving_x, np.full_like(moving_x, 0.2)))
    still = np.tile([[5.0, 0.0]], (400, 1))
    xy_still = np.vstack((drive, still))
    xy_moving = np.vstack((drive, still[:1]))
    s_still = cross_track_stats(project(path, xy_still), xy_still)
    s_moving = cross_track_stats(project(path, xy_moving), xy_moving)
    assert s_still.arc.mean_abs == pytest.approx(s_moving.arc.mean_abs)
    assert s_still.arc.rms == pytest.approx(s_moving.arc.rms)
    assert s_still.arc.p95 == pytest.approx(s_moving.arc.p95)
    assert s_moving.arc.mean_abs == pytest.approx(0.2, abs=0.01)
    # Time-averaged: 400 samples at d = 0 dilute the mean.
    assert s_still.time.mean_abs < 0.25 * s_moving.time.mean_abs


def test_include_mask_selects_samples() -> None:
    path = taught_path(straight_points(10.0, 0.05))
    x = np.linspace(0, 4, 81)
    y = np.where(x < 0.5, 0.4, 0.05)
    xy = np.column_stack((x, y))
    stats = cross_track_stats(project(path, xy), xy, include=x >= 0.5)
    assert stats.time.max_abs == pytest.approx(0.05)
    assert cross_track_stats(project(path, xy), xy).time.max_abs == pytest.approx(0.4)
