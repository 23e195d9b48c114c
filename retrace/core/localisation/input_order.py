"""The planner's inputs in stamp order: odometry at once, each camera frame once odometry a
reorder window past its stamp has come.

Odometry goes through as it arrives (the controllers wait on the references it produces). A frame
waits until the first odometry stamped ``window_ns`` or more after it, and is taken right after
that odometry, so where it falls among the odometry depends on stamps alone, not on which of the
two arrived first. A frame that arrives after that odometry was taken is *late*: it is taken at
once, and says after which odometry (``late_after_odom_ns``), so a replay can put it in the same
place. When more than ``max_waiting`` frames wait, the oldest is *skipped*, and says so. Nothing is
dropped silently. Pure: no clock, no I/O.
"""

from __future__ import annotations

import bisect
import dataclasses
from typing import Generic, TypeVar

T = TypeVar("T")


@dataclasses.dataclass(frozen=True)
class Odometry(Generic[T]):
    """Take this odometry message now."""

    stamp_ns: int
    item: T


@dataclasses.dataclass(frozen=True)
class Frame(Generic[T]):
    """Take this frame now (``skipped``: do not, only record why)."""

    stamp_ns: int
    item: T
    late_after_odom_ns: int = 0
    skipped: str = ""


class InputOrder(Generic[T]):
    """Odometry and frames merged into the order the planner handles them."""

    def __init__(self, window_ns: int, max_waiting: int = 16) -> None:
        if window_ns < 0 or max_waiting < 1:
            raise ValueError("the reorder window must be ≥ 0 and at least one frame may wait")
        self.window_ns, self.max_waiting = window_ns, max_waiting
        self.last_odom_ns = -1  # stamp of the newest odometry taken
        self._waiting: list[tuple[int, int, T]] = []  # (stamp, arrival number, frame), by stamp
        self._arrivals = 0
        self.late = self.skipped = 0

    @property
    def waiting(self) -> int:
        """Frames waiting for their odometry."""
        return len(self._waiting)

    def odometry(self, stamp_ns: int, item: T) -> list[Odometry[T] | Frame[T]]:
        """An odometry message arrived: it, then every frame it releases."""
        out: list[Odometry[T] | Frame[T]] = [Odometry(stamp_ns, item)]
        if stamp_ns <= self.last_odom_ns:  # out of order: the localiser refuses it; it releases nothing
            return out
        self.last_odom_ns = stamp_ns
        while self._waiting and self._waiting[0][0] + self.window_ns <= stamp_ns:
            frame_ns, _, frame = self._waiting.pop(0)
            out.append(Frame(frame_ns, frame))
        return out

    def frame(self, stamp_ns: int, item: T) -> list[Frame[T]]:
        """A camera frame arrived: it at once if late, else nothing (or a skipped oldest one)."""
        if self.last_odom_ns >= 0 and stamp_ns + self.window_ns <= self.last_odom_ns:
            self.late += 1
            return [Frame(stamp_ns, item, late_after_odom_ns=self.last_odom_ns)]
        self._arrivals += 1
        bisect.insort(self._waiting, (stamp_ns, self._arrivals, item), key=lambda w: (w[0], w[1]))
        out: list[Frame[T]] = []
        while len(self._waiting) > self.max_waiting:
            frame_ns, _, frame = self._waiting.pop(0)
            self.skipped += 1
            out.append(Frame(frame_ns, frame, skipped=f"{self.max_waiting} newer frames waited for odometry"))
        return out
