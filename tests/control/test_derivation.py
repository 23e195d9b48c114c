"""The SMC's derivation as coded: ε dynamics (eq. 5) and ṡ = φ + B·u (eqs. 7–8) against numerical
differentiation of the model (eqs. 1–2) at random states."""

from __future__ import annotations

import math
import random

import pytest

from retrace.core import ssmr
from retrace.core.control.errors import TrackingReference, TrackingState, body_errors
from retrace.core.control.smc import NOMINAL_C, phi_terms, sliding_surfaces

H_S = 1e-5


def _random_setup(rng: random.Random):
    x0 = rng.uniform(-0.3, 0.3)
    robot = ssmr.State(rng.uniform(-2, 2), rng.uniform(-2, 2), rng.uniform(-math.pi, math.pi),
                       rng.uniform(-1, 1), rng.uniform(-2, 2))
    desired = ssmr.State(robot.x_m + rng.uniform(-0.5, 0.5), robot.y_m + rng.uniform(-0.5, 0.5),
                         robot.yaw_rad + rng.uniform(-1, 1), rng.uniform(-1, 1), rng.uniform(-2, 2))
    u = (rng.uniform(-1, 1), rng.uniform(-2, 2))  # (vx_r, ω_r) applied to the robot
    u_desired = (rng.uniform(-1, 1), rng.uniform(-2, 2))  # what drives the desired trajectory
    return x0, robot, desired, u, u_desired


def _as_inputs(robot: ssmr.State, desired: ssmr.State, u_desired, x0: float, c):
    ad, alpha_d = ssmr.dynamics(desired.vx_mps, desired.omega_radps, *u_desired, c)
    state = TrackingState(robot.x_m, robot.y_m, robot.yaw_rad, robot.vx_mps, robot.omega_radps)
    ref = TrackingReference(desired.x_m, desired.y_m, desired.yaw_rad, desired.vx_mps, desired.omega_radps,
                            ad, alpha_d)
    return state, ref


@pytest.mark.parametrize("seed", range(25))
def test_error_dynamics_and_surface_derivatives_match_the_model(seed: int) -> None:
    rng = random.Random(seed)
    c = NOMINAL_C.scaled(tuple(rng.uniform(0.75, 1.25) for _ in range(6)))
    lam1, lam2 = rng.uniform(0.5, 3), rng.uniform(0.5, 3)
    x0, robot, desired, u, u_desired = _random_setup(rng)

    def at(h: float):
        # the robot and the desired trajectory both move by eqs. (1)-(2) for a time h (h < 0: back)
        r = ssmr.step_rk4(robot, *u, c, x0, h) if h else robot
        d = ssmr.step_rk4(desired, *u_desired, c, x0, h) if h else desired
        state, ref = _as_inputs(r, d, u_desired, x0, c)
        err = body_errors(state, ref, x0)
        return err, sliding_surfaces(err, lam1, lam2), state, ref

    err0, _, state0, ref0 = at(0.0)
    err_p, s_p, _, _ = at(H_S)
    err_m, s_m, _, _ = at(-H_S)

    # eq. (5): ε̇ as coded vs the numerical derivative of eq. (4) along eqs. (1)-(2)
    for got, plus, minus in ((err0.e1_dot_mps, err_p.e1_m, err_m.e1_m),
                             (err0.e2_dot_mps, err_p.e2_m, err_m.e2_m),
                             (err0.e3_dot_radps, err_p.e3_rad, err_m.e3_rad)):
        assert got == pytest.approx((plus - minus) / (2 * H_S), rel=1e-5, abs=1e-6)

    # eqs. (7)-(8): ṡ1 = φ1 + ε2·ω_r/c2 − vx_r/c1, ṡ2 = φ2 + (x0 − ε1)·ω_r/c2
    phi1, phi2 = phi_terms(err0, state0, ref0, c, x0, lam1, lam2)
    vx_r, w_r = u
    s1_dot = phi1 + err0.e2_m * w_r / c.c2 - vx_r / c.c1
    s2_dot = phi2 + (x0 - err0.e1_m) * w_r / c.c2
    assert s1_dot == pytest.approx((s_p[0] - s_m[0]) / (2 * H_S), rel=1e-4, abs=1e-5)
    assert s2_dot == pytest.approx((s_p[1] - s_m[1]) / (2 * H_S), rel=1e-4, abs=1e-5)
