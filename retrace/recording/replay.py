"""The timing core of ``retrace replay``, as pure functions and a small state machine: which
recorded message goes out, on which key, and when (wall seconds are always an argument).

Recorded time is the MCAP log time (receive time, ns). A :class:`PlaybackClock` maps it onto the
replayer's monotonic clock at a rate, with pause, resume and single steps; ``rate == 0`` means
"as fast as the subscribers keep up" (nothing waits; back-pressure comes from the transport).
"""

from __future__ import annotations

import dataclasses
import heapq
import itertools
import re
from collections.abc import Callable, Iterable, Iterator
from typing import TypeVar

from retrace.bus.keys import ROOT

T = TypeVar("T")


@dataclasses.dataclass(frozen=True)
class ReplayOptions:
    """What to replay: time window (seconds from the first message), keys, target namespace."""

    rate: float = 1.0
    start_s: float = 0.0
    end_s: float | None = None
    include: tuple[str, ...] = ()
    exclude: tuple[str, ...] = ()
    target_robot: str | None = None


def _chunk_matches(pattern: str, chunk: str) -> bool:
    if pattern == "*":
        return True
    return re.fullmatch(re.escape(pattern).replace(r"\*", "[^/]*"), chunk) is not None


def _chunks_match(pattern: list[str], key: list[str]) -> bool:
    if not pattern:
        return not key
    if pattern[0] == "**":
        return any(_chunks_match(pattern[1:], key[i:]) for i in range(len(key) + 1))
    return bool(key) and _chunk_matches(pattern[0], key[0]) and _chunks_match(pattern[1:], key[1:])


def key_matches(expr: str, key: str) -> bool:
    """Whether ``key`` is in key expression ``expr`` (``*``: one chunk, ``**``: any number)."""
    return _chunks_match(expr.split("/"), key.split("/"))


def relative_key(key: str) -> str:
    """``retrace/<robot>/odom`` → ``odom``; keys outside ``retrace/`` unchanged."""
    parts = key.split("/", 2)
    if len(parts) == 3 and parts[0] == ROOT:
        return parts[2]
    return key


def selected(key: str, options: ReplayOptions) -> bool:
    """Whether a recorded key is replayed: in some ``include`` (all if none), in no ``exclude``.

    Filters are matched against the key relative to its namespace (``odom``, ``camera/*``) and
    against the full key, so both ``odom`` and ``retrace/jackal/odom`` work.
    """
    rel = relative_key(key)

    def hit(exprs: Iterable[str]) -> bool:
        return any(key_matches(e, rel) or key_matches(e, key) for e in exprs)

    return (not options.include or hit(options.include)) and not hit(options.exclude)


def remap_key(key: str, target_robot: str | None) -> str:
    """``retrace/<any>/rest`` → ``retrace/<target_robot>/rest``; other keys unchanged."""
    if not target_robot:
        return key
    parts = key.split("/", 2)
    if len(parts) == 3 and parts[0] == ROOT:
        return f"{ROOT}/{target_robot}/{parts[2]}"
    return key


def time_window(first_log_ns: int, options: ReplayOptions) -> tuple[int, int | None]:
    """``[start, end)`` in log time from the offsets in ``options`` (end None: to the end)."""
    start = first_log_ns + round(options.start_s * 1e9)
    end = None if options.end_s is None else first_log_ns + round(options.end_s * 1e9)
    return start, end


