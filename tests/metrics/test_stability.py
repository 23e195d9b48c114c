"""Stability S1–S3, settling distance, drift and command activity (docs/metrics.md §6.2)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from retrace.core.metrics import MetricsConfig
from retrace.core.metrics.command_activity import command_activity
from retrace.core.metrics.stability import drift_slope_m_per_100m, max_backtrack_m, settling_distance, stability
from retrace.core.metrics.trajectory import Commands


def test_settling_distance_needs_two_metres_within_tolerance() -> None:
    travelled = np.linspace(0.0, 10.0, 1001)
    d = np.where(travelled < 3.0, 0.5 - 0.5 * travelled / 3.0, 0.05)  # ≤ 0.1 from 2.4 m on
    assert settling_distance(travelled, d, 0.1, 2.0) == pytest.approx(2.4, abs=0.011)  # one sample
    spiked = d.copy()
    spiked[(travelled > 3.5) & (travelled < 3.6)] = 0.2  # within 2 m after 2.4: settles after it
    assert settling_distance(travelled, spiked, 0.1, 2.0) == pytest.approx(3.6)
    late = np.where(travelled < 9.0, 0.3, 0.05)  # settles 1 m before the end: counts
    assert settling_distance(travelled, late, 0.1, 2.0) == pytest.approx(9.0)
    assert math.isnan(settling_distance(travelled, np.full_like(travelled, 0.3), 0.1, 2.0))


def test_backtrack_and_drift() -> None:
    assert max_backtrack_m([0.0, 1.0, 2.0, 1.7, 2.5, 2.4]) == pytest.approx(0.3)
    travelled = np.linspace(0, 50, 501)
    assert drift_slope_m_per_100m(travelled, 0.01 + 0.001 * travelled) == pytest.approx(0.1)


def run_stability(d: np.ndarray, s: np.ndarray, e_psi: np.ndarray | None = None, **kwargs: object):
    travelled = np.linspace(0.0, float(s[-1] - s[0]) if s[-1] > s[0] else 10.0, d.size)
    e_psi = np.zeros(d.size) if e_psi is None else e_psi
    return stability(travelled, d, s, e_psi, np.zeros(d.size, dtype=bool), 10.0, **kwargs)  # type: ignore[arg-type]


def test_stability_criteria() -> None:
    s = np.linspace(0.0, 10.0, 201)
    good = run_stability(np.full(201, 0.05), s)
    assert good.s1_bounded and good.s3_progress and good.s2_converged is None and good.stable
    assert not run_stability(np.full(201, 0.6), s).s1_bounded
    assert not run_stability(np.full(201, 0.05), s, e_psi=np.full(201, math.radians(50))).s1_bounded
    short = run_stability(np.full(201, 0.05), np.linspace(0.0, 9.0, 201))
    assert not short.s3_progress  # 90 % < 95 %
    back = s.copy()
    back[100:110] -= 0.25
    assert not run_stability(np.full(201, 0.05), back).s3_progress
    # Off-path start: S2 applies.
    converging = run_stability(np.linspace(0.4, 0.0, 201), s)
    assert converging.s2_converged is True and converging.settling_distance_m == pytest.approx(7.5, abs=0.06)
    diverging = run_stability(np.linspace(0.2, 0.45, 201), s)
    assert diverging.s2_converged is False and not diverging.stable


def test_command_activity_counts_chattering() -> None:
    t = np.arange(0, 101) * 0.02  # 2 s at 50 Hz
    omega = np.where(np.arange(101) % 2 == 0, 0.1, -0.1)
    activity = command_activity(Commands(t, np.full(101, 0.3), omega))
    assert activity.tv_yaw_rate_radps_per_s == pytest.approx(100 * 0.2 / 2.0)
    assert activity.tv_speed_mps_per_s == 0.0
    assert activity.yaw_rate_sign_changes_per_s == pytest.approx(100 / 2.0)
    assert activity.saturated_fraction == 0.0
    quiet = command_activity(Commands(t, np.full(101, 0.3), omega * 0.4))  # |ω| = 0.04 < 0.05
    assert quiet.yaw_rate_sign_changes_per_s == 0.0
    capped = command_activity(Commands(t, np.full(101, 0.35), omega), MetricsConfig(command_max_speed_mps=0.35))
    assert capped.saturated_fraction == 1.0
    assert math.isnan(command_activity(Commands([0.0], [0.0], [0.0])).tv_speed_mps_per_s)


def test_a_step_back_on_a_turn_on_the_spot_is_not_backtracking() -> None:
    """Turning in place, the centre circles the ICR and the taught path has a small loop there:
    the projection may step back by the loop's length, which is not the robot going back."""
    s = np.concatenate((np.linspace(0, 5, 101), [5.0, 4.75, 4.8, 5.0], np.linspace(5.05, 10, 100)))
    turn = np.zeros(s.size, dtype=bool)
    turn[101:105] = True
    d = np.full(s.size, 0.02)
    travelled = np.linspace(0, 10, s.size)
    flagged = stability(travelled, d, s, np.zeros(s.size), turn, 10.0)
    unflagged = stability(travelled, d, s, np.zeros(s.size), np.zeros(s.size, dtype=bool), 10.0)
    assert flagged.max_backtrack_m < 0.01 and flagged.s3_progress
    assert unflagged.max_backtrack_m == pytest.approx(0.25) and not unflagged.s3_progress


def test_on_turns_s1_bounds_the_overshoot_not_e_psi() -> None:
    s = np.linspace(0.0, 10.0, 201)
    d = np.full(201, 0.05)
    turning = np.zeros(201, dtype=bool)
    turning[90:110] = True
    e_psi = np.where(turning, math.radians(90.0), 0.0)  # mid-turn: the path heading means nothing
    within = stability(np.linspace(0, 10, 201), d, s, e_psi, turning, 10.0, turn_sweep_excess_rad=np.zeros(201))
    assert within.s1_bounded
    overshoot = np.where(turning, math.radians(50.0), 0.0)
    past = stability(np.linspace(0, 10, 201), d, s, e_psi, turning, 10.0, turn_sweep_excess_rad=overshoot)
    assert not past.s1_bounded and math.degrees(past.max_path_heading_error_rad) == pytest.approx(50.0)
