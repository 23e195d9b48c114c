"""The baseline: Dall'Osto et al.'s drive-to-pose controller with its published gains and
velocity scaling (QVPR/teach-repeat ``nodes/drive_to_pose_controller.py``, as documented in the
planner docs/visual-planner.md §8–9), for side-by-side comparison with the SMC.

Faithful to the public node: polar errors (ρ, α, β), turn on the spot inside r_turn, the
velocity scaling that drives at v_max on non-stopping goals, no reversing. Its goal is the
reference pose moved ``lookahead_m`` ahead along the reference heading. Default 0: retrace's
planner publishes the pose to be at *now*, whereas Dall'Osto's goal publisher adds its own
lookahead (ĝ ∘ Trans(L), L = 0.39 m on the Jackal); with L > 0 the robot leads a time-parameterised
reference by up to L (measured: every sweep run ends ≈ 0.4 m off), so L belongs to the planner.
The node's "goal behind → turn on the spot" test is written with ``and`` and can never fire; it is
left out (same behaviour).
"""

from __future__ import annotations

import dataclasses
import math

from retrace.core.angles import wrap_angle
from retrace.core.control.errors import TrackingReference, TrackingState

#: A reference slower than this in both speeds is a stopping goal (Dall'Osto's stop_at_goal).
AT_REST_MPS = 1e-3


@dataclasses.dataclass(frozen=True)
class BaselineParams:
    """Gains and scaling of the public node; Jackal launch values where they differ."""

    k_rho: float = 0.5  # ~gain_distance
    k_alpha: float = 5.0  # ~gain_turn_to_point
    k_beta: float = -3.0  # ~gain_turn_to_heading
    k_theta: float = 7.0  # ~gain_turn_on_spot
    v_max_mps: float = 0.35  # ~max_v, Jackal launch
    omega_min_radps: float = 0.15  # ~min_omega
    omega_max_radps: float = 0.93  # ~max_omega
    r_turn_m: float = 0.06  # Δg·turning ratio = 0.3·0.2, Jackal launch
    lookahead_m: float = 0.0  # see module doc; the Jackal launch's L is 0.39 m
    goal_theta_tolerance_rad: float = math.radians(15.0)  # Jackal launch

    TUNABLE = ("k_rho", "k_alpha", "k_beta", "k_theta", "v_max_mps", "omega_min_radps",
               "omega_max_radps", "r_turn_m", "lookahead_m", "goal_theta_tolerance_rad")

    def validate(self) -> None:
        """Raise ValueError if a value is not finite or breaks the law's stability conditions."""
        for name in self.TUNABLE:
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"{name}={getattr(self, name)} is not finite")
        if not (self.k_rho > 0 and self.k_beta < 0 and self.k_alpha - self.k_rho > 0 and self.k_theta > 0):
            raise ValueError("need k_rho > 0, k_beta < 0, k_alpha − k_rho > 0, k_theta > 0 (stability)")
        if not (self.v_max_mps > 0 and 0 <= self.omega_min_radps < self.omega_max_radps):
            raise ValueError("need v_max_mps > 0 and 0 ≤ omega_min_radps < omega_max_radps")
        if self.r_turn_m < 0 or self.lookahead_m < 0 or self.goal_theta_tolerance_rad <= 0:
            raise ValueError("r_turn_m, lookahead_m must be ≥ 0 and goal_theta_tolerance_rad > 0")

    def updated(self, changes: dict[str, float]) -> BaselineParams:
        """A validated copy with ``changes`` applied; ValueError for unknown names or bad values."""
        unknown = sorted(set(changes) - set(self.TUNABLE))
        if unknown:
            raise ValueError(f"unknown baseline gain(s) {unknown}; known: {', '.join(self.TUNABLE)}")
        new = dataclasses.replace(self, **{k: float(v) for k, v in changes.items()})
        new.validate()
        return new

    def as_dict(self) -> dict[str, float]:
        """Every tunable value by name."""
        return {name: float(getattr(self, name)) for name in self.TUNABLE}


def polar_errors(x_m: float, y_m: float, yaw_rad: float, goal_x_m: float, goal_y_m: float,
                 goal_yaw_rad: float) -> tuple[float, float, float]:
    """(ρ, α, β): distance to the goal, its bearing from the heading, goal heading from the bearing."""
    dx, dy = goal_x_m - x_m, goal_y_m - y_m
    rho = math.hypot(dx, dy)
    alpha = wrap_angle(math.atan2(dy, dx) - yaw_rad)
    beta = wrap_angle(goal_yaw_rad - yaw_rad - alpha)
    return rho, alpha, beta


def scale_velocity(v: float, omega: float, stop: bool, p: BaselineParams) -> tuple[float, float]:
    """The node's velocity scaling: v_max on non-stopping goals keeping ω/v, ω_min on the spot."""
    if (not stop) or abs(v) > p.v_max_mps or abs(omega) > p.omega_max_radps:
        if omega == 0:
            return p.v_max_mps, 0.0
        if v == 0:
            return 0.0, math.copysign(p.omega_min_radps, omega)
        curvature = abs(omega / v)
        if curvature > p.omega_max_radps / p.v_max_mps:
            return p.omega_max_radps / curvature, math.copysign(p.omega_max_radps, omega)
        return p.v_max_mps, math.copysign(p.v_max_mps * curvature, omega)
    if v == 0 and abs(omega) < p.omega_min_radps:
        return 0.0, math.copysign(p.omega_min_radps, omega)
    return v, omega


def baseline_command(state: TrackingState, ref: TrackingReference, p: BaselineParams) -> tuple[float, float]:
    """(v, ω) of the drive-to-pose law towards the lookahead goal of ``ref``."""
    stop = abs(ref.vx_mps) < AT_REST_MPS and abs(ref.omega_radps) < AT_REST_MPS
    lookahead = 0.0 if stop else p.lookahead_m
    gx = ref.x_m + lookahead * math.cos(ref.yaw_rad)
    gy = ref.y_m + lookahead * math.sin(ref.yaw_rad)
    rho, alpha, beta = polar_errors(state.x_m, state.y_m, state.yaw_rad, gx, gy, ref.yaw_rad)
    heading_error = ref.yaw_rad - state.yaw_rad  # unwrapped in the node's stop test (reproduced)
    if stop and rho < p.r_turn_m and abs(heading_error) < p.goal_theta_tolerance_rad:
        return 0.0, 0.0
    if rho < p.r_turn_m:
        v, omega = 0.0, p.k_theta * wrap_angle(heading_error)
    else:
        v, omega = p.k_rho * rho, p.k_alpha * alpha + p.k_beta * beta
    return scale_velocity(v, omega, stop, p)
