"""The robot's clock, as seen from another machine: the stamp of the newest odometry the robot
sent, run on by the local time since it arrived (at most MAX_RUN_ON_S). Tools that command the
robot from a laptop (teleop) stamp their commands with it, because the robot judges a command's
freshness on its own clock and two machines' clocks need not agree."""

from __future__ import annotations

import threading
import time
from collections.abc import Callable

from retrace import messages
from retrace.bus import keys
from retrace.bus.session import Bus

#: The furthest the estimate runs on past the newest odometry: when the robot falls silent, the
#: commands stamped with it go stale, and the robot's driver refuses them (the safe side).
MAX_RUN_ON_S = 0.1


class RobotClock:
    """``now_ns()`` on the robot's clock, or ``fallback()`` before any odometry arrived."""

    def __init__(self, bus: Bus, fallback: Callable[[], int] = time.time_ns) -> None:
        self.fallback = fallback
        self._lock = threading.Lock()
        self._newest: tuple[int, float] | None = None  # (odometry stamp, monotonic arrival)
        bus.subscribe(keys.ODOM, messages.WheelOdometry, self._on_odometry)

    def _on_odometry(self, odom: messages.WheelOdometry) -> None:
        with self._lock:
            if self._newest is None or odom.stamp_ns > self._newest[0]:
                self._newest = (odom.stamp_ns, time.monotonic())

    def now_ns(self) -> int:
        """The robot's time now, as well as it can be told here."""
        with self._lock:
            newest = self._newest
        if newest is None:
            return self.fallback()
        stamp_ns, arrived_s = newest
        return stamp_ns + round(min(time.monotonic() - arrived_s, MAX_RUN_ON_S) * 1e9)
