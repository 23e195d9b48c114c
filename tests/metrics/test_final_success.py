"""Final errors (docs/metrics.md §5), success criteria and the Wilson interval (docs/metrics.md §6.1, test vector 6)."""

from __future__ import annotations

import math

import pytest
from scipy.stats import binomtest

from retrace.core.metrics import SuccessThresholds
from retrace.core.metrics.final import final_errors
from retrace.core.metrics.success import judge_success, wilson_interval


def test_final_errors_components() -> None:
    final = final_errors((10.1, 0.05, 0.1), (10.0, 0.0, 0.0))
    assert final.position_m == pytest.approx(math.hypot(0.1, 0.05))
    assert (final.along_m, final.lateral_m) == pytest.approx((0.1, 0.05))
    assert (final.dx_m, final.dy_m) == pytest.approx((0.1, 0.05))
    assert final.heading_deg == pytest.approx(math.degrees(0.1))
    turned = final_errors((10.1, 0.05, math.pi / 2 + 0.3), (10.0, 0.0, math.pi / 2))
    assert turned.along_m == pytest.approx(0.05)  # goal faces +y: world dy is along
    assert turned.lateral_m == pytest.approx(-0.1)  # +x is to the right of +y
    assert turned.heading_rad == pytest.approx(0.3)
    wrapped = final_errors((0, 0, math.radians(-179)), (0, 0, math.radians(179)))
    assert wrapped.heading_deg == pytest.approx(2.0)


def test_vector_6_wilson_interval() -> None:
    lo, hi = wilson_interval(9, 10)
    assert (round(lo, 3), round(hi, 3)) == (0.596, 0.982)
    lo, hi = wilson_interval(20, 20)
    assert (round(lo, 3), round(hi, 3)) == (0.839, 1.0)
    # Independent check against scipy for a spread of cases.
    for k, n in [(0, 5), (1, 7), (5, 5), (13, 44), (3, 100)]:
        expected = binomtest(k, n).proportion_ci(confidence_level=0.95, method="wilson")
        assert wilson_interval(k, n) == pytest.approx((expected.low, expected.high), abs=2e-4)
    # Not the Wald interval p ± z·sqrt(p(1−p)/n), which collapses to a point at 20/20.
    assert wilson_interval(20, 20)[0] < 0.9
    with pytest.raises(ValueError):
        wilson_interval(11, 10)


def verdict(**overrides: object):
    arguments = {
        "final": final_errors((10.0, 0.1, 0.0), (10.0, 0.0, 0.0)),
        "max_cross_track_m": 0.2,
        "duration_s": 100.0,
        "nominal_duration_s": 60.0,
    }
    arguments.update(overrides)
    return judge_success(**arguments)  # type: ignore[arg-type]


def test_success_needs_every_criterion() -> None:
    assert verdict().success
    assert not verdict(final=final_errors((10.31, 0.0, 0.0), (10.0, 0.0, 0.0))).reached_goal
    assert not verdict(final=final_errors((10.0, 0.0, math.radians(16)), (10.0, 0.0, 0.0))).success
    assert not verdict(max_cross_track_m=0.51).stayed_on_path
    assert not verdict(max_cross_track_m=float("nan")).success  # NaN fails
    assert not verdict(duration_s=121.0).in_time
    assert not verdict(finished=False).in_time  # ended on the timeout
    assert not verdict(intervention=True).success
    assert not verdict(collision=True).no_intervention
    failed = verdict(fault=True, max_cross_track_m=0.6)
    assert not failed.no_fault and len(failed.reasons) == 2
    relaxed = SuccessThresholds(goal_radius_m=0.5)
    assert verdict(final=final_errors((10.4, 0.0, 0.0), (10.0, 0.0, 0.0)), thresholds=relaxed).success
