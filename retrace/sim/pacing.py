"""Lockstep: when the simulator may step its clock, from what the pipeline's participants report.

Each participant (camera, planner, driver …) publishes :class:`~retrace.messages.Pace` on
``sim/pace``. The simulator steps to time ``t`` only when, for every participant it waits for,

* ``t`` is not past the participant's ``hold_ns`` (the camera holds at its next frame time until
  it has rendered it), and
* nothing sent on its ``upstream`` key is left unhandled more than ``window_ns`` behind ``t``
  (the planner must have taken each ``camera/image`` frame once the clock is its reorder window
  past the frame; the driver must have written the command answering each odometry message of
  the MCU, upstream "sim", before the simulator steps past it).

So sim time advances only while the loop keeps up, whatever the load, and each input meets the
same state as in any other run. A participant that blocks for ``timeout_s`` of wall time (hung,
killed, or its source stopped) is logged, counted and skipped until it reports something new.
Pure: the caller passes wall times in.
"""

from __future__ import annotations

import collections
import dataclasses

import numpy as np

from retrace import messages

#: The simulator's own outputs (the MCU's odometry) as an upstream.
SIMULATOR = "sim"
#: A report of an input stamped this far after the simulator's time is refused.
MAX_AHEAD_NS = 1_000_000_000


@dataclasses.dataclass
class _Participant:
    pace: messages.Pace | None = None
    blocked_since_s: float | None = None  # wall time it started blocking the current step
    skipped: bool = False  # timed out: not waited for until it reports something new
    left: bool = False


def _content(pace: messages.Pace) -> tuple:
    return (pace.hold_ns, pace.sent_key, pace.sent_ns, pace.upstream, pace.handled_ns, pace.window_ns,
            pace.leaving)


@dataclasses.dataclass(frozen=True)
class Verdict:
    """Whether the simulator may step now and, if not, who holds it and why."""

    go: bool
    holder: str = ""
    reason: str = ""


class Lockstep:
    """The participants the simulator waits for and their latest word."""

    def __init__(self, participants: tuple[str, ...], timeout_s: float = 5.0) -> None:
        self.timeout_s = timeout_s
        self.participants = {name: _Participant() for name in participants}
        self.sim_sent_ns = 0  # stamp of the newest odometry the simulated MCU sent
        self.timeouts: list[str] = []  # "name: reason" of every participant skipped for silence

    def on_pace(self, pace: messages.Pace, now_ns: int | None = None) -> bool:
        """A participant's report (False if refused); reports of names not waited for are ignored.
        A report that claims to have sent or handled something more than MAX_AHEAD_NS after the
        simulator's time ``now_ns`` is refused: nothing in the loop can come from the future."""
        if now_ns is not None and max(pace.sent_ns, pace.handled_ns) > now_ns + MAX_AHEAD_NS:
            return False
        state = self.participants.get(pace.participant)
        if state is None:
            return True
        if state.pace is None or _content(state.pace) != _content(pace):
            state.skipped = False  # it moved: wait for it again
            state.blocked_since_s = None
        state.pace = pace
        state.left = pace.leaving
        return True

    def missing(self) -> list[str]:
        """Participants that have not reported yet (the simulator does not start without them)."""
        return sorted(name for name, s in self.participants.items() if s.pace is None and not s.skipped)

    def give_up_waiting(self, name: str, why: str) -> None:
        """Stop waiting for ``name`` (it never came) until it reports."""
        state = self.participants[name]
        state.skipped = True
        self.timeouts.append(f"{name}: {why}")

    def _sent_on(self, upstream: str) -> int:
        if upstream == SIMULATOR:
            return self.sim_sent_ns
        return max((s.pace.sent_ns for s in self.participants.values()
                    if s.pace is not None and s.pace.sent_key == upstream and not s.left), default=0)

    def _holds(self, pace: messages.Pace, t_ns: int) -> str | None:
        if t_ns > pace.hold_ns:
            return f"holds at {pace.hold_ns / 1e9:.3f} s"
        if pace.upstream:
            sent = self._sent_on(pace.upstream)
            if sent > pace.handled_ns and t_ns > sent + pace.window_ns:
                return f"has not handled {pace.upstream}'s input at {sent / 1e9:.3f} s"
        return None

    def verdict(self, t_ns: int, wall_s: float) -> Verdict:
        """May the simulator step to ``t_ns`` at wall time ``wall_s``?"""
        for name, state in self.participants.items():
            if state.pace is None or state.skipped or state.left:
                continue
            reason = self._holds(state.pace, t_ns)
            if reason is None:
                state.blocked_since_s = None
                continue
            if state.blocked_since_s is None:
                state.blocked_since_s = wall_s
            if wall_s - state.blocked_since_s > self.timeout_s:
                self.give_up_waiting(name, f"{reason} for {self.timeout_s:.1f} s")
                continue
            return Verdict(False, name, reason)
        return Verdict(True)


class LagMeter:
    """How far sim time had gone past each input when the loop was done with it, per consumer: the
    driver's lag is from the MCU's odometry to the command answering it at the driver, the
    planner's from a camera frame to the planner taking it (its reorder window included). Under
    lockstep the first is 0 by construction; free-running, it is what the pipeline lags by."""

    def __init__(self, keep: int = 100_000) -> None:
        self._pending: dict[str, collections.deque[int]] = collections.defaultdict(collections.deque)  # by key
        self._sent: dict[str, int] = {}
        self._lags_ns: dict[str, collections.deque[int]] = collections.defaultdict(
            lambda: collections.deque(maxlen=keep))

    def on_sent(self, stamp_ns: int, key: str = SIMULATOR) -> None:
        """An input stamped ``stamp_ns`` went into the loop on ``key``."""
        pending = self._pending[key]
        if not pending or stamp_ns > pending[-1]:
            pending.append(stamp_ns)
            if len(pending) > 10_000:  # nobody consumes it: forget the oldest
                pending.popleft()

    def on_pace(self, pace: messages.Pace, now_ns: int) -> None:
        """A participant's report at sim time ``now_ns``."""
        if pace.sent_key and pace.sent_ns and pace.sent_ns != self._sent.get(pace.participant):
            self._sent[pace.participant] = pace.sent_ns
            self.on_sent(pace.sent_ns, pace.sent_key)
        if pace.upstream:
            pending = self._pending[pace.upstream]
            while pending and pending[0] <= pace.handled_ns:
                self._lags_ns[pace.participant].append(max(0, now_ns - pending.popleft()))

    def percentiles_ms(self, consumer: str) -> tuple[float, float, int] | None:
        """(p50, p99, count) of a consumer's lag in ms of sim time, None before any."""
        lags = self._lags_ns.get(consumer)
        if not lags:
            return None
        values = np.asarray(lags, dtype=np.float64) / 1e6
        return float(np.percentile(values, 50)), float(np.percentile(values, 99)), len(values)

    def summary(self) -> dict[str, str]:
        """``<consumer>_lag_ms`` → "p50/p99" for the status service."""
        out = {}
        for consumer in sorted(self._lags_ns):
            stats = self.percentiles_ms(consumer)
            if stats is not None:
                out[f"{consumer}_lag_ms"] = f"{stats[0]:.1f}/{stats[1]:.1f}"
        return out
