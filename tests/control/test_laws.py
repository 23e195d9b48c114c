"""Control laws at their edges: limits and ramps, the baseline's published examples, bad input,
gain validation, bumpless reset."""

from __future__ import annotations

import math

import pytest

from retrace.core.control.baseline import BaselineParams, baseline_command, polar_errors, scale_velocity
from retrace.core.control.errors import TrackingReference, TrackingState
from retrace.core.control.law import BaselineLaw, SmcLaw, make_law, parse_gains
from retrace.core.control.limits import Command, CommandLimits, limit
from retrace.core.control.smc import SmcMemory, SmcParams, smc_step

LIMITS = CommandLimits.for_robot(0.35)
STILL = TrackingState(0.0, 0.0, 0.0, 0.0, 0.0)
AHEAD = TrackingReference(0.3, 0.1, 0.0, 0.35, 0.0)


def test_limit_clips_speed_and_ramps_within_acceleration() -> None:
    out = limit(Command(5.0, -9.0), Command(0.3, 0.0), LIMITS, 0.02)
    assert out == Command(pytest.approx(0.42), pytest.approx(-0.5))  # 0.35 + 20 % catch-up; 25 rad/s² × 0.02 s
    hard = CommandLimits.for_robot(0.35, catch_up_fraction=0.0)
    assert limit(Command(5.0, 0.0), Command(0.35, 0.0), hard, 0.02).vx_mps == pytest.approx(0.35)
    assert CommandLimits.for_robot(1.9).speed_limit_mps == pytest.approx(2.0)  # never above the Jackal's
    assert CommandLimits.for_robot(5.0).max_speed_mps == pytest.approx(2.0)
    for bad in (-0.1, 1.5, math.nan):
        with pytest.raises(ValueError, match="catch_up_fraction"):
            CommandLimits.for_robot(0.35, catch_up_fraction=bad).validate()
    out = limit(Command(0.1, 0.0), Command(0.3, 0.0), LIMITS, 0.001)
    assert out.vx_mps == pytest.approx(0.28)  # 20 m/s² × 1 ms
    assert limit(Command(math.nan, 1.0), Command(0.2, 0.0), LIMITS, 0.02) == Command(pytest.approx(0.0), 0.0)


def test_baseline_published_examples() -> None:
    rho, alpha, beta = polar_errors(0.0, 0.0, 0.0, 1.0, 0.2, 0.0)
    assert (rho, alpha, beta) == pytest.approx((1.019804, 0.197396, -0.197396), abs=1e-6)
    p = BaselineParams(v_max_mps=0.2, omega_min_radps=0.15, omega_max_radps=0.93)
    expected = {(0.5, 0.4, False): (0.2, 0.16), (0.05, 2.0, False): (0.02325, 0.93), (0.0, 0.3, False): (0, 0.15),
                (0.05, 0.1, True): (0.05, 0.1), (0.0, 2.0, True): (0, 0.15), (0.0, 0.05, True): (0, 0.15),
                (0.0, 0.5, True): (0, 0.5)}
    for (v, w, stop), want in expected.items():
        assert scale_velocity(v, w, stop, p) == pytest.approx(want, abs=1e-9), (v, w, stop)


def test_baseline_turns_on_the_spot_near_the_goal_and_stops_at_rest() -> None:
    p = BaselineParams()
    near = TrackingReference(0.02, 0.0, 0.5, 0.35, 0.0)
    v, w = baseline_command(STILL, near, p)
    assert v == 0.0 and w > 0
    at_rest = TrackingReference(0.02, 0.0, 0.1, 0.0, 0.0)
    assert baseline_command(STILL, at_rest, p) == (0.0, 0.0)


