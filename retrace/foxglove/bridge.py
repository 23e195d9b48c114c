"""retrace messages → Foxglove channels, schemas and transforms (for `retrace view` and the export).

:class:`FoxgloveBridge` takes each message with the stream it came on and logs, on a Foxglove
context (a WebSocket server, an MCAP file, or both):

- camera frames as ``foxglove.RawImage`` (``foxglove.CompressedImage`` for JPEG);
- every other message as JSON on its own topic, with a JSON schema generated from its dataclass,
  so its numbers are series in the Plot panel;
- ``/tf`` (``foxglove.FrameTransforms``): ``world → odom`` (fixed where the first ground-truth
  pose meets the odometry; the identity on a robot without ground truth), ``odom → base_link``
  from each odometry message, ``odom → route`` from each planner correction;
- ``PoseInFrame`` and a once-a-second ``PosesInFrame`` trail for odometry, ground truth and the
  reference; the planner's belief on the route; the taught route (keyframes, path, thumbnails)
  and the keyframe each frame matched, as images;
- process log lines (``log``) as ``foxglove.Log`` on ``/log`` for the Log panel.

Log time and publish time are the message's own stamp, so everything is on the robot's clock
(sim time in a simulation), the clock the message stamps and the Foxglove timeline share.
"""

from __future__ import annotations

import json
import math
import threading
from collections import defaultdict
from collections.abc import Callable
from typing import Any

import foxglove
import foxglove.messages as fm
import numpy as np
from foxglove.channels import (
    CompressedImageChannel,
    FrameTransformsChannel,
    LogChannel,
    PoseInFrameChannel,
    PosesInFrameChannel,
    RawImageChannel,
    SceneUpdateChannel,
)

from retrace import messages
from retrace.core.localisation.path import TaughtPath
from retrace.core.localisation.se2 import Pose, frame_in
from retrace.foxglove import topics
from retrace.foxglove.route_scene import keyframe_poses, pose, route_scene
from retrace.recording import schemas
from retrace.route.format import Route, RouteError

#: Trails are sent once a second of stamp time, with at most this many poses (thinned by half).
PATH_PERIOD_NS = 1_000_000_000
PATH_MAX_POSES = 2000
#: ``world → odom`` is sent again this often (stamp time), for viewers that join late.
WORLD_TF_PERIOD_NS = 1_000_000_000
#: Ground truth and odometry this close in stamp align the two frames.
ALIGN_MAX_GAP_NS = 50_000_000
#: Odometry this long without any ground truth: a real robot, ``world`` is ``odom`` at the start.
NO_TRUTH_AFTER_NS = 1_000_000_000
#: Foxglove's log levels by Python's level name.
LOG_LEVELS = {"DEBUG": fm.LogLevel.Debug, "INFO": fm.LogLevel.Info, "WARNING": fm.LogLevel.Warning,
              "ERROR": fm.LogLevel.Error, "CRITICAL": fm.LogLevel.Fatal}


def timestamp(ns: int) -> fm.Timestamp:
    """A Foxglove timestamp of ``ns`` (negative stamps are clamped to 0)."""
    ns = max(0, int(ns))
    return fm.Timestamp(sec=ns // 1_000_000_000, nsec=ns % 1_000_000_000)


def json_fields(message: messages.Message) -> dict[str, Any]:
    """The message's fields as JSON values: bytes fields become their length (``<name>_bytes``)."""
    out: dict[str, Any] = {"type": message.SCHEMA}
    for name, value in message.to_dict().items():
        if isinstance(value, bytes):
            out[f"{name}_bytes"] = len(value)
        elif isinstance(value, tuple):
            out[name] = list(value)
        else:
            out[name] = value
    return out


def json_schema(cls: type[messages.Message]) -> dict[str, Any]:
    """JSON schema of :func:`json_fields`' output for ``cls`` (the recording's schema, bytes as lengths)."""
    schema = schemas.json_schema(cls)
    properties = dict(schema["properties"])
    required = list(schema["required"])
    for name, tp, _ in cls.fields_spec():
        if tp is bytes:
            properties.pop(name)
            properties[f"{name}_bytes"] = {"type": "integer", "description": f"length of {name} in bytes"}
            required = [f"{name}_bytes" if r == name else r for r in required]
    required.remove("v")
    properties.pop("v")
    return {**schema, "properties": properties, "required": required}


def transform(parent: str, child: str, at: Pose, stamp_ns: int) -> fm.FrameTransform:
    """The Foxglove transform of a planar pose ``at`` of ``child`` in ``parent``."""
    x, y, yaw = at
    return fm.FrameTransform(timestamp=timestamp(stamp_ns), parent_frame_id=parent, child_frame_id=child,
                             translation=fm.Vector3(x=x, y=y, z=0.0),
                             rotation=fm.Quaternion(x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2)))


