"""A process's side of lockstep simulation: what it tells the simulator on ``sim/pace``.

Only under ``--sim-time`` (a robot's clock is not held for anyone). A report goes out whenever
it changes, and again every HEARTBEAT_S of wall time, so that a simulator started later learns
where everyone stands; ``leave()`` (called by ProcessRuntime.close) releases the simulator.
The simulator waits only for the participants named in its ``--lockstep`` option.
"""

from __future__ import annotations

import dataclasses
import threading
from typing import TYPE_CHECKING

from retrace import messages
from retrace.bus import keys

if TYPE_CHECKING:
    from retrace.runtime.process import ProcessRuntime

HEARTBEAT_S = 0.5


class PaceReporter:
    """Holds, sends and handled-stamps of one participant, published on change."""

    def __init__(self, runtime: ProcessRuntime, *, sent_key: str = "", upstream: str = "", window_ns: int = 0,
                 hold_ns: int = messages.NO_HOLD_NS, announce: bool = True) -> None:
        self.runtime = runtime
        self.enabled = runtime.sim_time
        self._lock = threading.Lock()
        self._pace = messages.Pace(0, 0, "", runtime.name, hold_ns, sent_key, 0, upstream, 0, window_ns)
        self._pub = (runtime.bus.publisher(keys.sim_pace(runtime.name), messages.Pace, command=True)
                     if self.enabled else None)
        self._announced = False
        if self.enabled:
            runtime.on_close(self.leave)
            if announce:
                self.announce()

    def announce(self) -> None:
        """Join: from now on the simulator may wait for this participant (it waits, at its start,
        for every one it was told to)."""
        if not self.enabled or self._announced:
            return
        self._announced = True
        self._publish()
        threading.Thread(target=self._heartbeat, name="pace-heartbeat", daemon=True).start()

    def update(self, *, hold_ns: int | None = None, sent_ns: int | None = None,
               handled_ns: int | None = None) -> None:
        """Change what this participant reports (None: unchanged) and publish it if it changed."""
        if not self.enabled:
            return
        with self._lock:
            p = self._pace
            new = dataclasses.replace(
                p, hold_ns=p.hold_ns if hold_ns is None else hold_ns,
                sent_ns=p.sent_ns if sent_ns is None else max(p.sent_ns, sent_ns),
                handled_ns=p.handled_ns if handled_ns is None else max(p.handled_ns, handled_ns))
            if new == p:
                return
            self._pace = new
        if self._announced:
            self._publish()

    def leave(self) -> None:
        """Tell the simulator not to wait for this process any more."""
        if not self.enabled or self._pace.leaving or not self._announced:
            return
        with self._lock:
            self._pace = dataclasses.replace(self._pace, hold_ns=messages.NO_HOLD_NS, leaving=True)
        self._publish()

    def _publish(self) -> None:
        assert self._pub is not None
        with self._lock:
            self._pub.put(dataclasses.replace(self._pace, seq=self._pub.next_seq(), stamp_ns=self.runtime.now_ns()))

    def _heartbeat(self) -> None:
        while not self.runtime.stop_event.wait(HEARTBEAT_S):
            if self._pace.leaving:
                return
            try:
                self._publish()
            except Exception:  # the session closed under us: the process is stopping
                return
