"""Freshness by stamp: is a message's stamp close enough to the receiver's clock to act on?

Commands carry the robot's clock (a controller stamps a command with the stamp of the odometry it
answers), so the robot judges them on its own clock, whatever machine computed them. Pure.
"""

from __future__ import annotations


def stamp_problem(stamp_ns: int, now_ns: int, max_age_ns: int, max_ahead_ns: int) -> tuple[str, str] | None:
    """(counter, reason) if ``stamp_ns`` is more than ``max_age_ns`` before ``now_ns`` or more
    than ``max_ahead_ns`` after it; None if it is fresh."""
    age_ns = now_ns - stamp_ns
    if age_ns > max_age_ns:
        return "stale", f"stamped {age_ns / 1e9:.3f} s before the clock (limit {max_age_ns / 1e9:.3f} s)"
    if -age_ns > max_ahead_ns:
        return "future", f"stamped {-age_ns / 1e9:.3f} s after the clock (limit {max_ahead_ns / 1e9:.3f} s)"
    return None


class StampJumps:
    """Guards a stream of stamps against absurd jumps: a stamp more than ``max_jump_ns`` from the
    last one taken (ahead, or back by more than a reorder would explain) is held back until
    ``confirmations`` consecutive stamps agree with it (a seek, a restart or a replay loop goes on
    from where it jumped; a lone corrupt or hostile stamp, 2^62 say, does not). Pure."""

    def __init__(self, max_jump_ns: int, confirmations: int = 3, start_confirmations: int = 1) -> None:
        self.max_jump_ns, self.confirmations = max_jump_ns, confirmations
        self.start_confirmations = start_confirmations  # >1: the first stamp must be agreed with too
        self.last_ns = 0  # newest stamp taken (0: none yet)
        self._candidates: list[int] = []
        self.rejected = 0
        self.taken_jumps = 0

    def offer(self, stamp_ns: int) -> str:
        """"take" (go on), "jump" (a confirmed jump: take it, the stream starts afresh) or "hold"
        (do not use this stamp)."""
        if not self.last_ns and self.start_confirmations > 1:
            return self._candidate(stamp_ns, self.start_confirmations)
        if not self.last_ns or abs(stamp_ns - self.last_ns) <= self.max_jump_ns:
            if self._candidates:  # the stream went on where it was: whatever jumped was an outlier
                self.rejected += len(self._candidates)
                self._candidates = []
            self.last_ns = max(self.last_ns, stamp_ns)
            return "take"
        return self._candidate(stamp_ns, self.confirmations)

    def _candidate(self, stamp_ns: int, needed: int) -> str:
        """A stamp that is not where the stream is: taken once ``needed`` in a row agree (each at or
        after the one before, by at most max_jump_ns: a repeated stamp agrees)."""
        last = self._candidates[-1] if self._candidates else None
        if last is not None and 0 <= stamp_ns - last <= self.max_jump_ns:
            self._candidates.append(stamp_ns)
        else:
            self.rejected += len(self._candidates)
            self._candidates = [stamp_ns]
        if len(self._candidates) < needed:
            return "hold"
        self._candidates = []
        jumped = bool(self.last_ns)  # else the stream starts here
        self.taken_jumps += jumped
        self.last_ns = stamp_ns
        return "jump" if jumped else "take"
