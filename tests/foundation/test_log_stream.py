"""Process log lines on the bus (``@log/<kind>/<name>``, out of ``**``): level, logger, process and text, stamped on the
process clock; a burst is capped and the next line says how many were not published."""

from __future__ import annotations

import logging
import threading

import pytest

from retrace import messages
from retrace.runtime.log_stream import BURST_LINES, BusLogHandler, TokenBucket
from tests.conftest import wait_for


def test_token_bucket_caps_a_burst_and_refills():
    bucket = TokenBucket(burst=3, rate=2.0)
    assert [bucket.take(0.0) for _ in range(4)] == [True, True, True, False]
    assert bucket.take(0.4) is False and bucket.take(0.5) is True  # one token per 0.5 s


def test_log_lines_go_on_the_bus_and_a_flood_is_capped(bus):
    got: list[messages.LogRecord] = []
    lock = threading.Lock()

    def on_record(record: messages.LogRecord) -> None:
        with lock:
            got.append(record)

    bus.subscribe(bus.keys.all_logs, messages.LogRecord, on_record, absolute=True)
    wall = [0.0]
    handler = BusLogHandler(bus, "planner", "repeat", lambda: 42_000_000_000, monotonic=lambda: wall[0])
    logger = logging.getLogger("retrace.test_log_stream")
    logger.addHandler(handler)
    logger.propagate = False
    logger.setLevel(logging.INFO)
    try:
        assert wait_for(lambda: handler.publisher.matched, 10)
        logger.warning("lost: %s", "images do not match")
        for i in range(3 * BURST_LINES):
            logger.info("line %d", i)
        wall[0] = 1.0 / 20.0  # one line's worth of wall time later
        logger.error("after the flood")
    finally:
        logger.removeHandler(handler)
    assert wait_for(lambda: len(got) >= BURST_LINES + 1, 10)
    with lock:
        first, last = got[0], got[-1]
        count = len(got)
    assert (first.level, first.logger, first.process, first.text) == (
        "WARNING", "retrace.test_log_stream", "planner/repeat", "lost: images do not match")
    assert first.stamp_ns == 42_000_000_000  # the process clock (sim time under --sim-time)
    assert count == BURST_LINES + 1
    assert last.level == "ERROR" and last.text.startswith("after the flood")
    assert f"({2 * BURST_LINES + 1} log lines before this one were not published" in last.text
    assert bus.counters["log_dropped"] == 2 * BURST_LINES + 1


def test_a_log_record_with_an_unknown_level_is_refused():
    with pytest.raises(messages.MessageError, match="log level"):
        messages.encode(messages.LogRecord(1, 1, "", "LOUD", "x", "y", "z"))
