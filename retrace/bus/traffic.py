"""Rates and sizes of the messages on one key, judged two ways: by the messages' own stamps (the
robot's clock: sim time in a simulation) and by when they arrived here (the wall clock). The two
differ when sim time runs faster or slower than real time, or when the network bunches messages.
Pure: the caller passes arrival times, stamps and sizes.
"""

from __future__ import annotations

import collections
import dataclasses
import itertools
import statistics


@dataclasses.dataclass(frozen=True)
class Rate:
    """Messages per second over a window, and the spread of the gaps between them."""

    hz: float
    min_period_s: float
    max_period_s: float
    std_period_s: float


def rate_of(times_s: list[float]) -> Rate | None:
    """The rate of events at ``times_s`` (in order); None for fewer than two or no time between them."""
    if len(times_s) < 2 or times_s[-1] <= times_s[0]:
        return None
    gaps = [b - a for a, b in itertools.pairwise(times_s)]
    return Rate((len(times_s) - 1) / (times_s[-1] - times_s[0]), min(gaps), max(gaps),
                statistics.pstdev(gaps))


@dataclasses.dataclass(frozen=True)
class TrafficSummary:
    """What ``TrafficWindow.summary`` reports for one key."""

    messages: int  # in all, not just the window
    type_name: str
    by_stamp: Rate | None
    by_arrival: Rate | None
    mean_bytes: float
    max_bytes: int
    stamps_out_of_order: int


class TrafficWindow:
    """The last ``size`` messages of one key: arrival time, stamp and payload size."""

    def __init__(self, size: int = 100) -> None:
        self._items: collections.deque[tuple[float, int, int]] = collections.deque(maxlen=size)
        self.messages = 0
        self.type_name = ""
        self.stamps_out_of_order = 0
        self._last_stamp_ns: int | None = None

    def add(self, arrival_s: float, stamp_ns: int | None, size_bytes: int, type_name: str = "") -> None:
        """One message; ``stamp_ns`` None for a payload without a readable stamp."""
        self.messages += 1
        self.type_name = type_name or self.type_name
        if stamp_ns is not None and self._last_stamp_ns is not None and stamp_ns < self._last_stamp_ns:
            self.stamps_out_of_order += 1
        if stamp_ns is not None:
            self._last_stamp_ns = stamp_ns
        self._items.append((arrival_s, -1 if stamp_ns is None else stamp_ns, size_bytes))

    def summary(self) -> TrafficSummary:
        """Rates over the window (stamps sorted, as a receiver that orders by stamp sees them)."""
        items = list(self._items)
        sizes = [s for _, _, s in items]
        stamps = sorted(t * 1e-9 for _, t, _ in items if t >= 0)
        return TrafficSummary(self.messages, self.type_name, rate_of(stamps), rate_of([a for a, _, _ in items]),
                              statistics.fmean(sizes) if sizes else 0.0, max(sizes, default=0),
                              self.stamps_out_of_order)
