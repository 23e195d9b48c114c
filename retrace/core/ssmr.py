"""Skid-steer mobile robot (SSMR) model of the paper: kinematics eq. (1), dynamics eq. (2).

Sign convention (paper eq. 1, docs/ssmr-model-and-sim.md §2): x0 is the ICR's longitudinal
coordinate in the body frame, forward positive, and

    ẋ = vx·cos θ + x0·ω·sin θ,   ẏ = vx·sin θ − x0·ω·cos θ,   θ̇ = ω.

With x0 > 0 and a CCW turn on the spot the reference point swings to the right (ẏ < 0 at θ = 0).
Dynamics (eq. 2), with (vx_r, ω_r) the references given to the robot's velocity loop:

    v̇x = (c3/c1)·ω² − (c4/c1)·vx + vx_r/c1,   ω̇ = −(c5/c2)·vx·ω − (c6/c2)·ω + ω_r/c2.

Pure functions on floats and small dataclasses; no clock, no randomness.
"""

from __future__ import annotations

import dataclasses
import math


@dataclasses.dataclass(frozen=True)
class DynamicParams:
    """c1…c6 of eq. (2). Defaults: the P3-DX-with-laser set (docs/ssmr-model-and-sim.md §4, §11)."""

    c1: float = 0.2604
    c2: float = 0.2509
    c3: float = -0.0005
    c4: float = 0.9965
    c5: float = 0.0026
    c6: float = 1.0768

    def scaled(self, factors: tuple[float, float, float, float, float, float]) -> DynamicParams:
        """Each c_i multiplied by its factor (for ±25 % uncertainty sweeps)."""
        return DynamicParams(*(c * f for c, f in zip(self.as_tuple(), factors, strict=True)))

    def as_tuple(self) -> tuple[float, float, float, float, float, float]:
        """(c1, c2, c3, c4, c5, c6)."""
        return (self.c1, self.c2, self.c3, self.c4, self.c5, self.c6)


#: The simulator's "true" plant (a modelling choice, not a Jackal identification; §4).
PLANT_PARAMS = DynamicParams()
#: Nominal ICR offset of the paper's Table 1 and the plant's default, metres.
NOMINAL_X0_M = 0.05


@dataclasses.dataclass(frozen=True)
class Limits:
    """The Jackal's command limits (jackal_control control.yaml; docs/ssmr-model-and-sim.md §6)."""

    max_speed_mps: float = 2.0
    max_yaw_rate_radps: float = 4.0
    max_accel_mps2: float = 20.0
    max_yaw_accel_radps2: float = 25.0


JACKAL_LIMITS = Limits()


@dataclasses.dataclass(frozen=True)
class State:
    """Pose of the reference point (world frame) and body velocities."""

    x_m: float = 0.0
    y_m: float = 0.0
    yaw_rad: float = 0.0
    vx_mps: float = 0.0
    omega_radps: float = 0.0


def kinematics(yaw_rad: float, vx_mps: float, omega_radps: float, x0_m: float) -> tuple[float, float, float]:
    """Eq. (1): (ẋ, ẏ, θ̇) from heading, body velocities and the ICR offset x0."""
    c, s = math.cos(yaw_rad), math.sin(yaw_rad)
    return (vx_mps * c + x0_m * omega_radps * s, vx_mps * s - x0_m * omega_radps * c, omega_radps)


def dynamics(
    vx_mps: float, omega_radps: float, vx_ref_mps: float, omega_ref_radps: float, params: DynamicParams
) -> tuple[float, float]:
    """Eq. (2): (v̇x, ω̇) for the velocity references (vx_r, ω_r)."""
    p = params
    vx_dot = (p.c3 / p.c1) * omega_radps**2 - (p.c4 / p.c1) * vx_mps + vx_ref_mps / p.c1
    omega_dot = -(p.c5 / p.c2) * vx_mps * omega_radps - (p.c6 / p.c2) * omega_radps + omega_ref_radps / p.c2
    return vx_dot, omega_dot


def derivative(state: State, vx_ref_mps: float, omega_ref_radps: float, params: DynamicParams, x0_m: float) -> State:
    """Time derivative of the full state under eqs. (1)–(2), as a State of rates."""
    dx, dy, dyaw = kinematics(state.yaw_rad, state.vx_mps, state.omega_radps, x0_m)
    dvx, domega = dynamics(state.vx_mps, state.omega_radps, vx_ref_mps, omega_ref_radps, params)
    return State(dx, dy, dyaw, dvx, domega)


def _axpy(a: float, d: State, s: State) -> State:
    return State(s.x_m + a * d.x_m, s.y_m + a * d.y_m, s.yaw_rad + a * d.yaw_rad,
                 s.vx_mps + a * d.vx_mps, s.omega_radps + a * d.omega_radps)


def step_rk4(
    state: State, vx_ref_mps: float, omega_ref_radps: float, params: DynamicParams, x0_m: float, dt_s: float
) -> State:
    """One RK4 step of eqs. (1)–(2) with the references held constant over ``dt_s``."""
    k1 = derivative(state, vx_ref_mps, omega_ref_radps, params, x0_m)
    k2 = derivative(_axpy(dt_s / 2, k1, state), vx_ref_mps, omega_ref_radps, params, x0_m)
    k3 = derivative(_axpy(dt_s / 2, k2, state), vx_ref_mps, omega_ref_radps, params, x0_m)
    k4 = derivative(_axpy(dt_s, k3, state), vx_ref_mps, omega_ref_radps, params, x0_m)
    return State(
        state.x_m + dt_s / 6 * (k1.x_m + 2 * k2.x_m + 2 * k3.x_m + k4.x_m),
        state.y_m + dt_s / 6 * (k1.y_m + 2 * k2.y_m + 2 * k3.y_m + k4.y_m),
        state.yaw_rad + dt_s / 6 * (k1.yaw_rad + 2 * k2.yaw_rad + 2 * k3.yaw_rad + k4.yaw_rad),
        state.vx_mps + dt_s / 6 * (k1.vx_mps + 2 * k2.vx_mps + 2 * k3.vx_mps + k4.vx_mps),
        state.omega_radps + dt_s / 6 * (k1.omega_radps + 2 * k2.omega_radps + 2 * k3.omega_radps + k4.omega_radps),
    )


def steady_state_reference(vx_mps: float, omega_radps: float, params: DynamicParams) -> tuple[float, float]:
    """The (vx_r, ω_r) that hold (vx, ω) constant under eq. (2): the plant's inverse at rest."""
    p = params
    return (p.c4 * vx_mps - p.c3 * omega_radps**2, p.c5 * vx_mps * omega_radps + p.c6 * omega_radps)
