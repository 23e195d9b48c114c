"""Where a process gets "now": the wall clock on a robot, the simulator's or replay's
``sim/clock`` otherwise (as ROS's ``use_sim_time``). The core never reads either; it is handed
stamps. Fixed-rate loops tick on this clock, so the whole pipeline runs faster than real time.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Iterator
from typing import Protocol

from retrace import messages
from retrace.bus import keys
from retrace.bus.session import Bus
from retrace.core.freshness import StampJumps


class Clock(Protocol):
    """Source of the current time in ns and of fixed-rate ticks."""

    def now_ns(self) -> int:
        """Current time in ns (UNIX epoch on the wall clock, sim time otherwise)."""
        ...

    def ticks(self, period_s: float, stop: threading.Event) -> Iterator[int]:
        """Yield the time at each period until ``stop`` is set; late ticks are skipped, not queued."""
        ...


class WallClock:
    """The host's clock: ``time.time_ns`` for stamps, ``time.monotonic`` for pacing."""

    def now_ns(self) -> int:
        """Current UNIX time in ns."""
        return time.time_ns()

    def ticks(self, period_s: float, stop: threading.Event) -> Iterator[int]:
        """Ticks paced on the monotonic clock; a tick that is late by a period is dropped."""
        next_t = time.monotonic()
        while not stop.is_set():
            yield time.time_ns()
            next_t += period_s
            delay = next_t - time.monotonic()
            if delay < -period_s:  # fell behind (machine busy): resynchronise, do not burst
                next_t = time.monotonic()
                delay = 0.0
            if delay > 0 and stop.wait(delay):
                return


log = logging.getLogger("retrace.clock")
#: Wall seconds without a ``sim/clock`` message after which a waiting loop logs that it waits.
SILENT_CLOCK_S = 2.0
#: The furthest a bus clock runs ahead of its newest ``sim/clock`` stamp between two messages.
MAX_EXTRAPOLATION_NS = 50_000_000


#: A sim/clock message further than this from the clock's time (ahead or back) is a jump: a
#: corrupt or hostile message, or a seek, restart or loop of the simulator or replay.
MAX_CLOCK_JUMP_NS = 5_000_000_000
#: A jump is taken only once this many consecutive messages agree with it (a seek or restart
#: goes on from where it jumped to; a lone absurd stamp does not).
JUMP_CONFIRMATIONS = 3


class SimTime:
    """"Now" between ``sim/clock`` messages: the newest stamp, run on at the clock's real-time
    factor for the wall time since it arrived, at most one clock period (and MAX_EXTRAPOLATION_NS)
    ahead, and never backwards. Without it every stamp a process takes falls on the clock's
    10 ms grid: odometry due every 20 ms was stamped 10 or 30 ms apart one time in five, a
    6 mm error in the time-indexed reference at 0.6 m/s.

    A message more than MAX_CLOCK_JUMP_NS away from the clock is held back until
    JUMP_CONFIRMATIONS consecutive messages agree with it; a lone absurd stamp (2^62) is
    rejected and counted in ``jumps_rejected``, instead of freezing time for good. Pure: the caller
    passes the wall times.
    """

    def __init__(self) -> None:
        self.stamp_ns = 0  # newest clock stamp (0: no clock yet)
        self._received_s = 0.0
        self._rate = 0.0
        self._period_ns = 0
        self._returned_ns = 0
        # the first message too must be agreed with: a lone absurd stamp must not start the clock
        self._jumps = StampJumps(MAX_CLOCK_JUMP_NS, JUMP_CONFIRMATIONS, start_confirmations=2)

    @property
    def jumps_rejected(self) -> int:
        """Clock messages held back as jumps that nothing confirmed."""
        return self._jumps.rejected

    @property
    def jumps_taken(self) -> int:
        """Confirmed jumps (seeks, restarts, loops)."""
        return self._jumps.taken_jumps

    def on_clock(self, stamp_ns: int, rate: float, received_s: float) -> bool:
        """Take a clock message that arrived at wall time ``received_s``; False if it is not taken
        (older than the newest, or a jump not confirmed yet)."""
        verdict = self._jumps.offer(stamp_ns)
        if verdict == "hold":
            return False
        if verdict == "jump":
            self._period_ns = 0
            self._returned_ns = 0  # a confirmed jump back (a restart, a replay loop) is taken
        elif stamp_ns <= self.stamp_ns:  # a clock never runs backwards
            return False
        elif self.stamp_ns:
            self._period_ns = min(stamp_ns - self.stamp_ns, MAX_EXTRAPOLATION_NS)
        self.stamp_ns, self._received_s = stamp_ns, received_s
        self._rate = rate if rate > 0 else 0.0  # 0 (lockstep, as fast as possible) or NaN: no run-on
        return True

    def now_ns(self, at_s: float) -> int:
        """The sim time at wall time ``at_s``."""
        ahead_ns = 0
        if self.stamp_ns and self._rate and self._period_ns:
            ahead_ns = min(max(0, int((at_s - self._received_s) * self._rate * 1e9)), self._period_ns)
        self._returned_ns = max(self.stamp_ns + ahead_ns, self._returned_ns)
        return self._returned_ns