class FoxgloveBridge:
    """Logs retrace messages on a Foxglove context; thread-safe (Zenoh calls it from many threads)."""

    def __init__(self, context: foxglove.Context, route: Route | None = None, *, thumbnails: bool = True,
                 find_route: Callable[[str], Route | None] | None = None) -> None:
        self.context = context
        self.thumbnails = thumbnails
        self.find_route = find_route
        self.counts: dict[str, int] = defaultdict(int)
        self.skipped: dict[str, int] = defaultdict(int)
        self.latest_stamp_ns = 0
        self._channels: dict[str, Any] = {}
        self._lock = threading.RLock()
        self._odometry: tuple[int, Pose] | None = None
        self._first_odometry_ns: int | None = None
        self._truth_seen = False
        self._world_odom: Pose | None = None
        self._world_tf_at_ns = -WORLD_TF_PERIOD_NS
        self._trails: dict[str, list[fm.Pose]] = defaultdict(list)
        self._trail_at_ns: dict[str, int] = {}
        self._route: Route | None = None
        self._path: TaughtPath | None = None
        self._route_pending = False
        self._route_tried: set[str] = set()
        self._keyframe_images: dict[int, np.ndarray | None] = {}
        if route is not None:
            self.set_route(route)

    # ------------------------------------------------------------------ channels
    def _channel(self, name: str, factory: Callable[..., Any]) -> Any:
        channel = self._channels.get(name)
        if channel is None:
            channel = self._channels[name] = factory(name, context=self.context)
        return channel

    def _log_json(self, name: str, message: messages.Message) -> None:
        cls = type(message)

        def make(topic: str, context: foxglove.Context) -> foxglove.Channel:
            schema = foxglove.Schema(name=cls.schema_name(), encoding="jsonschema",
                                     data=json.dumps(json_schema(cls)).encode())
            return foxglove.Channel(topic, schema=schema, message_encoding="json", context=context)

        self._log(name, make, json_fields(message), message.stamp_ns)

    def _log(self, name: str, factory: Callable[..., Any], message: Any, stamp_ns: int) -> None:
        # The log time is the stamp; the SDK writes it as the publish time too.
        self._channel(name, factory).log(message, log_time=max(0, stamp_ns))
        self.counts[name] += 1

    # ------------------------------------------------------------------ route
    def set_route(self, route: Route) -> None:
        """Draw ``route`` (sent at the next message's stamp, and again by :meth:`resend_latched`)."""
        with self._lock:
            self._route = route
            self._path = TaughtPath(route.poses, route.config.turning_distance_m) if len(route.keyframes) >= 2 else None
            self._keyframe_images.clear()
            self._route_pending = True

    @property
    def route(self) -> Route | None:
        """The route being drawn (None before one is known)."""
        return self._route

    def resend_latched(self) -> None:
        """Send the route again at the newest stamp (a live viewer that subscribed late needs it)."""
        with self._lock:
            if self._route is not None:
                self._route_pending = True
                self._send_route(self.latest_stamp_ns)

    def _send_route(self, stamp_ns: int) -> None:
        if not self._route_pending or self._route is None:
            return
        self._route_pending = False
        at = timestamp(stamp_ns)
        self._log(topics.ROUTE_KEYFRAMES, PosesInFrameChannel, keyframe_poses(self._route, at), stamp_ns)
        self._log(topics.ROUTE_SCENE, SceneUpdateChannel, route_scene(self._route, at, self.thumbnails), stamp_ns)

    def _keyframe_image(self, index: int, stamp_ns: int) -> fm.RawImage | None:
        if self._route is None or not 0 <= index < len(self._route.keyframes):
            return None
        if index not in self._keyframe_images:
            try:
                self._keyframe_images[index] = self._route.read_image(self._route.keyframes[index])
            except RouteError:
                self._keyframe_images[index] = None
        image = self._keyframe_images[index]
        if image is None:
            return None
        colour = image.ndim == 3
        return fm.RawImage(timestamp=timestamp(stamp_ns), frame_id=f"keyframe/{index}", width=image.shape[1],
                           height=image.shape[0], encoding="bgr8" if colour else "mono8",
                           step=image.shape[1] * (3 if colour else 1), data=image.tobytes())

    # ------------------------------------------------------------------ messages
    def add(self, stream: str, message: messages.Message) -> None:
        """Log one message that came on ``stream`` (a key relative to the robot's namespace)."""
        with self._lock:
            stamp_ns = message.stamp_ns
            self.latest_stamp_ns = max(self.latest_stamp_ns, stamp_ns)
            self._send_route(stamp_ns)
            name = topics.topic(stream)
            if isinstance(message, messages.Image):
                self._add_image(name, message)
                return
            if isinstance(message, messages.LogRecord):
                self._log(topics.LOG, LogChannel, fm.Log(
                    timestamp=timestamp(stamp_ns), level=LOG_LEVELS.get(message.level, fm.LogLevel.Unknown),
                    message=message.text, name=message.process, file=message.logger), stamp_ns)
                return
            self._log_json(name, message)
            if isinstance(message, messages.WheelOdometry):
                self._add_odometry(stream, message)
            elif isinstance(message, messages.GroundTruth):
                self._add_truth(stream, message)
            elif isinstance(message, messages.Reference):
                self._add_pose(stream, message.frame_id or topics.ODOM, (message.x_m, message.y_m, message.yaw_rad),
                               stamp_ns)
            elif isinstance(message, messages.Correction):
                self._add_correction(message)
            elif isinstance(message, messages.PlannerState):
                self._maybe_find_route(message.route)

    def _add_image(self, name: str, image: messages.Image) -> None:
        at = timestamp(image.stamp_ns)
        if image.encoding == "jpeg":
            self._log(name, CompressedImageChannel, fm.CompressedImage(
                timestamp=at, frame_id=image.frame_id, format="jpeg", data=image.data), image.stamp_ns)
        else:
            channels = messages.IMAGE_ENCODINGS[image.encoding]
            self._log(name, RawImageChannel, fm.RawImage(
                timestamp=at, frame_id=image.frame_id, width=image.width, height=image.height,
                encoding=image.encoding, step=image.width * channels, data=image.data), image.stamp_ns)

    def _add_pose(self, stream: str, frame: str, at: Pose, stamp_ns: int) -> None:
        p = pose(*at)
        self._log(topics.pose_topic(stream), PoseInFrameChannel,
                  fm.PoseInFrame(timestamp=timestamp(stamp_ns), frame_id=frame, pose=p), stamp_ns)
        trail = self._trails[stream]
        trail.append(p)
        if len(trail) > PATH_MAX_POSES:
            del trail[::2]  # the whole run, at a coarser spacing
        if stamp_ns - self._trail_at_ns.get(stream, -PATH_PERIOD_NS) >= PATH_PERIOD_NS:
            self._trail_at_ns[stream] = stamp_ns
            self._log(topics.path_topic(stream), PosesInFrameChannel,
                      fm.PosesInFrame(timestamp=timestamp(stamp_ns), frame_id=frame, poses=list(trail)), stamp_ns)

    def _transforms(self, stamp_ns: int, *items: fm.FrameTransform) -> None:
        self._log(topics.TF, FrameTransformsChannel, fm.FrameTransforms(transforms=list(items)), stamp_ns)

    def _add_odometry(self, stream: str, odom: messages.WheelOdometry) -> None:
        at = (odom.x_m, odom.y_m, odom.yaw_rad)
        stamp_ns = odom.stamp_ns
        self._odometry = (stamp_ns, at)
        if self._first_odometry_ns is None:
            self._first_odometry_ns = stamp_ns
        frame = odom.frame_id or topics.ODOM
        items = [transform(frame, topics.BASE_LINK, at, stamp_ns)]
        if (self._world_odom is None and not self._truth_seen
                and stamp_ns - self._first_odometry_ns >= NO_TRUTH_AFTER_NS):
            self._world_odom = (0.0, 0.0, 0.0)  # no ground truth: the world is where odometry started
        if self._world_odom is not None and stamp_ns - self._world_tf_at_ns >= WORLD_TF_PERIOD_NS:
            self._world_tf_at_ns = stamp_ns
            items.append(transform(topics.WORLD, frame, self._world_odom, stamp_ns))
        self._transforms(stamp_ns, *items)
        self._add_pose(stream, frame, at, stamp_ns)

    def _add_truth(self, stream: str, truth: messages.GroundTruth) -> None:
        at = (truth.x_m, truth.y_m, truth.yaw_rad)
        self._truth_seen = True
        if self._world_odom is None and self._odometry is not None:
            odom_ns, odom_pose = self._odometry
            if abs(truth.stamp_ns - odom_ns) <= ALIGN_MAX_GAP_NS:
                self._world_odom = frame_in(at, odom_pose)
                self._world_tf_at_ns = truth.stamp_ns
                self._transforms(truth.stamp_ns, transform(topics.WORLD, topics.ODOM, self._world_odom, truth.stamp_ns))
        self._add_pose(stream, truth.frame_id or topics.WORLD, at, truth.stamp_ns)

    def _add_correction(self, correction: messages.Correction) -> None:
        stamp_ns = correction.stamp_ns
        if correction.belief_lambda < 0:  # a recording from before the planner said where the route is
            return
        route_pose = (correction.route_x_m, correction.route_y_m, correction.route_yaw_rad)
        self._transforms(stamp_ns, transform(correction.frame_id or topics.ODOM, topics.ROUTE, route_pose, stamp_ns))
        if self._path is not None:
            s = self._path.sample(min(max(correction.belief_lambda, 0.0), self._path.count - 1.0))
            self._log(topics.BELIEF_POSE, PoseInFrameChannel, fm.PoseInFrame(
                timestamp=timestamp(stamp_ns), frame_id=topics.ROUTE, pose=pose(s.x_m, s.y_m, s.yaw_rad)), stamp_ns)
        image = self._keyframe_image(correction.matched_keyframe, stamp_ns)
        if image is not None:
            self._log(topics.MATCHED_KEYFRAME_IMAGE, RawImageChannel, image, stamp_ns)

    def _maybe_find_route(self, where: str) -> None:
        if self._route is not None or not where or self.find_route is None or where in self._route_tried:
            return
        self._route_tried.add(where)
        route = self.find_route(where)
        if route is not None:
            self.set_route(route)