class PlaybackClock:
    """Recorded time ↔ wall time at a rate, with pause/resume/step. Pure: ``now_s`` is given."""

    def __init__(self, rate: float, start_log_ns: int, now_s: float) -> None:
        if rate < 0:
            raise ValueError("rate must be >= 0 (0: as fast as possible)")
        self.rate = rate
        self._anchor_log_ns = start_log_ns
        self._anchor_s = now_s
        self.paused = False
        self._steps = 0
        self._position_ns = start_log_ns

    def position_ns(self, now_s: float) -> int:
        """The recorded time that corresponds to ``now_s`` (frozen while paused)."""
        if self.paused or self.rate == 0:
            return self._position_ns
        return self._anchor_log_ns + int((now_s - self._anchor_s) * self.rate * 1e9)

    def wait_s(self, log_ns: int, now_s: float) -> float | None:
        """Seconds until the message at ``log_ns`` is due: 0 now, None while paused (no step)."""
        if self.paused:
            return 0.0 if self._steps > 0 else None
        if self.rate == 0:
            return 0.0
        due = self._anchor_s + (log_ns - self._anchor_log_ns) / 1e9 / self.rate
        return max(0.0, due - now_s)

    def sent(self, log_ns: int, now_s: float) -> None:
        """Record that the message at ``log_ns`` went out (consumes a step while paused)."""
        self._position_ns = max(self._position_ns, log_ns)
        if self.paused and self._steps > 0:
            self._steps -= 1
        if self.rate == 0 and not self.paused:
            self._anchor_log_ns, self._anchor_s = self._position_ns, now_s

    def pause(self, now_s: float) -> None:
        """Freeze recorded time where it is."""
        if not self.paused:
            self._position_ns = max(self._position_ns, self.position_ns(now_s))
            self.paused = True

    def resume(self, now_s: float) -> None:
        """Continue from where it was paused (or stepped to)."""
        if self.paused:
            self.paused = False
            self._steps = 0
            self._anchor_log_ns, self._anchor_s = self._position_ns, now_s

    def step(self, count: int = 1) -> None:
        """While paused: let the next ``count`` messages out."""
        if self.paused:
            self._steps += count

    def set_rate(self, rate: float, now_s: float) -> None:
        """Change the rate without a jump in recorded time."""
        if rate < 0:
            raise ValueError("rate must be >= 0")
        position = self.position_ns(now_s)
        self._position_ns = max(self._position_ns, position)
        self._anchor_log_ns, self._anchor_s = position, now_s
        self.rate = rate

    def restart(self, start_log_ns: int, now_s: float) -> None:
        """Start over at ``start_log_ns`` (``--loop``)."""
        self._anchor_log_ns, self._anchor_s, self._position_ns = start_log_ns, now_s, start_log_ns


def progress_line(position_ns: int, start_ns: int, end_ns: int, rate: float, sent: int,
                  paused: bool, width: int = 30) -> str:
    """``[#####-----] 12.3/60.0 s  x1.0  1234 msgs`` for the progress bar on stderr."""
    total = max(end_ns - start_ns, 1)
    done = min(max(position_ns - start_ns, 0), total)
    filled = int(width * done / total)
    rate_text = "max" if rate == 0 else f"x{rate:g}"
    state = "  PAUSED" if paused else ""
    return (f"[{'#' * filled}{'-' * (width - filled)}] {done / 1e9:7.1f}/{total / 1e9:.1f} s  "
            f"{rate_text}  {sent} msgs{state}")


def speed_line(elapsed_s: float, wall_span_ns: int, stamp_span_ns: int | None = None) -> str:
    """How fast a replay went, as a multiple of real time. A replay is paced by the recording's
    wall-clock (log) times, so that is its measure. A check (``stamp_span_ns`` given) is measured
    against the time the robot lived through, its inputs' stamps: the recorded wall-clock time for a
    real robot, but not for a simulation that ran faster or slower than real time, whose
    wall-clock figure is then given beside it."""
    elapsed_s = max(elapsed_s, 1e-9)
    wall_s = wall_span_ns / 1e9
    if stamp_span_ns is None:
        return f"{wall_s / elapsed_s:.1f}x real time"
    robot_s = stamp_span_ns / 1e9
    text = f"{robot_s / elapsed_s:.1f}x real time: {robot_s:.1f} s of stamps"
    if abs(robot_s - wall_s) > 0.05 * max(robot_s, wall_s):
        text += f"; {wall_s / elapsed_s:.1f}x the {wall_s:.1f} s of wall-clock time the recording took"
    return text


def reorder_by_stamp(items: Iterable[T], stamp_ns: Callable[[T], int], log_ns: Callable[[T], int],
                     horizon_ns: int = 500_000_000) -> Iterator[T]:
    """``items`` (in log-time order) re-ordered by stamp, holding each for ``horizon_ns`` of log
    time: a message that arrived late (a big frame) goes out before later-stamped ones, as a
    process handling its inputs in stamp order would see them. Equal stamps keep file order."""
    heap: list[tuple[int, int, T]] = []
    counter = itertools.count()
    for item in items:
        heapq.heappush(heap, (stamp_ns(item), next(counter), item))
        now = log_ns(item)
        while heap and heap[0][0] <= now - horizon_ns:
            yield heapq.heappop(heap)[2]
    while heap:
        yield heapq.heappop(heap)[2]