class BusClock:
    """Time from ``sim/clock`` messages (0 before any), run on between them by :class:`SimTime`.
    A wait that sees no clock message for SILENT_CLOCK_S of wall time says so in the log once
    (and again when the clock is back): a loop on sim time otherwise stalls without a word."""

    def __init__(self, bus: Bus) -> None:
        self._time = SimTime()
        self._counters = bus.counters
        self._jumps_logged = 0
        self._cond = threading.Condition()
        self._last_message_s = time.monotonic()
        self._silent_since_s: float | None = None
        bus.subscribe(keys.SIM_CLOCK, messages.Clock, self._on_clock)

    def _on_clock(self, message: messages.Clock) -> None:
        with self._cond:
            now_s = time.monotonic()
            self._last_message_s = now_s
            if self._silent_since_s is not None:
                if self._time.stamp_ns:
                    log.info("sim/clock is back at %.3f s after %.1f s of silence", message.stamp_ns / 1e9,
                             now_s - self._silent_since_s)
                else:
                    log.info("sim/clock started at %.3f s", message.stamp_ns / 1e9)
                self._silent_since_s = None
            rejected, taken = self._time.jumps_rejected, self._time.jumps_taken
            took = self._time.on_clock(message.stamp_ns, message.rate, now_s)
            if took:
                self._cond.notify_all()
            if self._time.jumps_taken > taken:
                self._counters.add("clock_jumps_taken")
                log.warning("sim/clock jumped to %.3f s and went on from there (a seek, restart or loop): "
                            "following it", message.stamp_ns / 1e9)
            elif not took and abs(message.stamp_ns - self._time.stamp_ns) > MAX_CLOCK_JUMP_NS:
                self._counters.add("clock_jumps_held")
                if self._jumps_logged < 5:  # a flood of absurd stamps must not flood the log
                    self._jumps_logged += 1
                    log.warning("sim/clock message stamped %.3f s, %+.1f s from the clock at %.3f s: ignored "
                                "unless the next %d agree with it", message.stamp_ns / 1e9,
                                (message.stamp_ns - self._time.stamp_ns) / 1e9, self._time.stamp_ns / 1e9,
                                JUMP_CONFIRMATIONS - 1)
            if self._time.jumps_rejected > rejected:
                self._counters.add("clock_jumps_rejected", self._time.jumps_rejected - rejected)

    def _note_silence(self, waiting_for_ns: int) -> None:
        now_s = time.monotonic()
        if self._silent_since_s is None and now_s - self._last_message_s > SILENT_CLOCK_S:
            self._silent_since_s = self._last_message_s
            if not self._time.stamp_ns:
                log.info("waiting for the first sim/clock message")
                return
            log.warning("no sim/clock message for %.1f s (clock at %.3f s, waiting for %.3f s): is the "
                        "simulator or replay paused or gone?", now_s - self._last_message_s,
                        self._time.stamp_ns / 1e9, waiting_for_ns / 1e9)

    def now_ns(self) -> int:
        """Sim time now, in ns."""
        with self._cond:
            return self._time.now_ns(time.monotonic())

    def wait_until(self, stamp_ns: int, stop: threading.Event, poll_s: float = 0.05) -> bool:
        """Block until sim time reaches ``stamp_ns``; False if ``stop`` was set first."""
        with self._cond:
            while self._time.stamp_ns < stamp_ns:  # message stamps, not the run-on
                if stop.is_set():
                    return False
                self._cond.wait(poll_s)
                self._note_silence(stamp_ns)
            return True

    def ticks(self, period_s: float, stop: threading.Event) -> Iterator[int]:
        """Ticks every ``period_s`` of sim time; waits for the clock to start. A clock that jumps
        ahead (a seek) or back (a confirmed restart or loop) resynchronises the ticks."""
        period_ns = int(period_s * 1e9)
        if not self.wait_until(1, stop):
            return
        next_ns = self.now_ns()
        while not stop.is_set():
            with self._cond:
                while self._time.stamp_ns < next_ns:  # message stamps, not the run-on
                    if stop.is_set():
                        return
                    if next_ns - self._time.stamp_ns > MAX_CLOCK_JUMP_NS + period_ns:
                        next_ns = self._time.stamp_ns  # the clock went back: tick from where it is
                        break
                    self._cond.wait(0.05)
                    self._note_silence(next_ns)
            now = self.now_ns()
            yield now
            next_ns += period_ns
            if now - next_ns > period_ns:  # clock jumped ahead (replay seek): resynchronise
                next_ns = now + period_ns
