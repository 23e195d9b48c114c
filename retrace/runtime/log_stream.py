"""Every process's log lines also go on the bus (``@log/<kind>/<name>``), for `retrace view` and
the recorder.

The handler sits beside the stderr handler: a line that reaches stderr is also published as a
``LogRecord``, stamped on the process clock (sim time under ``--sim-time``), so it lines up with
the messages in Foxglove's Log panel. A burst is capped (token bucket) so that a process logging
in a loop cannot flood the bus; lines over the cap are counted and the next line says how many.
"""

from __future__ import annotations

import logging
import threading
import time
from collections.abc import Callable

from retrace import messages
from retrace.bus.session import Bus

#: Lines a burst may have, and lines per second after it.
BURST_LINES = 50
LINES_PER_S = 20.0
#: Longest text of one line (the rest is cut, with a mark).
MAX_TEXT_CHARS = 4000


class TokenBucket:
    """``take(now_s)`` is True while the bucket has a token; it refills at ``rate`` per second."""

    def __init__(self, burst: int, rate: float) -> None:
        self.burst, self.rate = float(burst), rate
        self.tokens = float(burst)
        self.at_s: float | None = None

    def take(self, now_s: float) -> bool:
        """Spend one token if there is one."""
        if self.at_s is not None:
            self.tokens = min(self.burst, self.tokens + (now_s - self.at_s) * self.rate)
        self.at_s = now_s
        if self.tokens < 1.0:
            return False
        self.tokens -= 1.0
        return True


class BusLogHandler(logging.Handler):
    """Publishes each log record as a ``LogRecord`` on ``log`` (never raises, never recurses)."""

    def __init__(self, bus: Bus, kind: str, name: str, now_ns: Callable[[], int],
                 monotonic: Callable[[], float] = time.monotonic) -> None:
        super().__init__()
        self.monotonic = monotonic  # paces the burst cap (wall time)
        self.process, self.now_ns = f"{kind}/{name}", now_ns
        self.bus = bus
        self.publisher = bus.publisher(bus.keys.log(kind, name), messages.LogRecord, droppable=True)
        self.bucket = TokenBucket(BURST_LINES, LINES_PER_S)
        self.dropped = 0
        self._inside = threading.local()
        self._lock = threading.Lock()

    def emit(self, record: logging.LogRecord) -> None:
        if getattr(self._inside, "active", False):  # a log line from inside publishing: not again
            return
        self._inside.active = True
        try:
            with self._lock:
                if not self.bucket.take(self.monotonic()):
                    self.dropped += 1
                    self.bus.counters.add("log_dropped")
                    return
                dropped, self.dropped = self.dropped, 0
            text = record.getMessage()
            if record.exc_info:
                text += "\n" + logging.Formatter().formatException(record.exc_info)
            if len(text) > MAX_TEXT_CHARS:
                text = text[:MAX_TEXT_CHARS] + " […]"
            if dropped:
                text += f" ({dropped} log lines before this one were not published: too many)"
            level = record.levelname if record.levelname in messages.LOG_LEVELS else "INFO"
            self.publisher.put(messages.LogRecord(self.publisher.next_seq(), self.now_ns(), "", level,
                                                  record.name, self.process, text))
        except Exception:  # a closed session, a bad record: the stderr line is what counts
            pass
        finally:
            self._inside.active = False
