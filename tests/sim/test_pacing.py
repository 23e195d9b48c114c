"""Lockstep's rule: when may the simulator step, given what its participants reported."""

from __future__ import annotations

from retrace import messages
from retrace.sim.pacing import SIMULATOR, LagMeter, Lockstep

MS = 1_000_000


def pace(name: str, **fields) -> messages.Pace:
    return messages.Pace(0, 0, "", name, **fields)


def stepping(lock: Lockstep, t_ms: float, wall_s: float = 0.0) -> bool:
    return lock.verdict(round(t_ms * MS), wall_s).go


def test_it_waits_for_everyone_at_the_start_and_for_no_one_else() -> None:
    lock = Lockstep(("camera", "jackal_driver"))
    assert lock.missing() == ["camera", "jackal_driver"]
    lock.on_pace(pace("stranger", hold_ns=0))  # not waited for
    lock.on_pace(pace("camera"))
    assert lock.missing() == ["jackal_driver"]
    lock.on_pace(pace("jackal_driver", upstream=SIMULATOR))
    assert lock.missing() == [] and stepping(lock, 1000)


def test_a_hold_stops_the_clock_at_the_held_time() -> None:
    lock = Lockstep(("camera",))
    lock.on_pace(pace("camera", hold_ns=1100 * MS))
    assert stepping(lock, 1100) and not stepping(lock, 1105)
    verdict = lock.verdict(1105 * MS, 0.0)
    assert verdict.holder == "camera" and "holds at 1.100" in verdict.reason
    lock.on_pace(pace("camera", hold_ns=1200 * MS, sent_key="camera/image", sent_ns=1100 * MS))
    assert stepping(lock, 1105)


def test_an_input_sent_must_be_handled_within_the_consumers_window() -> None:
    lock = Lockstep(("camera", "planner"))
    lock.on_pace(pace("camera", sent_key="camera/image", sent_ns=1100 * MS))
    lock.on_pace(pace("planner", upstream="camera/image", window_ns=100 * MS))
    assert stepping(lock, 1200) and not stepping(lock, 1205)
    lock.on_pace(pace("planner", upstream="camera/image", window_ns=100 * MS, handled_ns=1100 * MS))
    assert stepping(lock, 1205)


def test_the_driver_must_answer_each_odometry_message_before_the_next_step() -> None:
    lock = Lockstep(("jackal_driver",))
    lock.on_pace(pace("jackal_driver", upstream=SIMULATOR))
    lock.sim_sent_ns = 1020 * MS
    assert stepping(lock, 1020) and not stepping(lock, 1025)
    lock.on_pace(pace("jackal_driver", upstream=SIMULATOR, handled_ns=1020 * MS))
    assert stepping(lock, 1025)


def test_a_participant_that_holds_too_long_is_skipped_until_it_reports_again() -> None:
    lock = Lockstep(("jackal_driver",), timeout_s=5.0)
    lock.on_pace(pace("jackal_driver", upstream=SIMULATOR))
    lock.sim_sent_ns = 1020 * MS
    assert not stepping(lock, 1025, wall_s=100.0)
    assert not stepping(lock, 1025, wall_s=104.9)
    assert stepping(lock, 1025, wall_s=105.1)  # gave up on it
    assert lock.timeouts and "jackal_driver" in lock.timeouts[0]
    lock.sim_sent_ns = 1040 * MS
    assert stepping(lock, 1045, wall_s=106.0)  # still skipped: it said nothing new
    lock.on_pace(pace("jackal_driver", upstream=SIMULATOR, handled_ns=1040 * MS))
    lock.sim_sent_ns = 1060 * MS
    assert not stepping(lock, 1065, wall_s=107.0)  # back: waited for again


def test_a_participant_that_leaves_is_not_waited_for() -> None:
    lock = Lockstep(("camera",))
    lock.on_pace(pace("camera", hold_ns=1000 * MS))
    assert not stepping(lock, 1005)
    lock.on_pace(pace("camera", hold_ns=1000 * MS, leaving=True))
    assert stepping(lock, 1005)


def test_lags_are_measured_from_each_input_to_its_handling_in_sim_time() -> None:
    lags = LagMeter()
    for t in (1000, 1020, 1040):
        lags.on_sent(t * MS)
    lags.on_pace(pace("jackal_driver", upstream=SIMULATOR, handled_ns=1020 * MS), 1025 * MS)
    lags.on_pace(pace("jackal_driver", upstream=SIMULATOR, handled_ns=1040 * MS), 1040 * MS)
    p50, p99, n = lags.percentiles_ms("jackal_driver")
    assert n == 3 and p50 == 5.0 and 20.0 < p99 <= 25.0
    lags.on_pace(pace("camera", sent_key="camera/image", sent_ns=1100 * MS), 1100 * MS)
    lags.on_pace(pace("planner", upstream="camera/image", handled_ns=1100 * MS), 1200 * MS)
    assert lags.percentiles_ms("planner")[:2] == (100.0, 100.0)
    assert lags.summary()["planner_lag_ms"] == "100.0/100.0"


def test_a_report_from_the_future_is_refused() -> None:
    lock = Lockstep(("jackal_driver",))
    assert lock.on_pace(pace("jackal_driver", upstream=SIMULATOR), now_ns=1000 * MS)
    lock.sim_sent_ns = 1020 * MS
    assert not lock.on_pace(pace("jackal_driver", upstream=SIMULATOR, handled_ns=2**62), now_ns=1025 * MS)
    assert not stepping(lock, 1025)  # still waiting for the real answer