@pytest.mark.parametrize("bad", [math.nan, math.inf, -math.inf, 1e9])
@pytest.mark.parametrize("where", ["state", "reference"])
@pytest.mark.parametrize("kind", ["smc", "baseline"])
def test_bad_input_gives_zero_with_a_reason(kind: str, where: str, bad: float) -> None:
    law = make_law(kind, LIMITS)
    law.step(STILL, AHEAD, 0.02)
    state = TrackingState(bad, 0.0, 0.0, 0.0, 0.0) if where == "state" else STILL
    ref = TrackingReference(0.3, bad, 0.0, 0.35, 0.0) if where == "reference" else AHEAD
    out = law.step(state, ref, 0.02)
    assert out == Command(0.0, 0.0)
    assert where in law.last_problem
    good = law.step(STILL, AHEAD, 0.02)  # and it recovers on the next good input
    assert good.is_finite() and law.last_problem == ""


@pytest.mark.parametrize("dt", [0.0, -0.02, 3.0, math.nan])
def test_bad_time_step_gives_zero(dt: float) -> None:
    law = SmcLaw(LIMITS)
    assert law.step(STILL, AHEAD, dt) == Command(0.0, 0.0)
    assert "time step" in law.last_problem


def test_stop_reference_gives_zero() -> None:
    law = BaselineLaw(LIMITS)
    stop = TrackingReference(1.0, 0.0, 0.0, 0.35, 0.0, stop=True)
    assert law.step(STILL, stop, 0.02) == Command(0.0, 0.0)
    assert "stop" in law.last_problem


def test_smc_output_is_finite_at_its_former_singularity() -> None:
    """ε1 = x0 makes the printed eq. (10) denominator x̂0 − ε1 vanish; the coded one cannot."""
    p = SmcParams(control_point_m=0.0, ki1=0.0, ki2=0.0)
    for e1 in (p.x0_min_m, 0.0, p.x0_m, p.x0_max_m):
        ref = TrackingReference(e1, 0.05, 0.2, 0.35, 0.3, 0.1, 0.1)
        out, _ = smc_step(TrackingState(0, 0, 0, 0.3, 0.1), ref, p, SmcMemory(), 0.02)
        assert math.isfinite(out.vx_ref_mps) and math.isfinite(out.omega_ref_radps)


def test_reset_makes_the_next_command_continue_from_the_applied_one() -> None:
    for kind in ("smc", "baseline"):
        law = make_law(kind, LIMITS)
        applied = Command(0.3, -0.4)
        law.reset(applied)
        first = law.step(STILL, TrackingReference(0.0, 0.0, 3.0, 0.0, 0.0), 0.02)
        assert abs(first.vx_mps - applied.vx_mps) <= LIMITS.max_accel_mps2 * 0.02 + 1e-12
        assert abs(first.omega_radps - applied.omega_radps) <= LIMITS.max_yaw_accel_radps2 * 0.02 + 1e-12


def test_gain_changes_are_validated_and_atomic() -> None:
    law = SmcLaw(LIMITS)
    law.set_gains({"k1": 12.0, "lambda2": 2.0})
    assert law.gains()["k1"] == 12.0 and law.gains()["lambda2"] == 2.0
    law.set_gains({"c1": 0.3})
    assert law.params.c.c1 == 0.3
    before = law.gains()
    for bad in ({"k1": -1.0}, {"tau2": 0.0}, {"x0_m": 0.5}, {"k1": 3.0, "nonsense": 1.0}, {"c2": 0.0}):
        with pytest.raises(ValueError):
            law.set_gains(bad)
        assert law.gains() == before
    base = BaselineLaw(LIMITS)
    with pytest.raises(ValueError, match="stability"):
        base.set_gains({"k_beta": 1.0})
    with pytest.raises(ValueError):
        parse_gains({"k1": "nan"})
    with pytest.raises(ValueError):
        parse_gains({"k1": "fast"})
    with pytest.raises(ValueError):
        make_law("pid", LIMITS)


