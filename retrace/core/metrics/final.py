"""Final pose error at t_end against the last teach keyframe (docs/metrics.md §5)."""

from __future__ import annotations

import dataclasses
import math

from retrace.core.angles import wrap_angle


@dataclasses.dataclass(frozen=True)
class FinalErrors:
    """End pose minus the last keyframe's pose: norm, keyframe-frame, world and heading parts."""

    position_m: float
    #: Components in the last keyframe's frame: > 0 beyond the goal / left of it.
    along_m: float
    lateral_m: float
    #: World-frame components, as Dall'Osto et al.'s route_test_results.py reports them.
    dx_m: float
    dy_m: float
    heading_rad: float

    @property
    def heading_deg(self) -> float:
        return math.degrees(self.heading_rad)


def final_errors(end_pose: tuple[float, float, float], goal_pose: tuple[float, float, float]) -> FinalErrors:
    """Errors of (x, y, yaw) at t_end against the goal keyframe's GT (x, y, yaw)."""
    x, y, yaw = (float(v) for v in end_pose)
    gx, gy, gyaw = (float(v) for v in goal_pose)
    dx, dy = x - gx, y - gy
    c, s = math.cos(gyaw), math.sin(gyaw)
    return FinalErrors(
        position_m=math.hypot(dx, dy),
        along_m=c * dx + s * dy,
        lateral_m=-s * dx + c * dy,
        dx_m=dx,
        dy_m=dy,
        heading_rad=float(wrap_angle(yaw - gyaw)),
    )
