"""The terrain calibration: the scripted teach drive's wheel-odometry drift over 44 m against the
one drift Nourizadeh et al. measured with RTK ground truth (Section V-B): 0.502 m indoors and
0.904 m on wet grass over their 44 m teach route."""

from __future__ import annotations

import statistics

import pytest

from retrace.demo.teach_drift import PAPER_ROUTE_M, drive_teach, paper_route

SEEDS = (1, 2, 3)


@pytest.mark.slow
def test_teach_drift_is_the_papers_indoors_and_on_wet_grass() -> None:
    assert paper_route().length_m == pytest.approx(PAPER_ROUTE_M)
    indoor = [drive_teach("indoor", seed) for seed in SEEDS]
    wet = [drive_teach("wet-grass", seed) for seed in SEEDS]
    for run in indoor + wet:
        assert 43.5 < run.distance_m < 46.0  # the route was driven, on the ground truth
    assert statistics.mean(r.drift_m for r in indoor) == pytest.approx(0.50, abs=0.10)
    assert statistics.mean(r.drift_m for r in wet) == pytest.approx(0.90, abs=0.15)
    # within the literature figures the paper cites: slip peaks about 25 %, skid about 0.1 m/s
    assert max(r.slip_peak for r in wet) <= 0.27
    assert max(r.skid_peak_mps for r in wet) <= 0.11
    assert min(r.slip_peak for r in wet) > 0.15 and min(r.skid_peak_mps for r in wet) > 0.06

