"""What the exports (Foxglove, rosbag2) share: the retrace message a recorded payload holds, and
the trail of poses a path shows (once a second of recorded time, thinned when it grows long)."""

from __future__ import annotations

from typing import Generic, TypeVar

from retrace import messages
from retrace.recording import schemas
from retrace.recording.reader import RecordedMessage

PATH_PERIOD_NS = 1_000_000_000
PATH_MAX_POSES = 2000
P = TypeVar("P")


def decoded(m: RecordedMessage) -> messages.Message | None:
    """The retrace message of a recorded msgpack payload; None if it is not one (or is invalid)."""
    cls = schemas.message_class(m.channel.schema_name) or messages.MESSAGE_TYPES.get(messages.peek_type(m.data) or "")
    if cls is None or m.channel.message_encoding != schemas.MESSAGE_ENCODING:
        return None
    try:
        return messages.decode(cls, m.data)
    except messages.MessageError:
        return None


class Trail(Generic[P]):
    """Poses of one stream so far; ``add`` says when a path of them is due."""

    def __init__(self) -> None:
        self.poses: list[P] = []
        self._last_ns: int | None = None

    def add(self, pose: P, log_time_ns: int) -> bool:
        """Keep ``pose``; True once a period of log time has passed since the last path."""
        self.poses.append(pose)
        if len(self.poses) > PATH_MAX_POSES:
            del self.poses[::2]  # keep the whole route, at a coarser spacing
        if self._last_ns is None or log_time_ns - self._last_ns >= PATH_PERIOD_NS:
            self._last_ns = log_time_ns
            return True
        return False
