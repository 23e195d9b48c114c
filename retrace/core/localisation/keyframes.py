"""Teach: when to save a keyframe (docs/visual-planner.md §3.2; Table 1's τ_s, τ_θ)."""

from __future__ import annotations

import math

from retrace.core.localisation.se2 import Pose, compose, inverse, relative


def keyframe_due(last_saved: Pose | None, pose: Pose, distance_m: float, angle_deg: float) -> bool:
    """True for the first keyframe, or once moved > distance_m or turned > angle_deg (strict, OR)."""
    if last_saved is None:
        return True
    delta = relative(last_saved, pose)
    return math.hypot(delta[0], delta[1]) > distance_m or abs(delta[2]) > math.radians(angle_deg)


def zeroed(zero: Pose, odom_pose: Pose) -> Pose:
    """Teach pose relative to the first odometry pose: Z⁻¹ ∘ o (docs/visual-planner.md §3.1)."""
    return compose(inverse(zero), odom_pose)
