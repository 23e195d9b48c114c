"""``retrace export --ros2 OUT REC``: a recording rewritten as a rosbag2 folder (``metadata.yaml``
and one MCAP file with ``ros2msg`` schemas and CDR messages) that ``ros2 bag`` and Foxglove open.

Each key becomes a ROS topic: the key under the robot's namespace, ``retrace/<robot>/odom`` →
``/odom`` (under ``--namespace`` if given). Messages map to ROS types:

* camera images → sensor_msgs/Image (mono8, bgr8) or sensor_msgs/CompressedImage on
  ``<topic>/compressed`` (JPEG);
* odometry → nav_msgs/Odometry; commands (``cmd_vel``, ``cmd_vel/<controller>``) →
  geometry_msgs/TwistStamped;
* planner references → geometry_msgs/PoseStamped, and nav_msgs/Path of the references so far on
  ``<topic>/path`` once a second of recorded time; ground truth → geometry_msgs/PoseStamped.

Header stamps are the messages' own stamps; each message's bag timestamp is its recorded log time.
Other streams have no ROS counterpart here and are listed as skipped. The folder is written
next to OUT and moved into place when complete, so a failed export leaves nothing behind.
"""

from __future__ import annotations

import dataclasses
import os
import re
import shutil
import tempfile
from collections import defaultdict
from pathlib import Path
from typing import Any

from rosbags.rosbag2 import StoragePlugin, Writer

from retrace import messages
from retrace.bus.keys import ROOT
from retrace.recording.exported import Trail, decoded
from retrace.recording.reader import RecordingReader
from retrace.ros2 import convert, names, types

METADATA = "metadata.yaml"
_NOT_IN_NAME = re.compile(r"[^A-Za-z0-9_/]")


class ExportError(OSError):
    """The rosbag2 folder cannot be written; the text says why (nothing was left behind)."""


@dataclasses.dataclass(frozen=True)
class Ros2ExportReport:
    """Messages written per ROS topic (with its type), and what had no ROS counterpart."""

    output: Path
    topics: dict[str, tuple[str, int]]
    skipped: dict[str, int]
    problems: tuple[str, ...]


def ros_topic(key: str, namespace: str = "") -> str:
    """The ROS topic of a retrace key: the stream under ``retrace/<robot>/``, characters ROS
    names do not allow replaced by ``_``, under ``namespace``."""
    parts = key.split("/")
    stream = "/".join(parts[2:]) if len(parts) > 2 and parts[0] == ROOT else key
    chunks = [c if not c[:1].isdigit() else f"_{c}" for c in _NOT_IN_NAME.sub("_", stream).split("/") if c]
    return names.qualified_name(namespace or "/", "/".join(chunks) or "unnamed")


def ros_messages(message: messages.Message, topic: str, trails: dict[str, Trail[Any]],
                 log_time_ns: int) -> list[tuple[str, Any]]:
    """(topic, ROS message) pairs for one retrace message; [] when it has no ROS counterpart."""
    if isinstance(message, messages.Image):
        ros = convert.image_to_ros(message)
        return [(f"{topic}/compressed" if message.encoding == "jpeg" else topic, ros)]
    if isinstance(message, messages.WheelOdometry):
        return [(topic, convert.odometry_to_ros(message))]
    if isinstance(message, messages.VelocityCommand):
        return [(topic, convert.twist_stamped(message.vx_mps, message.omega_radps, message.stamp_ns,
                                              message.frame_id or convert.BASE_FRAME))]
    if isinstance(message, messages.GroundTruth):
        return [(topic, convert.pose_stamped(message.stamp_ns, message.frame_id or "world", message.x_m,
                                             message.y_m, message.yaw_rad))]
    if isinstance(message, messages.Reference):
        frame = message.frame_id or convert.ODOM_FRAME
        pose = convert.pose_stamped(message.stamp_ns, frame, message.x_m, message.y_m, message.yaw_rad)
        out = [(topic, pose)]
        trail = trails[topic]
        if trail.add(pose, log_time_ns):
            out.append((f"{topic}/path", convert.path(message.stamp_ns, frame, list(trail.poses))))
        return out
    return []


def export_ros2(source: str | Path, output: str | Path, *, namespace: str = "",
                overwrite: bool = False) -> Ros2ExportReport:
    """Write the rosbag2 folder ``output`` from the recording ``source``."""
    output = Path(output)
    if output.exists() and not (overwrite and (output / METADATA).is_file()):
        raise ExportError(f"{output} exists" + (" and is not a rosbag2 folder: not replaced" if overwrite
                                               else " (--force replaces a rosbag2 folder)"))
    reader = RecordingReader(source)
    output.parent.mkdir(parents=True, exist_ok=True)
    staging = Path(tempfile.mkdtemp(prefix=f".{output.name}.", dir=output.parent))
    try:
        counts = _write(reader, staging / output.name, namespace)
        if output.exists():
            shutil.rmtree(output)
        os.replace(staging / output.name, output)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    topics, skipped = counts
    return Ros2ExportReport(output, topics, skipped, tuple(str(p) for p in reader.problems))


def _write(reader: RecordingReader, path: Path, namespace: str) -> tuple[dict[str, tuple[str, int]], dict[str, int]]:
    connections: dict[str, Any] = {}
    written: dict[str, int] = defaultdict(int)
    skipped: dict[str, int] = defaultdict(int)
    trails: dict[str, Trail[Any]] = defaultdict(Trail)
    with Writer(path, version=9, storage_plugin=StoragePlugin.MCAP) as writer:
        for m in reader.messages():
            message = decoded(m)
            pairs = [] if message is None else ros_messages(message, ros_topic(m.topic, namespace), trails,
                                                             m.log_time_ns)
            if not pairs:
                skipped[m.topic] += 1
                continue
            for topic, ros in pairs:
                if topic not in connections:
                    connections[topic] = writer.add_connection(topic, ros.__msgtype__, typestore=types.typestore())
                writer.write(connections[topic], m.log_time_ns, types.serialize(ros))
                written[topic] += 1
    return {t: (c.msgtype, written[t]) for t, c in connections.items()}, dict(skipped)
