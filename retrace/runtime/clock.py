"""Where a process gets "now": the wall clock on a robot, the simulator's or replay's
``sim/clock`` otherwise (as ROS's ``use_sim_time``). The core never reads either; it is handed
stamps. Fixed-rate loops tick on this clock, so the whole pipeline runs faster than real time.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator
from typing import Protocol

from retrace import messages
from retrace.bus import keys
from retrace.bus.session import Bus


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


class BusClock:
    """Time from ``sim/clock`` messages; ``now_ns`` is the newest clock stamp (0 before any)."""

    def __init__(self, bus: Bus) -> None:
        self._now_ns = 0
        self._cond = threading.Condition()
        bus.subscribe(keys.SIM_CLOCK, messages.Clock, self._on_clock)

    def _on_clock(self, message: messages.Clock) -> None:
        with self._cond:
            if message.stamp_ns > self._now_ns:  # a clock never runs backwards
                self._now_ns = message.stamp_ns
                self._cond.notify_all()

    def now_ns(self) -> int:
        """The newest sim time seen, in ns."""
        with self._cond:
            return self._now_ns

    def wait_until(self, stamp_ns: int, stop: threading.Event, poll_s: float = 0.05) -> bool:
        """Block until sim time reaches ``stamp_ns``; False if ``stop`` was set first."""
        with self._cond:
            while self._now_ns < stamp_ns:
                if stop.is_set():
                    return False
                self._cond.wait(poll_s)
            return True

    def ticks(self, period_s: float, stop: threading.Event) -> Iterator[int]:
        """Ticks every ``period_s`` of sim time; waits for the clock to start."""
        period_ns = int(period_s * 1e9)
        if not self.wait_until(1, stop):
            return
        next_ns = self.now_ns()
        while not stop.is_set():
            if not self.wait_until(next_ns, stop):
                return
            now = self.now_ns()
            yield now
            next_ns += period_ns
            if now - next_ns > period_ns:  # clock jumped ahead (replay seek): resynchronise
                next_ns = now + period_ns
