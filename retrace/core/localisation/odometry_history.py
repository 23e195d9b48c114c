"""The last odometry poses by stamp, to find where the robot was when a camera frame was taken.

A frame reaches the planner some time after its stamp (camera latency, a network hop), by which
time newer odometry has come. Pure: stamps in, poses out, no clock.
"""

from __future__ import annotations

import bisect
import collections
import dataclasses

from retrace.core.angles import wrap_angle
from retrace.core.localisation.se2 import Pose

#: Odometry messages kept (1.3 s at 50 Hz): a frame older than that is judged at the oldest.
DEFAULT_LENGTH = 64


@dataclasses.dataclass(frozen=True)
class PoseAt:
    """The pose at a stamp, the tag stored with the odometry message after it, and how it was found:
    ``interpolated``, ``newest`` (the stamp is at or after every message: not extrapolated) or
    ``oldest`` (the stamp is before every message kept)."""

    pose: Pose
    tag: int
    found: str


class OdometryHistory:
    """Stamped poses in increasing stamp order, each with an integer tag (e.g. the path segment)."""

    def __init__(self, length: int = DEFAULT_LENGTH) -> None:
        self._entries: collections.deque[tuple[int, Pose, int]] = collections.deque(maxlen=length)

    def __len__(self) -> int:
        return len(self._entries)

    def append(self, stamp_ns: int, pose: Pose, tag: int = 0) -> bool:
        """Keep one message; False (and nothing kept) for one not newer than the last."""
        if self._entries and stamp_ns <= self._entries[-1][0]:
            return False
        self._entries.append((stamp_ns, pose, tag))
        return True

    def pose_at(self, stamp_ns: int) -> PoseAt | None:
        """The pose at ``stamp_ns``: linear between the messages around it (yaw the short way),
        clamped to the newest or oldest outside them; None when nothing is kept."""
        entries = self._entries
        if not entries:
            return None
        if stamp_ns >= entries[-1][0]:
            return PoseAt(entries[-1][1], entries[-1][2], "newest")
        if stamp_ns < entries[0][0]:
            return PoseAt(entries[0][1], entries[0][2], "oldest")
        i = bisect.bisect_right([entry[0] for entry in entries], stamp_ns)  # t[i−1] ≤ stamp < t[i]
        (t0, p0, _), (t1, p1, tag) = entries[i - 1], entries[i]
        f = (stamp_ns - t0) / (t1 - t0)
        pose = (p0[0] + f * (p1[0] - p0[0]), p0[1] + f * (p1[1] - p0[1]),
                wrap_angle(p0[2] + f * wrap_angle(p1[2] - p0[2])))
        return PoseAt(pose, tag, "interpolated")
