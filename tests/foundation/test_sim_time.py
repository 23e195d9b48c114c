"""Sim time between ``sim/clock`` messages: run on at the clock's rate, bounded, never backwards."""

from __future__ import annotations

import logging
import threading
import time

import pytest

from retrace import messages
from retrace.bus import keys
from retrace.runtime import clock as clock_module
from retrace.runtime.clock import BusClock, SimTime
from tests.conftest import wait_for

MS = 1_000_000


def _clock(rate: float = 2.0) -> SimTime:
    """A clock that has seen three messages 10 ms of sim time apart, the last at wall time 100 s (the
    first two start it: a clock starts once two messages agree)."""
    clock = SimTime()
    clock.on_clock(990 * MS, rate, 99.990)
    clock.on_clock(1_000 * MS, rate, 99.995)
    clock.on_clock(1_010 * MS, rate, 100.0)
    return clock


def test_no_clock_yet_is_zero() -> None:
    assert SimTime().now_ns(5.0) == 0


def test_a_clock_starts_once_two_messages_agree_so_a_first_absurd_one_cannot_start_it() -> None:
    clock = SimTime()
    assert not clock.on_clock(2**62, 0.0, 1.0)  # the very first message, absurd
    assert not clock.on_clock(999 * MS, 0.0, 1.1)
    assert clock.on_clock(999 * MS, 0.0, 1.2)  # a held simulator repeats its time: that agrees
    assert clock.now_ns(1.3) == 999 * MS and clock.jumps_rejected == 1


def test_time_runs_on_between_messages_at_the_clock_rate() -> None:
    clock = _clock(rate=2.0)
    assert clock.now_ns(100.0) == 1_010 * MS
    # 2 ms of wall time at 2x real time: 4 ms of sim time, not the message's grid
    assert abs(clock.now_ns(100.002) - 1_014 * MS) < 0.01 * MS


def test_it_runs_on_at_most_one_clock_period_so_a_stopped_simulation_stops_time() -> None:
    clock = _clock(rate=2.0)
    assert abs(clock.now_ns(100.004) - 1_018 * MS) < 0.01 * MS
    assert clock.now_ns(130.0) == 1_020 * MS  # the simulator paused: time waits at one period ahead


def test_a_late_message_never_sends_time_backwards() -> None:
    clock = _clock(rate=2.0)
    ahead = clock.now_ns(100.005)  # 1.020 s: one period ahead
    assert clock.on_clock(1_015 * MS, 2.0, 100.006)  # newer than the last message, older than "now"
    assert clock.now_ns(100.006) == ahead
    assert not clock.on_clock(1_005 * MS, 2.0, 100.007)  # older than the last message: ignored
    assert clock.now_ns(100.010) >= ahead


def test_an_as_fast_as_possible_clock_and_a_seek_are_not_run_on() -> None:
    clock = _clock(rate=0.0)  # --rate 0: no wall-time relation to extrapolate with
    assert clock.now_ns(101.0) == 1_010 * MS
    clock = _clock(rate=1.0)
    for i in range(3):  # a replay seek one minute ahead, which the next messages go on from
        clock.on_clock(60_000 * MS + i * 10 * MS, 1.0, 100.0 + i * 0.01)
    assert clock.stamp_ns == 60_020 * MS
    assert clock.now_ns(200.0) == 60_020 * MS  # no run-on across a jump


def test_a_lone_absurd_clock_message_is_ignored_and_does_not_freeze_time() -> None:
    clock = _clock(rate=0.0)
    assert not clock.on_clock(2**62, 0.0, 100.001)
    assert clock.now_ns(100.002) == 1_010 * MS
    assert clock.on_clock(1_020 * MS, 0.0, 100.01)  # time goes on
    assert clock.now_ns(100.02) == 1_020 * MS and clock.jumps_rejected == 1


def test_a_clock_that_restarts_is_followed_once_the_next_messages_agree() -> None:
    clock = _clock(rate=0.0)
    clock.on_clock(90_000 * MS, 0.0, 100.0)
    assert clock.stamp_ns == 1_010 * MS  # one message: not yet
    assert clock.on_clock(1_020 * MS, 0.0, 100.01)
    for i in range(3):  # the simulator restarted at 1 s
        clock.on_clock(1_000 * MS + i * 10 * MS, 0.0, 101.0 + i)
    assert clock.stamp_ns == 1_020 * MS  # within 5 s: an ordinary late message, never backwards
    for i in range(3):
        clock.on_clock(500_000 * MS + i * 10 * MS, 0.0, 102.0 + i)
    assert clock.stamp_ns == 500_020 * MS and clock.jumps_taken == 1


def test_a_bus_clock_runs_on_between_real_clock_messages_and_says_when_they_stop(
        bus, monkeypatch: pytest.MonkeyPatch, caplog: pytest.LogCaptureFixture) -> None:
    monkeypatch.setattr(clock_module, "SILENT_CLOCK_S", 0.3)
    clock = BusClock(bus)
    pub = bus.publisher(keys.SIM_CLOCK, messages.Clock)
    assert wait_for(lambda: (pub.put(messages.Clock(pub.next_seq(), 1_000 * MS, "", rate=1.0)),
                             clock.now_ns() > 0)[1], 10.0)
    pub.put(messages.Clock(pub.next_seq(), 1_010 * MS, "", rate=1.0))
    assert wait_for(lambda: clock.now_ns() >= 1_010 * MS, 10.0)
    time.sleep(0.005)
    assert 1_010 * MS < clock.now_ns() <= 1_020 * MS  # between messages, at the clock's rate
    stop = threading.Event()
    threading.Timer(1.0, stop.set).start()
    with caplog.at_level(logging.INFO, logger="retrace.clock"):
        assert not clock.wait_until(2_000 * MS, stop)  # the simulator went quiet
        pub.put(messages.Clock(pub.next_seq(), 1_020 * MS, "", rate=1.0))
        assert wait_for(lambda: "sim/clock is back" in caplog.text, 10.0)
    assert "no sim/clock message for" in caplog.text
    assert caplog.text.count("no sim/clock message for") == 1


def test_a_bus_clock_ignores_a_clock_message_from_the_far_future_and_counts_it(bus) -> None:
    clock = BusClock(bus)
    pub = bus.publisher(keys.SIM_CLOCK, messages.Clock)
    assert wait_for(lambda: (pub.put(messages.Clock(pub.next_seq(), 1_000 * MS, "", rate=0.0)),
                             clock.now_ns() > 0)[1], 10.0)
    pub.put(messages.Clock(pub.next_seq(), 2**62, "", rate=0.0))
    pub.put(messages.Clock(pub.next_seq(), 1_010 * MS, "", rate=0.0))
    assert wait_for(lambda: clock.now_ns() == 1_010 * MS, 10.0)
    stop = threading.Event()
    assert clock.wait_until(1_010 * MS, stop)
    assert wait_for(lambda: bus.counters["clock_jumps_held"] == 1 and bus.counters["clock_jumps_rejected"] == 1, 5.0)
