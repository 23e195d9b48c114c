"""A camera's latency: how long after the scene was captured a frame is available.

Real sources are read ``latency`` after capture, so their frames are stamped that much before
they were read. The simulator renders the scene instantly, so its frames are held that long
before they are published, stamped with the pose they show: the planner then meets frames as a
real camera would deliver them. Pure: stamps in, frames out.
"""

from __future__ import annotations

import collections
from typing import Generic, TypeVar

Frame = TypeVar("Frame")
#: The longest capture-to-publish delay a camera is given (longer is a typo, not a camera).
MAX_LATENCY_MS = 1000.0


class FrameDelay(Generic[Frame]):
    """Frames held until their stamp plus the latency has passed."""

    def __init__(self, latency_ns: int) -> None:
        if latency_ns < 0:
            raise ValueError(f"latency must be ≥ 0, not {latency_ns} ns")
        self.latency_ns = latency_ns
        self._held: collections.deque[tuple[Frame, int]] = collections.deque()

    def push(self, frame: Frame, stamp_ns: int) -> None:
        """Hold a frame captured at ``stamp_ns``."""
        self._held.append((frame, stamp_ns))

    def ready(self, now_ns: int) -> list[tuple[Frame, int]]:
        """The held frames due by ``now_ns`` (stamp + latency ≤ now), oldest first, with their stamps."""
        out = []
        while self._held and self._held[0][1] + self.latency_ns <= now_ns:
            out.append(self._held.popleft())
        return out

    def next_due_ns(self) -> int | None:
        """When the oldest held frame is due, None if none is held."""
        return self._held[0][1] + self.latency_ns if self._held else None

    def __len__(self) -> int:
        return len(self._held)
