"""``retrace export --foxglove``: a recording rewritten in schemas Foxglove decodes.

Foxglove does not decode msgpack (zenoh-mcap.md §6.1), so each message is re-logged through the
``foxglove-sdk``: images as ``foxglove.RawImage`` / ``foxglove.CompressedImage``, poses
(odometry, ground truth, planner references) as ``foxglove.PoseInFrame`` on ``<key>/pose``,
their trajectories as ``foxglove.PosesInFrame`` on ``<key>/path`` (once a second of recorded
time), and every non-image message as JSON on its own key, so its numeric fields are series
in the Plot panel. Log times are the recorded log times; message timestamps are the stamps.
"""

from __future__ import annotations

import dataclasses
import math
from collections import defaultdict
from pathlib import Path
from typing import Any

from retrace import messages
from retrace.recording.exported import Trail, decoded
from retrace.recording.reader import RecordingReader


@dataclasses.dataclass(frozen=True)
class ExportReport:
    """How many messages went out per exported channel, and what was skipped."""

    output: Path
    channels: dict[str, int]
    skipped: dict[str, int]
    problems: tuple[str, ...]


def _quaternion(yaw_rad: float) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a rotation by ``yaw_rad`` about z."""
    return 0.0, 0.0, math.sin(yaw_rad / 2.0), math.cos(yaw_rad / 2.0)


def pose_of(message: messages.Message) -> tuple[str, float, float, float] | None:
    """(frame, x, y, yaw) of messages that carry a planar pose; None for the others."""
    if isinstance(message, messages.WheelOdometry | messages.Reference):
        return message.frame_id or "odom", message.x_m, message.y_m, message.yaw_rad
    if isinstance(message, messages.GroundTruth):
        return message.frame_id or "world", message.x_m, message.y_m, message.yaw_rad
    return None


def json_fields(message: messages.Message) -> dict[str, Any]:
    """The message's fields as JSON values: bytes fields become their length."""
    out: dict[str, Any] = {"type": message.SCHEMA}
    for name, value in message.to_dict().items():
        if isinstance(value, bytes):
            out[f"{name}_bytes"] = len(value)
        elif isinstance(value, tuple):
            out[name] = list(value)
        else:
            out[name] = value
    return out


def export_foxglove(source: str | Path, output: str | Path, *, overwrite: bool = False) -> ExportReport:
    """Write ``output``: every decodable message of ``source`` in Foxglove schemas."""
    import foxglove
    from foxglove.channels import (
        CompressedImageChannel,
        PoseInFrameChannel,
        PosesInFrameChannel,
        RawImageChannel,
    )
    from foxglove.messages import (
        CompressedImage,
        Pose,
        PoseInFrame,
        PosesInFrame,
        Quaternion,
        RawImage,
        Timestamp,
        Vector3,
    )

    def stamp(ns: int) -> Timestamp:
        return Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)

    def pose(x: float, y: float, yaw: float) -> Pose:
        qx, qy, qz, qw = _quaternion(yaw)
        return Pose(position=Vector3(x=x, y=y, z=0.0), orientation=Quaternion(x=qx, y=qy, z=qz, w=qw))

    output = Path(output)
    reader = RecordingReader(source)
    context = foxglove.Context()
    writer = foxglove.open_mcap(str(output), allow_overwrite=overwrite, context=context)
    channels: dict[str, Any] = {}
    counts: dict[str, int] = defaultdict(int)
    skipped: dict[str, int] = defaultdict(int)
    trails: dict[str, Trail[Pose]] = defaultdict(Trail)

    def channel(topic: str, factory: Any) -> Any:
        if topic not in channels:
            channels[topic] = factory(topic, context=context)
        return channels[topic]

    try:
        for m in reader.messages():
            msg = decoded(m)
            if msg is None:
                skipped[m.topic] += 1
                continue
            t = m.log_time_ns
            if isinstance(msg, messages.Image):
                if msg.encoding == "jpeg":
                    channel(m.topic, CompressedImageChannel).log(
                        CompressedImage(timestamp=stamp(msg.stamp_ns), frame_id=msg.frame_id, format="jpeg",
                                        data=msg.data), log_time=t)
                else:
                    channels_per_px = messages.IMAGE_ENCODINGS[msg.encoding]
                    channel(m.topic, RawImageChannel).log(
                        RawImage(timestamp=stamp(msg.stamp_ns), frame_id=msg.frame_id, width=msg.width,
                                 height=msg.height, encoding=msg.encoding, step=msg.width * channels_per_px,
                                 data=msg.data), log_time=t)
                counts[m.topic] += 1
                continue
            channel(m.topic, foxglove.Channel).log(json_fields(msg), log_time=t)
            counts[m.topic] += 1
            planar = pose_of(msg)
            if planar is None:
                continue
            frame, x, y, yaw = planar
            p = pose(x, y, yaw)
            channel(f"{m.topic}/pose", PoseInFrameChannel).log(
                PoseInFrame(timestamp=stamp(msg.stamp_ns), frame_id=frame, pose=p), log_time=t)
            counts[f"{m.topic}/pose"] += 1
            trail = trails[m.topic]
            if trail.add(p, t):
                channel(f"{m.topic}/path", PosesInFrameChannel).log(
                    PosesInFrame(timestamp=stamp(msg.stamp_ns), frame_id=frame, poses=list(trail.poses)), log_time=t)
                counts[f"{m.topic}/path"] += 1
    finally:
        writer.close()
    return ExportReport(output, dict(counts), dict(skipped), tuple(str(p) for p in reader.problems))
