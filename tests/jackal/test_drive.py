"""Command gate (freshness, watchdog on two clocks), limits and inverse kinematics (docs/jackal-rosserial.md §7.1)."""

from __future__ import annotations

import math

import pytest

from retrace import messages
from retrace.jackal.drive import CommandGate, TwistLimiter, wheel_targets


def cmd(seq: int, vx: float = 0.5, omega: float = 0.0, source: str = "smc") -> messages.VelocityCommand:
    return messages.VelocityCommand(seq, 0, "", vx, omega, source)


@pytest.mark.parametrize("vx,omega,left,right", [
    (1.0, 0.0, 10.204, 10.204), (0.5, 0.0, 5.102, 5.102), (2.0, 0.0, 20.408, 20.408),
    (0.0, 4.0, -11.498, 11.498),
])
def test_inverse_kinematics_matches_the_reference_examples(vx, omega, left, right) -> None:
    assert wheel_targets(vx, omega) == pytest.approx((left, right), abs=1e-3)


def test_deadband_and_non_finite() -> None:
    assert wheel_targets(0.0005, 0.0) == (0.0, 0.0)
    assert wheel_targets(math.nan, 0.0) == (0.0, 0.0)
    assert wheel_targets(0.0, math.inf) == (0.0, 0.0)


def test_gate_rejects_duplicates_and_stale_seq_per_source() -> None:
    gate = CommandGate(0.25)
    assert gate.offer(cmd(5), 0.0, 0.0) is None
    assert gate.offer(cmd(5), 0.01, 0.01) is not None  # duplicate
    assert gate.offer(cmd(4), 0.02, 0.02) is not None  # replayed
    assert gate.offer(cmd(2, source="pid"), 0.03, 0.03) is None  # another source has its own seq
    assert gate.offer(cmd(6), 0.04, 0.04) is None


def test_gate_accepts_a_restarted_source() -> None:
    gate = CommandGate(0.25)
    assert gate.offer(cmd(100), 0.0, 0.0) is None
    assert gate.offer(cmd(1), 0.02, 0.02) is None  # back to 1: the publisher restarted
    assert gate.offer(cmd(1), 0.04, 0.04) is not None  # but 1 again is a duplicate
    assert gate.offer(cmd(50), 0.06, 0.06) is None
    assert gate.offer(cmd(7), 0.10, 0.10) is not None
    assert gate.offer(cmd(7), 0.40, 0.40) is None  # quiet ≥ 0.25 s: a restart, taken afresh


def test_gate_refuses_non_finite_even_if_built_unchecked() -> None:
    gate = CommandGate(0.25)
    bad = messages.VelocityCommand.__new__(messages.VelocityCommand)
    object.__setattr__(bad, "seq", 1)
    object.__setattr__(bad, "vx_mps", math.nan)
    object.__setattr__(bad, "omega_radps", 0.0)
    object.__setattr__(bad, "source", "x")
    assert gate.offer(bad, 0.0, 0.0) is not None
    assert gate.output(0.0, 0.0).tripped


def test_watchdog_on_either_clock() -> None:
    gate = CommandGate(0.25, check_period_s=0.01)
    assert gate.output(0.0, 0.0).tripped  # nothing yet
    gate.offer(cmd(1, 0.7), 10.0, 100.0)
    out = gate.output(10.1, 100.1)
    assert not out.tripped and out.vx_mps == 0.7
    assert gate.output(10.245, 100.1).tripped  # process (sim) clock ran out first (0.25 − 0.01)
    assert gate.output(10.1, 100.245).tripped  # sim clock stopped: the wall clock still trips
    assert not gate.output(10.2, 100.2).tripped


def test_limiter_applies_acceleration_then_speed_limits() -> None:
    lim = TwistLimiter()
    v, w = lim.step(2.0, 4.0, 0.02)
    assert v == pytest.approx(0.4) and w == pytest.approx(0.5)  # 20 m/s², 25 rad/s²
    for _ in range(20):
        v, w = lim.step(5.0, -9.0, 0.02)
    assert v == 2.0 and w == -4.0  # speed limits
    v, w = lim.step(0.0, 0.0, 10.0)  # a stalled loop cannot license a jump
    assert v == pytest.approx(2.0 - 20.0 * 0.05)
    lim.reset()
    assert lim.step(math.nan, 1.0, 0.02) == (0.0, 0.0)
