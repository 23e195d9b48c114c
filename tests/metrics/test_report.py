"""evaluate_run end to end on synthetic runs, aggregate, format_table and JSON (docs/metrics.md §8)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from retrace.core.metrics import Commands, MetricsConfig, Trajectory, aggregate, evaluate_run
from retrace.core.metrics.planner_quality import PlannerFrames
from retrace.core.metrics.report import GOAL_LAST_KEYFRAME, GOAL_LAST_TEACH_SAMPLE
from retrace.core.metrics.window import END_STATIONARY, START_REFERENCE
from retrace.demo.table import format_table, ratio_lines
from tests.metrics.routes import polyline_trajectory, u_turn_points

SPEED_MPS = 0.3
TEACH = polyline_trajectory(u_turn_points(4.0, 0.5, 0.01), speed_mps=SPEED_MPS, rate_hz=50.0)
KEYFRAMES = TEACH.select(np.arange(0, len(TEACH), int(0.2 / SPEED_MPS * 50)))


def offset_run(lateral_m: np.ndarray | float, delay_s: float = 0.5, t0_s: float = 100.0) -> Trajectory:
    """The teach route shifted left by ``lateral_m`` (per teach sample), ``delay_s`` behind schedule,
    standing 1 s before and 3 s after (the reference starts at ``t0_s``)."""
    normal_x, normal_y = -np.sin(TEACH.yaw_rad), np.cos(TEACH.yaw_rad)
    x = TEACH.x_m + lateral_m * normal_x
    y = TEACH.y_m + lateral_m * normal_y
    t = TEACH.t_s + t0_s + delay_s
    before = np.arange(-50, 0) / 50.0 + t[0]
    after = t[-1] + np.arange(1, 151) / 50.0
    return Trajectory(
        np.concatenate((before, t, after)),
        np.concatenate((np.full(50, x[0]), x, np.full(150, x[-1]))),
        np.concatenate((np.full(50, y[0]), y, np.full(150, y[-1]))),
        np.concatenate((np.full(50, TEACH.yaw_rad[0]), TEACH.yaw_rad, np.full(150, TEACH.yaw_rad[-1]))),
    )


def reference(t0_s: float = 100.0) -> Trajectory:
    return Trajectory(TEACH.t_s + t0_s, TEACH.x_m, TEACH.y_m, TEACH.yaw_rad)


def commands(t0_s: float = 100.0, delay_s: float = 0.5) -> Commands:
    t = np.arange(0, int(TEACH.duration_s * 50)) / 50.0 + t0_s + delay_s
    return Commands(
        np.concatenate(([t0_s - 1.0], t)), np.concatenate(([0.0], np.full(t.size, SPEED_MPS))), np.zeros(t.size + 1)
    )


@pytest.fixture(scope="module")
def good_report():
    return evaluate_run(
        TEACH, offset_run(0.03), reference=reference(), commands=commands(), keyframes=KEYFRAMES, label="good", seed=1
    )


def test_three_readings_of_distance_on_an_offset_late_run(good_report) -> None:
    r = good_report
    assert r.window.start_rule == START_REFERENCE and r.window.t_start_s == pytest.approx(100.0)
    assert r.window.end_rule == END_STATIONARY
    assert r.window.t_end_s == pytest.approx(100.5 + TEACH.duration_s, abs=0.06)
    # (i) cross-track: the 3 cm lateral offset, also around the 0.5 m U-turn; signed: left.
    assert r.cross_track.time.mean_abs == pytest.approx(0.03, abs=1e-3)
    assert r.cross_track.time.mean == pytest.approx(0.03, abs=1e-3)
    assert r.cross_track.arc.mean_abs == pytest.approx(0.03, abs=1e-3)
    assert r.cross_track.time.max_abs == pytest.approx(0.03, abs=1e-3)
    # (ii) reference distance: 0.15 m behind, 3 cm aside.
    assert r.tracking is not None and r.along_track is not None
    assert r.tracking.ref_distance_mean_m == pytest.approx(math.hypot(0.15, 0.03), abs=0.01)
    assert r.tracking.ref_along_rms_m == pytest.approx(0.15, abs=0.01)
    assert r.tracking.ref_cross_mean_m == pytest.approx(0.03, abs=0.01)
    assert r.along_track.mean_m == pytest.approx(-0.15, abs=0.01)
    # (iii) keyframe distance; (ii) ≥ (i) and (iii) ≥ (i).
    assert r.keyframes is not None and r.keyframes.pair_count == len(KEYFRAMES)
    assert r.keyframes.distance_mean_m >= r.cross_track.time.mean_abs - 1e-4
    assert r.tracking.ref_distance_mean_m >= r.cross_track.time.mean_abs
    assert r.keyframes.rms_lateral_m == pytest.approx(0.03, abs=2e-3)
    assert r.path_heading.mean_abs_deg < 0.5
    # Final error against the last keyframe, success, stability.
    assert r.goal_source == GOAL_LAST_KEYFRAME
    assert r.final.position_m < 0.1
    assert r.succeeded and r.success.reasons == ()
    assert r.stability.stable and r.stability.s2_converged is None
    assert r.command_activity is not None and r.command_activity.tv_yaw_rate_radps_per_s == 0.0
    assert r.travelled_m == pytest.approx(r.path_length_m, abs=0.1)


def test_a_diverging_run_fails_and_is_unstable() -> None:
    drift = np.linspace(0.0, 0.8, len(TEACH))
    r = evaluate_run(TEACH, offset_run(drift), reference=reference(), keyframes=KEYFRAMES, label="bad")
    assert not r.succeeded
    assert not r.success.stayed_on_path and not r.success.reached_goal
    assert not r.stability.s1_bounded and not r.stability.stable
    assert r.stability.drift_m_per_100m == pytest.approx(0.8 / r.path_length_m * 100, rel=0.05)


def converging_offset(start_m: float) -> np.ndarray:
    """Lateral offset from ``start_m`` + 2 cm down to 2 cm over the first metre of travel."""
    travelled = np.concatenate(([0.0], np.cumsum(np.hypot(np.diff(TEACH.x_m), np.diff(TEACH.y_m)))))
    return start_m * np.clip(1.0 - travelled / 1.0, 0.0, None) + np.sign(start_m) * 0.02


def test_off_path_start_uses_l0_and_settling() -> None:
    # Starts 0.6 m to the right, converges within 1 m of travel: L0 = 0.5 m does not hide it all.
    r = evaluate_run(TEACH, offset_run(converging_offset(-0.6)), reference=reference(), keyframes=KEYFRAMES)
    assert r.started_off_path
    assert r.cross_track.time.max_abs == pytest.approx(0.62, abs=0.01)
    # The robot covers √(1 + 0.6²) m of travel per metre of route while converging.
    stretch = math.sqrt(1.0 + 0.6**2)
    assert r.cross_track_after_l0.time.max_abs == pytest.approx(0.6 * (1 - 0.5 / stretch) + 0.02, abs=0.01)
    assert r.success.stayed_on_path  # criterion 2 after the L0 exclusion
    assert r.stability.s2_converged is True
    assert r.stability.settling_distance_m == pytest.approx((1 - 0.08 / 0.6) * stretch, abs=0.02)


def test_start_near_the_return_leg_needs_the_initial_arc_length() -> None:
    # 0.6 m to the left of the start is 0.38 m from the return leg's end: a global first search
    # snaps there (as docs/metrics.md prescribes), and centring it on s = 0 fixes it.
    run = offset_run(converging_offset(0.6))
    snapped = evaluate_run(TEACH, run, reference=reference(), keyframes=KEYFRAMES)
    assert snapped.series.s_m[0] > snapped.path_length_m - 0.1
    fixed = evaluate_run(
        TEACH, run, reference=reference(), keyframes=KEYFRAMES, config=MetricsConfig(initial_arc_length_m=0.0)
    )
    assert fixed.series.s_m[0] < 0.01
    assert fixed.cross_track.time.max_abs == pytest.approx(0.62, abs=0.01)
    assert fixed.succeeded and fixed.stability.s2_converged is True


def test_without_reference_or_keyframes() -> None:
    r = evaluate_run(TEACH, offset_run(0.03), commands=commands())
    assert r.tracking is None and r.along_track is None and r.keyframes is None
    assert r.goal_source == GOAL_LAST_TEACH_SAMPLE
    assert r.window.t_start_s == pytest.approx(100.5)  # first non-zero command
    assert r.cross_track.time.mean_abs == pytest.approx(0.03, abs=1e-3)
    summary = aggregate([r])
    table = format_table([("no reference", summary)])
    row = table.splitlines()[2]
    assert row.count("—") == 5  # MAE x, y, θ, (ii) and (iii)


#: The run scalars eval.json and the tables have always named (more are derived as sections grow).
NAMED_SCALARS = (
    "mae_x_m", "mae_y_m", "mae_yaw_deg", "rms_x_m", "rms_y_m", "rms_yaw_deg", "ref_distance_mean_m",
    "ref_distance_rms_m", "ref_distance_p95_m", "ref_distance_max_m", "ref_along_rms_m", "ref_cross_rms_m",
    "cross_track_mean_m", "cross_track_rms_m", "cross_track_p95_m", "cross_track_max_m", "cross_track_bias_m",
    "cross_track_arc_mean_m", "cross_track_arc_rms_m", "cross_track_arc_p95_m", "cross_track_arc_bias_m",
    "cross_track_after_l0_mean_m", "cross_track_after_l0_max_m", "path_heading_mean_abs_deg",
    "path_heading_rms_deg", "along_track_mean_m", "along_track_rms_m", "keyframe_distance_mean_m",
    "keyframe_distance_rms_m", "keyframe_rms_lateral_m", "keyframe_rms_orientation_deg", "final_position_m",
    "final_along_m", "final_lateral_m", "final_dx_m", "final_dy_m", "final_heading_deg", "duration_s",
    "settling_distance_m", "drift_m_per_100m", "progress_fraction", "tv_speed_mps_per_s", "tv_yaw_rate_radps_per_s",
    "yaw_rate_sign_changes_per_s", "saturated_fraction", "planner_image_within_one", "planner_image_exact",
    "planner_belief_within_one", "planner_belief_exact", "planner_localisation_bias_m",
    "planner_localisation_mean_abs_m", "planner_localisation_rms_m"
)


def test_scalars_are_derived_from_the_report_sections(good_report) -> None:
    scalars = good_report.scalars()
    assert set(NAMED_SCALARS) <= set(scalars)
    r = good_report
    assert scalars["cross_track_bias_m"] == r.cross_track.time.mean  # ErrorStats' names, the section's unit
    assert scalars["ref_along_rms_m"] == r.tracking.ref_along_rms_m
    assert scalars["final_heading_deg"] == r.final.heading_deg  # an angle in rad is reported in degrees
    assert scalars["max_path_heading_error_deg"] == math.degrees(r.stability.max_path_heading_error_rad)
    assert scalars["duration_s"] == r.window.duration_s and "t_start_s" not in scalars  # times are not figures
    assert scalars["keyframe_distance_max_m"] == r.keyframes.distance_max_m  # every float field, not a hand list
    no_reference = evaluate_run(TEACH, offset_run(0.03), keyframes=None).scalars()
    assert set(no_reference) == set(scalars)
    assert math.isnan(no_reference["mae_x_m"]) and math.isnan(no_reference["keyframe_distance_max_m"])


def test_planner_frames_are_evaluated_against_gt_progress(good_report) -> None:
    t = good_report.series.t_s[::10]
    s = good_report.series.s_m[::10]
    from retrace.core.metrics.path import project, taught_path

    keyframe_s = project(taught_path(TEACH), KEYFRAMES.xy_m).s_m
    goal = np.clip(np.searchsorted(keyframe_s, s, side="right"), 1, len(keyframe_s) - 1)
    u = (s - keyframe_s[goal - 1]) / (keyframe_s[goal] - keyframe_s[goal - 1])
    # Plus one frame before the window (global localisation while standing): not counted.
    frames = PlannerFrames(
        np.concatenate(([t[0] - 0.5], t)),
        image_index=np.concatenate(([5], np.where(u < 0.5, goal - 1, goal))),
        goal_index=np.concatenate(([6], goal)),
        progress=np.concatenate(([0.0], u)),
    )
    r = evaluate_run(TEACH, offset_run(0.03), reference=reference(), keyframes=KEYFRAMES, planner_frames=frames)
    assert r.planner is not None
    assert r.planner.frame_count == t.size and r.planner.start_within_one
    assert r.planner.image_exact > 0.95 and r.planner.belief_exact > 0.95
    assert r.planner.localisation_mean_abs_m < 0.01


def test_aggregate_table_and_json(good_report) -> None:
    bad = evaluate_run(
        TEACH,
        offset_run(np.linspace(0.0, 0.8, len(TEACH))),
        reference=reference(),
        keyframes=KEYFRAMES,
        label="bad",
        seed=2,
    )
    summary = aggregate([good_report, bad])
    assert summary["n_runs"] == 2 and summary["successes"] == 1
    assert summary["success_interval_95"] == pytest.approx([0.0945, 0.9055], abs=1e-3)
    assert summary["failed_runs"][0]["label"] == "bad"
    assert summary["stability"] == "unstable" and summary["unstable_runs"] == ["bad"]
    cross = summary["metrics"]["cross_track_mean_m"]
    assert cross["n"] == 2
    assert cross["mean"] == pytest.approx((good_report.cross_track.time.mean_abs + bad.cross_track.time.mean_abs) / 2)
    assert summary["metrics"]["final_position_m_successful"]["n"] == 1
    pooled = summary["pooled_abs_x_m"]
    n1, n2 = good_report.tracking.sample_count, bad.tracking.sample_count
    assert pooled["mean"] == pytest.approx((n1 * good_report.tracking.mae_x_m + n2 * bad.tracking.mae_x_m) / (n1 + n2))
    json.dumps(summary, allow_nan=False)
    json.dumps(good_report.to_dict(include_series=True), allow_nan=False)

    table = format_table([("SMC", aggregate([good_report])), ("both", summary)])
    lines = table.splitlines()
    header = [c.strip() for c in lines[0].strip("|").split("|")]
    assert header[2].startswith("dist. (i) to path") and header[3].startswith("dist. (i) max")  # reading (i) leads
    assert "MAE x (m)" in header and "dist. (ii) ref. (m)" in header and "dist. (iii) keyframe (m)" in header
    smc = [c.strip() for c in lines[2].strip("|").split("|")]
    assert smc[0] == "SMC" and smc[1] == "1"
    assert smc[2] == f"{good_report.cross_track.time.mean_abs * 100:.2f}"
    assert smc[5] == f"{good_report.tracking.mae_x_m:.3f}±{good_report.tracking.std_abs_x_m:.3f}"
    assert smc[7] == f"{good_report.tracking.ref_distance_mean_m:.3f}"
    assert smc[-1] == "Stable" and smc[-2].startswith("1/1")
    both = [c.strip() for c in lines[3].strip("|").split("|")]
    assert both[-1] == "Unstable (1/2)"
    assert both[3] == f"{bad.cross_track.time.max_abs * 100:.1f}"  # worst run's max
    assert any("−0.5/+2.0 m" in line for line in lines)
    smc_row, baseline_row = aggregate([good_report]), summary
    ratios = ratio_lines([("main: smc indoor 0.35 m/s", smc_row), ("main: baseline indoor 0.35 m/s", baseline_row),
                          ("main: smc wet-grass 0.6 m/s", smc_row)])  # no baseline for it: no line
    expected = good_report.cross_track.time.mean_abs / summary["metrics"]["cross_track_mean_m"]["mean"]
    assert ratios[1] == (f"  main: indoor 0.35 m/s: dist. (i) mean {expected:.2f}×, MAE θ "
                         f"{good_report.tracking.mae_yaw_deg / summary['metrics']['mae_yaw_deg']['mean']:.2f}×, "
                         f"dist. (i) max {good_report.cross_track.time.max_abs / bad.cross_track.time.max_abs:.2f}×")
    assert len(ratios) == 2


def test_config_reaches_every_part() -> None:
    strict = MetricsConfig(success=MetricsConfig().success.__class__(max_cross_track_m=0.02))
    r = evaluate_run(TEACH, offset_run(0.03), reference=reference(), keyframes=KEYFRAMES, config=strict)
    assert not r.success.stayed_on_path
    assert r.to_dict()["config"]["success"]["max_cross_track_m"] == 0.02
    with pytest.raises(ValueError):
        evaluate_run(TEACH, offset_run(0.03), reference=reference(t0_s=1000.0))


def test_sweep_figure_draws_every_row(good_report, tmp_path) -> None:
    """`retrace eval`'s summary figure: one bar per row, readable by OpenCV, larger with more rows."""
    import cv2

    from retrace.demo.figures import sweep_figure

    bad = evaluate_run(TEACH, offset_run(np.linspace(0.0, 0.8, len(TEACH))), reference=reference(),
                       keyframes=KEYFRAMES, label="bad", seed=2)
    rows = [("main: smc indoor 0.35 m/s", aggregate([good_report])),
            ("main: baseline indoor 0.35 m/s", aggregate([good_report, bad]))]
    one = cv2.imread(str(sweep_figure(tmp_path / "one.png", rows[:1])))
    two = cv2.imread(str(sweep_figure(tmp_path / "two.png", rows)))
    assert one is not None and two is not None
    assert two.shape[0] > one.shape[0] and two.shape[1] == one.shape[1]
    assert (two < 128).any(axis=2).mean() > 0.01  # drawn on, not blank
