"""Per-run success (docs/metrics.md §6.1) and the Wilson interval of a success rate."""

from __future__ import annotations

import dataclasses
import math

from retrace.core.metrics.config import SuccessThresholds
from retrace.core.metrics.final import FinalErrors


@dataclasses.dataclass(frozen=True)
class SuccessVerdict:
    """The five criteria of §6.1 and their conjunction; ``reasons`` names the failed ones."""

    reached_goal: bool
    stayed_on_path: bool
    in_time: bool
    no_intervention: bool
    no_fault: bool
    reasons: tuple[str, ...]

    @property
    def success(self) -> bool:
        return not self.reasons


def judge_success(
    final: FinalErrors,
    max_cross_track_m: float,
    duration_s: float,
    nominal_duration_s: float,
    finished: bool = True,
    intervention: bool = False,
    collision: bool = False,
    fault: bool = False,
    thresholds: SuccessThresholds | None = None,
) -> SuccessVerdict:
    """Apply §6.1. ``finished`` is False when the window ended on the timeout.

    ``max_cross_track_m`` is max |d| after the optional L0 exclusion; ``nominal_duration_s`` the
    reference duration (or the teach duration when there is no reference). NaN values fail.
    """
    th = thresholds or SuccessThresholds()
    reached = final.position_m <= th.goal_radius_m and abs(final.heading_rad) <= th.goal_heading_rad
    on_path = max_cross_track_m <= th.max_cross_track_m
    in_time = finished and duration_s <= th.duration_factor * nominal_duration_s
    reasons = []
    if not reached:
        reasons.append(f"goal missed ({final.position_m:.3f} m, {final.heading_deg:.1f} deg)")
    if not on_path:
        reasons.append(f"left the path (max |d| {max_cross_track_m:.3f} m)")
    if not in_time:
        reasons.append(f"not in time ({duration_s:.1f} s of {th.duration_factor * nominal_duration_s:.1f} s allowed)")
    if intervention:
        reasons.append("intervention")
    if collision:
        reasons.append("collision")
    if fault:
        reasons.append("fault")
    return SuccessVerdict(reached, on_path, in_time, not (intervention or collision), not fault, tuple(reasons))


def wilson_interval(successes: int, runs: int, z: float = 1.96) -> tuple[float, float]:
    """Wilson score interval of successes/runs: (p̂ + z²/2n ± z·√(p̂(1−p̂)/n + z²/4n²)) / (1 + z²/n)."""
    if runs <= 0:
        return (float("nan"), float("nan"))
    if not 0 <= successes <= runs:
        raise ValueError(f"successes {successes} outside [0, {runs}]")
    p = successes / runs
    z2 = z * z
    centre = p + z2 / (2 * runs)
    half = z * math.sqrt(p * (1 - p) / runs + z2 / (4 * runs * runs))
    denominator = 1 + z2 / runs
    return (max(0.0, (centre - half) / denominator), min(1.0, (centre + half) / denominator))
