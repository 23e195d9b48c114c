"""Log lines that repeat (a flood of bad messages, a stale input every tick) at most once per
reason an interval, the suppressed ones counted into the next line."""

from __future__ import annotations

import collections
import logging
import time
from collections.abc import Callable


class RateLimitedLog:
    """At most one line per reason every ``interval_s`` (monotonic wall time), with how many were
    suppressed since the last one."""

    def __init__(self, log: logging.Logger, interval_s: float = 1.0,
                 clock: Callable[[], float] = time.monotonic) -> None:
        self.log, self.interval_s, self._clock = log, interval_s, clock
        self._last: dict[str, float] = {}
        self._suppressed: collections.Counter[str] = collections.Counter()

    def emit(self, level: int, reason: str, text: str, *args: object) -> bool:
        """Log ``text % args`` at ``level`` unless ``reason`` was logged within the interval; True if logged."""
        now = self._clock()
        if now - self._last.get(reason, -1e18) < self.interval_s:
            self._suppressed[reason] += 1
            return False
        extra = self._suppressed.pop(reason, 0)
        self._last[reason] = now
        self.log.log(level, text + (f" (+{extra} similar)" if extra else ""), *args)
        return True

    def warning(self, reason: str, text: str, *args: object) -> bool:
        """A rate-limited warning."""
        return self.emit(logging.WARNING, reason, text, *args)

    def info(self, reason: str, text: str, *args: object) -> bool:
        """A rate-limited info line."""
        return self.emit(logging.INFO, reason, text, *args)
