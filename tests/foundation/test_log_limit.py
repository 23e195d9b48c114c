"""The one rate-limited log: a line per reason per interval, the suppressed ones counted."""

from __future__ import annotations

import logging

from retrace.bus.log_limit import RateLimitedLog


def test_one_line_per_reason_per_interval_with_the_suppressed_count(caplog) -> None:
    now = [0.0]
    limited = RateLimitedLog(logging.getLogger("test.limit"), interval_s=1.0, clock=lambda: now[0])
    with caplog.at_level(logging.INFO, logger="test.limit"):
        assert limited.warning("stale", "stale %d", 1)
        assert not limited.warning("stale", "stale %d", 2)
        assert not limited.warning("stale", "stale %d", 3)
        assert limited.info("other", "another reason")  # reasons are limited apart
        now[0] = 1.0
        assert limited.warning("stale", "stale %d", 4)
    assert [r.getMessage() for r in caplog.records] == ["stale 1", "another reason", "stale 4 (+2 similar)"]
    assert [r.levelno for r in caplog.records] == [logging.WARNING, logging.INFO, logging.WARNING]