def test_smc_integrators_do_not_wind_up_against_the_speed_limit() -> None:
    """A reference that runs away at the speed limit (the robot can never catch up) must not wind
    σ1 up: with it at its bound the robot would drive on through the next stop."""
    from retrace.core.control.errors import TrackingReference, TrackingState
    from retrace.core.control.law import SmcLaw
    from retrace.core.control.limits import CommandLimits

    law = SmcLaw(CommandLimits.for_robot(0.35, catch_up_fraction=0.0))
    for k in range(1500):  # 30 s at 50 Hz, the reference 0.1 m ahead, both at 0.35 m/s
        x = 0.35 * 0.02 * k
        law.step(TrackingState(x, 0.0, 0.0, 0.35, 0.0), TrackingReference(x + 0.1, 0.0, 0.0, 0.35, 0.0, 0.0, 0.0),
                 0.02)
    assert law.last_command.vx_mps == 0.35  # saturated all along
    assert abs(law.memory.sigma1) < 0.05
    # the reference stops where it is: the robot is commanded to slow down at once
    command = law.step(TrackingState(x, 0.0, 0.0, 0.35, 0.0), TrackingReference(x + 0.1, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
                       0.02)
    assert command.vx_mps < 0.35


@pytest.mark.parametrize("catch_up", [0.0, 0.2])
def test_smc_catches_up_with_a_reference_cruising_at_the_commanded_maximum(catch_up: float) -> None:
    """A robot 0.3 m behind a reference that runs at the commanded maximum (as after a turn on the
    spot) makes the lag up only with catch-up headroom; capped at the maximum it stays behind."""
    law = SmcLaw(CommandLimits.for_robot(0.35, catch_up_fraction=catch_up))
    dt, x, vx = 0.02, -0.3, 0.35
    top = 0.0
    for k in range(750):  # 15 s at 50 Hz; the robot's velocity loop is a first-order lag of 0.1 s
        x_ref = 0.35 * dt * k
        command = law.step(TrackingState(x, 0.0, 0.0, vx, 0.0), TrackingReference(x_ref, 0.0, 0.0, 0.35, 0.0), dt)
        top = max(top, command.vx_mps)
        vx += (command.vx_mps - vx) * dt / 0.1
        x += vx * dt
    lag_m = x_ref - x
    assert top <= 0.35 * (1 + catch_up) + 1e-9
    if catch_up:
        assert lag_m < 0.02 and top > 0.36
    else:
        assert lag_m > 0.28


@pytest.mark.parametrize("heading_in_turns", [True, False])
def test_a_robot_standing_aside_a_turn_on_the_spot_still_turns_to_its_heading(heading_in_turns: bool) -> None:
    """The state an eval repeat on wet grass stalled in: the reference held at the end of a turn on
    the spot, the robot 9.2 cm to its side and 12.6° short. The control point's error from the
    offset cancels the one from the heading, and without decision 5 the SMC settles there."""
    law = SmcLaw(CommandLimits.for_robot(0.35), SmcParams(turn_in_place_heading=heading_in_turns))
    yaw_ref = math.radians(-150.0)
    ref = TrackingReference(0.0, 0.0, yaw_ref, 0.0, 0.0)
    yaw = yaw_ref + math.radians(12.6)
    c, s = math.cos(yaw), math.sin(yaw)
    x, y = -(0.024 * c - 0.092 * s), -(0.024 * s + 0.092 * c)  # 2.4 cm behind, 9.2 cm to the right
    vx = w = 0.0
    dt = 0.02
    for _ in range(1000):  # 20 s; first-order velocity loops of 0.1 s
        command = law.step(TrackingState(x, y, yaw, vx, w), ref, dt)
        vx += (command.vx_mps - vx) * dt / 0.1
        w += (command.omega_radps - w) * dt / 0.1
        x, y, yaw = x + vx * math.cos(yaw) * dt, y + vx * math.sin(yaw) * dt, yaw + w * dt
    heading_error_deg = abs(math.degrees(yaw - yaw_ref))
    if heading_in_turns:
        assert heading_error_deg < 0.5
    else:
        assert heading_error_deg > 5.0
