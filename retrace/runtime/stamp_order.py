"""Stamp-ordered delivery, for a node that asks for it (the planner's teach and repeat): odometry
at once, each camera frame right after the first odometry a reorder window past its stamp
(:class:`~retrace.core.localisation.input_order.InputOrder`), whatever arrived first.

Each time the loop looks, the two queues' messages are merged by stamp (odometry first on a tie),
each stamp is checked against absurd jumps if asked (:class:`~retrace.core.freshness.StampJumps`),
and the order turns them into the events the node handles: ``Odometry`` (take it now) and
``Frame`` (take it now; marked late or skipped where it had to be).
"""

from __future__ import annotations

import logging
from typing import Generic, TypeVar

from retrace import messages
from retrace.bus.session import Counters
from retrace.core.freshness import StampJumps
from retrace.core.localisation.input_order import Frame, InputOrder, Odometry
from retrace.runtime.inputs import Input

F = TypeVar("F", bound=messages.Message)
O = TypeVar("O", bound=messages.Message)  # noqa: E741


def merged_by_stamp(odoms: list[O], frames: list[F]) -> list[O | F]:
    """Two arrival-ordered lists as one, the smaller stamp first (odometry first on a tie)."""
    out: list[O | F] = []
    i = j = 0
    while i < len(odoms) or j < len(frames):
        if j >= len(frames) or (i < len(odoms) and odoms[i].stamp_ns <= frames[j].stamp_ns):
            out.append(odoms[i])
            i += 1
        else:
            out.append(frames[j])
            j += 1
    return out


class StampOrder(Generic[O, F]):
    """The events of two queued inputs, odometry and frames, in the order a node handles them."""

    def __init__(self, odometry: Input[O], frames: Input[F], window_ns: int, max_waiting: int,
                 counters: Counters, log: logging.Logger, max_stamp_jump_ns: int | None = None) -> None:
        self.odometry_in, self.frames_in = odometry, frames
        self.order: InputOrder[O | F] = InputOrder(window_ns, max_waiting)
        self.counters, self.log = counters, log
        self.guards = (None if max_stamp_jump_ns is None
                       else (StampJumps(max_stamp_jump_ns), StampJumps(max_stamp_jump_ns)))

    @property
    def waiting(self) -> int:
        """Frames waiting for their odometry."""
        return self.order.waiting

    def take(self) -> list[Odometry[O] | Frame[F]]:
        """Every event the messages queued now give, in order."""
        events: list = []
        for message in merged_by_stamp(self.odometry_in.take_all(), self.frames_in.take_all()):
            is_odom = isinstance(message, self.odometry_in.cls)
            if self.guards is not None and not self._stamp_ok(message, is_odom):
                continue
            if is_odom:
                events += self.order.odometry(message.stamp_ns, message)
            else:
                self.counters.add("frames_received")
                events += self.order.frame(message.stamp_ns, message)
        return events

    def _stamp_ok(self, message: messages.Message, is_odom: bool) -> bool:
        assert self.guards is not None
        guard = self.guards[0] if is_odom else self.guards[1]
        what = "odometry" if is_odom else "frame"
        verdict = guard.offer(message.stamp_ns)
        if verdict == "hold":
            self.counters.add("stamp_jumps_held")
            self.log.warning("%s stamped %.3f s, far from the last one (%.3f s): ignored unless the next agree",
                             what, message.stamp_ns / 1e9, guard.last_ns / 1e9)
            return False
        if verdict == "jump":
            self.counters.add("stamp_jumps_taken")
            self.log.warning("%s stamps jumped to %.3f s and went on from there", what, message.stamp_ns / 1e9)
        return True
