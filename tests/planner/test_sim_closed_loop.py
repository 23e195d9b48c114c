"""Closed loop in the simulator: teach by a scripted drive, repeat from a 0.3 m / 10° offset with
10 % odometry scale error; the planner's corrections must bring the robot back onto the path.

In process (no processes): retrace.sim renders the camera and moves the robot, the planner
core localises and publishes references, the paper's SMC (retrace.core.control) tracks them.
"""

from __future__ import annotations

import numpy as np
import pytest

from retrace.core.planner_config import PlannerConfig
from tests.planner.sim_scenario import Taught, repeat, teach


@pytest.fixture(scope="module")
def taught() -> Taught:
    return teach()


@pytest.mark.parametrize("odom_scale, side", [(1.1, +1.0), (0.9, -1.0)])
def test_repeat_converges_from_offset_with_corrupted_odometry(taught: Taught, odom_scale: float,
                                                              side: float) -> None:
    run = repeat(taught, PlannerConfig(), odom_scale=odom_scale, lateral_m=0.3 * side, yaw_deg=10.0 * side)
    n = len(run.cross_track_m)
    print(f"\nscale {odom_scale} side {side:+.0f}: cross-track start {run.cross_track_m[0]:.3f} "
          f"max {run.cross_track_m.max():.3f} last quarter {run.cross_track_m[3 * n // 4:].mean():.3f} "
          f"end {run.cross_track_m[-1]:.3f} m; along-path error end {run.along_error_m[-1]:+.3f} m; "
          f"Σ heading corrections first 3 s {run.heading_corrections[:90].sum():+.4f} rad, "
          f"Σ along-path corrections {run.along_corrections.sum():+.3f} m")
    assert run.final_state == "finished"
    assert run.cross_track_m[0] == pytest.approx(0.3, abs=0.02)
    assert run.cross_track_m[3 * n // 4:].mean() < 0.12 and run.cross_track_m[-1] < 0.1
    # Heading: left of the path and yawed left (side +1) → rotate the path clockwise (rc < 0), and
    # the mirror image the other way. Flipping the sign of K_θ fails this and the convergence above.
    assert np.sign(run.heading_corrections[:90].sum()) == -side
    # Along-path: odometry over-reading (×1.1) makes the belief run ahead, so the images pull it
    # back (negative corrections); under-reading (×0.9) the other way.
    assert np.sign(run.along_corrections.sum()) == (-1.0 if odom_scale > 1 else 1.0)
    assert abs(run.along_error_m[-1]) < 0.5 * 0.1 * 9.0  # better than half the odometry scale error


def test_the_offset_filter_moves_the_belief_towards_a_sideways_start_and_converges(taught: Taught) -> None:
    """Started 0.3 m left of the path (and 10° left), the robot's belief starts on the path: the
    filter must move it left first (a wrong sign drives away) and the robot must still converge."""
    run = repeat(taught, PlannerConfig().replace(offset_filter=True), odom_scale=1.1, lateral_m=0.3, yaw_deg=10.0)
    n = len(run.cross_track_m)
    print(f"\noffset filter: cross-track last quarter {run.cross_track_m[3 * n // 4:].mean():.3f} "
          f"end {run.cross_track_m[-1]:.3f} m; Σ lateral corrections first 3 s "
          f"{run.lateral_corrections[:90].sum():+.3f} m")
    assert run.final_state == "finished"
    assert run.lateral_corrections[:90].sum() > 0.02
    assert run.cross_track_m[3 * n // 4:].mean() < 0.12 and run.cross_track_m[-1] < 0.1


def test_the_near_band_sees_a_sideways_offset_at_once(taught: Taught) -> None:
    """Started 0.3 m left of the path and parallel to it: the ground just ahead shifts several
    times as much as the whole view, so with the near band the belief moves left sooner than the
    offset filter alone moves it, and the robot is back on the path sooner."""
    config = PlannerConfig().replace(offset_filter=True)
    alone = repeat(taught, config, odom_scale=1.0, lateral_m=0.3, yaw_deg=0.0)
    both = repeat(taught, config.replace(near_band_rows=14), odom_scale=1.0, lateral_m=0.3, yaw_deg=0.0)
    first_3s = 45  # frames at 15 Hz
    print(f"\nlateral corrections in 3 s: {alone.lateral_corrections[:first_3s].sum():+.3f} m alone, "
          f"{both.lateral_corrections[:first_3s].sum():+.3f} m with the near band; mean cross-track "
          f"{alone.cross_track_m.mean():.3f} / {both.cross_track_m.mean():.3f} m")
    assert both.final_state == "finished"
    assert both.lateral_corrections[:first_3s].sum() > 2 * max(alone.lateral_corrections[:first_3s].sum(), 0.01)
    assert both.cross_track_m.mean() < alone.cross_track_m.mean()


def test_repeat_started_mid_route_localises_globally_and_finishes(taught: Taught) -> None:
    start_sample = len(taught.truth) // 2  # half-way along the taught drive
    run = repeat(taught, PlannerConfig(), odom_scale=1.0, lateral_m=0.0, yaw_deg=0.0, duration_s=25.0,
                 start_sample=start_sample)
    print(f"\nmid-route start: keyframe {run.start_keyframe_truth} nearest, planner started on segment "
          f"{run.start_segment}; cross-track max {run.cross_track_m.max():.3f} m")
    assert abs(run.start_segment - run.start_keyframe_truth) <= 1
    assert run.final_state == "finished" and run.cross_track_m.max() < 0.15
