"""Projection onto the taught polyline: point-to-segment, monotone window, side (docs/metrics.md §3.1, §9)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from retrace.core.metrics import MetricsConfig, Trajectory
from retrace.core.metrics.cross_track import cross_track_stats, path_heading_stats
from retrace.core.metrics.path import on_turn_on_spot, project, taught_path, turn_sweep_excess
from tests.metrics.routes import arc_points, polyline_trajectory, straight_points, u_turn_points


def test_vector_1_constant_offset_on_straight_path() -> None:
    path = taught_path(straight_points(10.0, 0.05))
    x = np.linspace(0.0, 10.0, 201)
    xy = np.column_stack((x, np.full_like(x, 0.1)))
    proj = project(path, xy)
    np.testing.assert_allclose(proj.distance_m, 0.1, atol=1e-12)
    stats = cross_track_stats(proj, xy)
    for mode in (stats.time, stats.arc):
        assert mode.mean_abs == pytest.approx(0.1)
        assert mode.rms == pytest.approx(0.1)
        assert mode.p95 == pytest.approx(0.1)
        assert mode.max_abs == pytest.approx(0.1)
        assert mode.mean == pytest.approx(0.1)  # signed: left of the path
    heading, e_psi, _ = path_heading_stats(path, proj, np.zeros_like(x))
    assert heading.mean_abs_deg == 0.0
    np.testing.assert_array_equal(e_psi, 0.0)
    np.testing.assert_allclose(proj.s_m, x, atol=1e-12)


def test_vector_2_point_to_segment_against_vertex_only() -> None:
    keyframes = straight_points(10.0, 0.2)
    x = np.linspace(0.0, 10.0, 4_001)  # uniform samples exactly on the path
    xy = np.column_stack((x, np.zeros_like(x)))
    # Vertex-only matcher (the mistake §1 warns about): nearest keyframe position.
    vertex_only = np.min(np.abs(x[:, None] - keyframes[None, :, 0]), axis=1)
    assert vertex_only.mean() == pytest.approx(0.05, abs=1e-4)
    assert vertex_only.max() == pytest.approx(0.1, abs=1e-4)
    proj = project(taught_path(keyframes), xy)
    assert proj.distance_m.max() < 1e-12


def test_vector_4_u_turn_monotone_window_versus_global_search() -> None:
    path = taught_path(u_turn_points(10.0, 0.2, 0.01))
    # The robot drives the outbound leg, the U-turn, then drifts on the return leg to y = 0.15.
    out = np.column_stack((np.linspace(0, 10, 201), np.zeros(201)))
    phi = np.linspace(-math.pi / 2, math.pi / 2, 30)
    turn = np.column_stack((10 + 0.2 * np.cos(phi), 0.2 + 0.2 * np.sin(phi)))
    back_x = np.linspace(10, 5, 101)
    back_y = np.interp(back_x, [5, 6, 8, 10], [0.15, 0.15, 0.4, 0.4])
    xy = np.vstack((out, turn, np.column_stack((back_x, back_y))))
    assert tuple(xy[-1]) == (5.0, 0.15)
    monotone = project(path, xy)
    assert monotone.distance_m[-1] == pytest.approx(0.25)
    assert monotone.signed_distance_m[-1] == pytest.approx(0.25)  # left of the return leg (runs in −x)
    assert monotone.s_m[-1] == pytest.approx(10 + math.pi * 0.2 + 5, abs=0.02)
    wrong = project(path, xy, monotone=False)
    assert wrong.distance_m[-1] == pytest.approx(0.15)
    assert wrong.s_m[-1] == pytest.approx(5.0, abs=1e-9)  # snapped to the outbound leg


def test_vector_5_chords_cut_the_circle() -> None:
    phi = np.linspace(0.0, 6.0, 3_001)
    on_circle = np.column_stack((np.cos(phi), np.sin(phi)))
    coarse = project(taught_path(arc_points(1.0, 0.3, 6.0)), on_circle)
    assert coarse.distance_m.max() == pytest.approx(1.0 - math.cos(0.15), abs=1e-7)  # 0.011229 m
    assert coarse.distance_m.max() == pytest.approx(0.3**2 / 8, abs=3e-5)  # Δs²/8R
    # The samples are outside every chord: to the right of a CCW polyline.
    assert np.all(coarse.signed_distance_m <= 1e-15)
    fine = project(taught_path(arc_points(1.0, 0.02, 6.0)), on_circle)
    assert fine.distance_m.max() == pytest.approx(5e-5, rel=0.01)  # about 0.05 mm


def test_side_sign_follows_the_path_direction() -> None:
    forward = taught_path(np.array([[0.0, 0.0], [10.0, 0.0]]))
    backward = taught_path(np.array([[10.0, 0.0], [0.0, 0.0]]))
    pts = np.array([[5.0, 0.1], [5.0, -0.1]])
    np.testing.assert_allclose(project(forward, pts, monotone=False).signed_distance_m, [0.1, -0.1])
    np.testing.assert_allclose(project(backward, pts, monotone=False).signed_distance_m, [-0.1, 0.1])


def test_window_widens_with_the_robots_own_motion() -> None:
    path = taught_path(straight_points(20.0, 0.05))
    sparse = np.array([[0.0, 0.0], [5.0, 0.0], [12.0, 0.02]])  # steps of 5 m and 7 m > forward margin
    proj = project(path, sparse)
    np.testing.assert_allclose(proj.s_m, [0.0, 5.0, 12.0], atol=1e-12)
    np.testing.assert_allclose(proj.distance_m, [0.0, 0.0, 0.02], atol=1e-12)


def test_back_margin_follows_a_reversing_robot() -> None:
    path = taught_path(straight_points(10.0, 0.05))
    x = np.concatenate((np.linspace(0, 5, 51), np.linspace(5, 4.6, 5)))
    proj = project(path, np.column_stack((x, np.zeros_like(x))))
    np.testing.assert_allclose(proj.s_m, x, atol=1e-12)
    # A 0.8 m jump backwards in one step (< the forward margin, so no widening) is limited by the
    # back margin: the window [4.5, 7.0] reaches only the segment [4.45, 4.50] touching it.
    far_back = project(path, np.array([[5.0, 0.0], [4.2, 0.0]]))
    assert far_back.s_m[1] == pytest.approx(4.45)
    assert far_back.distance_m[1] == pytest.approx(0.25)


def test_custom_margins_are_used() -> None:
    path = taught_path(straight_points(10.0, 0.05))
    config = MetricsConfig(window_back_m=1.0)
    proj = project(path, np.array([[5.0, 0.0], [4.2, 0.0]]), config)
    assert proj.s_m[1] == pytest.approx(4.2)
    assert proj.distance_m[1] == pytest.approx(0.0)


def test_duplicate_teach_samples_are_merged_and_turn_on_spot_flagged() -> None:
    # Drive 1 m along x, turn on the spot by 90° (many samples at one place), drive 1 m along y.
    n_turn = 40
    x = np.concatenate((np.linspace(0, 1, 51), np.full(n_turn, 1.0), np.full(50, 1.0)))
    y = np.concatenate((np.zeros(51), np.zeros(n_turn), np.linspace(0.02, 1, 50)))
    yaw = np.concatenate((np.zeros(51), np.linspace(0, math.pi / 2, n_turn), np.full(50, math.pi / 2)))
    teach = Trajectory(np.arange(x.size) * 0.05, x, y, yaw)
    path = taught_path(teach)
    assert path.vertices_m.shape[0] == 101  # the 40 turning samples add no vertex
    assert path.length_m == pytest.approx(2.0)
    flagged = np.flatnonzero(path.turn_on_spot)
    # Only segments within r_turn of the corner are flagged.
    assert flagged.size > 0
    assert np.all(np.abs(path.s_m[flagged] - 1.0) <= 0.06 + 0.02 + 1e-9)
    # A repeat sample at the corner, heading 45°: its e_ψ is reported apart.
    proj = project(path, np.array([[0.5, 0.0], [1.0, 0.0], [1.0, 0.5]]))
    assert list(on_turn_on_spot(path, proj)) == [False, True, False]
    stats, _, _ = path_heading_stats(path, proj, np.array([0.0, math.pi / 4, math.pi / 2]))
    assert stats.count == 2 and stats.turn_count == 1
    assert stats.max_abs_deg == pytest.approx(0.0, abs=1e-9)
    assert stats.turn_mean_abs_deg > 1.0


def test_teach_trajectory_path_and_errors() -> None:
    teach = polyline_trajectory(u_turn_points(3.0, 0.3, 0.05))
    path = taught_path(teach)
    assert path.length_m == pytest.approx(6.0 + math.pi * 0.3, abs=0.01)
    assert not path.turn_on_spot.any()  # R = 0.3 m is a turn, not a turn on the spot
    with pytest.raises(ValueError):
        taught_path(np.zeros((5, 2)))
    with pytest.raises(ValueError):
        project(path, np.zeros(4))


def test_a_turn_on_the_spot_that_turns_back_is_flagged() -> None:
    """Drive 1 m, turn −45° and back +45° where the robot stands, drive on: the vertex keeps its
    heading, yet the robot turned 90° there, so its segments are turn-on-spot ones."""
    n_turn = 40
    x = np.concatenate((np.linspace(0, 1, 51), np.full(n_turn, 1.0), np.linspace(1.02, 2.0, 50)))
    y = np.zeros(x.size)
    half = n_turn // 2
    there_and_back = np.concatenate((np.linspace(0, -math.pi / 4, half), np.linspace(-math.pi / 4, 0, half)))
    yaw = np.concatenate((np.zeros(51), there_and_back, np.zeros(50)))
    path = taught_path(Trajectory(np.arange(x.size) * 0.05, x, y, yaw))
    flagged = np.flatnonzero(path.turn_on_spot)
    assert flagged.size > 0 and np.all(np.abs(path.s_m[flagged] - 1.0) <= 0.06 + 0.02 + 1e-9)


def jittery_turn_teach(seed: int = 4) -> Trajectory:
    """Wet-grass-like teach: 1 m along x, 90° on the spot while the centre jitters by ±5 mm
    (piling up ~0.4 m of arc length where the robot stands), 1 m along y; millimetre lateral
    jitter on the straight parts, the robot's own heading smooth."""
    rng = np.random.default_rng(seed)
    n_drive, n_turn = 200, 120
    x = np.concatenate((np.linspace(0, 1, n_drive), 1.0 + rng.uniform(-0.005, 0.005, n_turn),
                        1.0 + rng.uniform(-0.003, 0.003, n_drive)))
    y = np.concatenate((rng.uniform(-0.003, 0.003, n_drive), rng.uniform(-0.005, 0.005, n_turn),
                        np.linspace(0.03, 1.0, n_drive)))
    yaw = np.concatenate((np.zeros(n_drive), np.linspace(0, math.pi / 2, n_turn), np.full(n_drive, math.pi / 2)))
    return Trajectory(np.arange(x.size) * 0.05, x, y, yaw)


