"""Every default of the evaluation (docs/metrics.md), in one place, so a table can state them."""

from __future__ import annotations

import dataclasses
import math

from retrace.core.ssmr import JACKAL_LIMITS


@dataclasses.dataclass(frozen=True)
class SuccessThresholds:
    """Per-run success criteria of docs/metrics.md §6.1."""

    #: Criterion 1: final position error to the last teach keyframe.
    goal_radius_m: float = 0.3
    #: Criterion 1: final heading error (the Jackal launch's goal heading tolerance).
    goal_heading_rad: float = math.radians(15.0)
    #: Criterion 2: max cross-track |d| after the optional L0 exclusion.
    max_cross_track_m: float = 0.5
    #: Criterion 3: t_end − t_start ≤ factor × the reference (or teach) duration.
    duration_factor: float = 2.0


@dataclasses.dataclass(frozen=True)
class MetricsConfig:
    """Defaults of docs/metrics.md §1–§7; report them with the results."""

    # §1 resampling of the repeat ground truth.
    resample_rate_hz: float = 20.0
    # §1.1 evaluation window.
    #: A command counts as motion when |v| or |ω| exceeds this.
    command_motion_threshold: float = 1e-6
    stationary_speed_mps: float = 0.01
    stationary_yaw_rate_radps: float = 0.01
    stationary_duration_s: float = 1.0
    #: The stationary rule applies only after this fraction of the path length is covered.
    stationary_after_path_fraction: float = 0.9
    #: Optional exclusion of the first metres of travel (runs started off-path).
    exclude_first_m: float = 0.5
    # §3.1 monotone projection window around the previous arc length.
    window_back_m: float = 0.5
    window_forward_m: float = 2.0
    #: Where the first sample's search is centred: None = a global search (docs/metrics.md §3.1);
    #: 0.0 suits runs known to start at the route's start near another leg of the route.
    initial_arc_length_m: float | None = None
    # §3.3 turn-on-spot parts of the taught path (segment headings undefined there):
    #: a vertex is on a turn on the spot when the teach heading changes by more than
    #: ``turn_on_spot_heading_change_rad`` within ±``turn_on_spot_radius_m`` of arc length.
    turn_on_spot_radius_m: float = 0.06
    turn_on_spot_heading_change_rad: float = math.radians(45.0)
    #: A repeat turns on the spot a few cm from where the teach did, so samples matched within
    #: this arc length of a turn-on-spot segment have their e_ψ reported with the turn's.
    turn_on_spot_margin_m: float = 0.15
    #: A robot turning in place (slower than this, or about a point nearer than the radius)
    #: within ``turn_in_place_reach_m`` of a taught turn on the spot is making that turn, a
    #: little early or late (slip): its e_ψ goes with the turn's too. A robot swinging its
    #: heading while it drives is still counted.
    turn_in_place_speed_mps: float = 0.1
    turn_in_place_radius_m: float = 0.15  # or turning about a point this near
    turn_in_place_reach_m: float = 0.5
    # §4 keyframe assignment (QVPR/teach-repeat ground_truth_post_processing.py).
    keyframe_window_fraction: float = 0.2
    keyframe_heading_gate_rad: float = math.radians(30.0)
    keyframe_penalty_cost: float = 1e7
    #: Teach keyframes after a GT jump of at least this (SLAM relocalisation) are excluded.
    keyframe_gt_jump_m: float = 0.5
    # §6.1 success.
    success: SuccessThresholds = dataclasses.field(default_factory=SuccessThresholds)
    #: z of the Wilson interval (95 %).
    wilson_z: float = 1.96
    # §6.2 stability.
    max_path_heading_error_rad: float = math.radians(45.0)
    settling_tolerance_m: float = 0.1
    settling_hold_m: float = 2.0
    max_backtrack_m: float = 0.2
    min_progress_fraction: float = 0.95
    # Command activity: only |ω| above this counts for sign changes; saturation limits.
    chatter_yaw_rate_threshold_radps: float = 0.05
    command_max_speed_mps: float = JACKAL_LIMITS.max_speed_mps
    command_max_yaw_rate_radps: float = JACKAL_LIMITS.max_yaw_rate_radps
    #: A command is "at a limit" within this relative margin of it.
    saturation_relative_margin: float = 1e-3