def test_a_turn_on_the_spot_with_jitter_is_flagged_and_headings_come_from_the_robot() -> None:
    path = taught_path(jittery_turn_teach())
    flagged = np.flatnonzero(path.turn_on_spot)
    corner = path.vertices_m[flagged]
    assert flagged.size > 0 and np.all(np.hypot(corner[:, 0] - 1.0, corner[:, 1]) < 0.1)  # at the corner only
    # 5 mm segments point anywhere; the taught heading there is the robot's, 0 then 90°
    for xy, yaw in (((0.5, 0.0), 0.0), ((1.0, 0.6), math.pi / 2)):
        proj = project(path, np.array([xy]), initial_s_m=None)
        _, e_psi, _ = path_heading_stats(path, proj, np.array([yaw]))
        assert abs(math.degrees(e_psi[0])) < 1.0


def test_a_robot_turning_in_place_near_a_taught_turn_is_on_it() -> None:
    """Slip makes the repeat turn 0.3 m before where the teach did: turning in place there, its
    e_ψ goes with the turn's; swinging its heading while driving there, it is counted."""
    path = taught_path(jittery_turn_teach())
    proj = project(path, np.array([[0.7, 0.0], [0.7, 0.0]]))
    assert not on_turn_on_spot(path, proj).any()  # outside the 0.15 m margin
    turning = on_turn_on_spot(path, proj, speed_mps=np.array([0.02, 0.3]), yaw_rate_radps=np.array([0.5, 0.5]))
    assert list(turning) == [True, False]
    # a skid-steer's centre circles its ICR while it turns in place: 0.12 m/s at 1 rad/s is a turn
    circling = on_turn_on_spot(path, proj, speed_mps=np.array([0.12, 0.12]), yaw_rate_radps=np.array([1.0, 0.2]))
    assert list(circling) == [True, False]
    far = project(path, np.array([[0.2, 0.0]]))  # 0.8 m before it: no turn within reach
    assert not on_turn_on_spot(path, far, speed_mps=np.array([0.0])).any()


def test_on_a_turn_the_heading_is_bounded_by_the_turns_sweep() -> None:
    """Turning 0° → 90° in place, any heading in between is fine; 150° is 60° of overshoot."""
    path = taught_path(jittery_turn_teach())
    proj = project(path, np.array([[1.0, 0.0]] * 4), initial_s_m=None)
    excess = turn_sweep_excess(path, proj, np.radians([45.0, 90.0, 150.0, -30.0]))
    assert np.degrees(excess) == pytest.approx([0.0, 0.0, 60.0, 30.0], abs=1.0)
    assert turn_sweep_excess(path, project(path, np.array([[0.3, 0.0]])), np.array([math.pi]))[0] == 0.0  # off turns
