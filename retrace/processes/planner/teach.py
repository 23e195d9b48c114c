"""``retrace teach ROUTE``: save a keyframe (image + zeroed odometry pose) every τ_s metres or τ_θ
degrees while the robot is driven (teleop, any velocity source, or a scripted simulator drive).

Inputs ``odom`` and ``camera/image``, in stamp order as in ``retrace repeat`` (each frame once
odometry ``reorder_window_s`` past its stamp has come); a keyframe's pose is the odometry at its
image's stamp (interpolated), so a camera's latency does not shift the keyframes along the route.
Publishes ``planner/state`` ("teaching", keyframe index and count) after each keyframe. Stop
with SIGINT/SIGTERM: every keyframe saved so far is already on disk (see :mod:`retrace.route.format`).
"""

from __future__ import annotations

import argparse
import sys

from retrace import messages
from retrace.bus import keys
from retrace.camera.frames import FrameError, camera_settings, decode_frame, says_anything
from retrace.core.localisation.input_order import Frame, Odometry
from retrace.core.localisation.keyframes import keyframe_due, zeroed
from retrace.core.localisation.odometry_history import OdometryHistory
from retrace.core.localisation.se2 import Pose
from retrace.core.planner_config import ConfigError, PlannerConfig
from retrace.processes.planner.repeat import FRAME_QUEUE, ODOM_QUEUE
from retrace.route.format import RouteError, RouteWriter
from retrace.route.settings import config_from_args, planner_parser
from retrace.runtime.help_text import plain
from retrace.runtime.inputs import fifo
from retrace.runtime.node import InputSpec, Node, NodeSpec, OutputSpec
from retrace.runtime.pace import PaceReporter


def build_parser() -> argparse.ArgumentParser:
    """Options of ``retrace teach``."""
    return planner_parser("teach", plain(__doc__), "route folder to create",
                          "--overwrite", "replace an existing route folder")


SPEC = NodeSpec(
    name="planner", command="teach", parser=build_parser, paced=True,
    about="saves a keyframe (image and odometry pose) every τ_s metres or τ_θ degrees while the robot is driven",
    inputs=(
        InputSpec(keys.ODOM, messages.WheelOdometry, "wheel odometry: each keyframe's pose at its image's stamp",
                  policy=fifo(ODOM_QUEUE), ordered=True),
        InputSpec(keys.CAMERA_IMAGE, messages.Image, "frames, taken once odometry a reorder window past them "
                  "has come", policy=fifo(FRAME_QUEUE), ordered=True),
    ),
    outputs=(OutputSpec(keys.PLANNER_STATE, messages.PlannerState, "per keyframe", "teaching, keyframe count",
                        tools=True),),
)


class Teacher:
    """The route being written and the odometry its keyframes are placed by; fed in stamp order."""

    def __init__(self, node: Node, writer: RouteWriter, config: PlannerConfig, route: str) -> None:
        self.node, self.writer, self.config, self.route = node, writer, config, route
        self.log, self.counters = node.log, node.counters
        self.state_pub = node.output(keys.PLANNER_STATE)
        self.odometry = OdometryHistory()  # each keyframe gets the pose at its image's stamp
        window_ns = round(config.inputs.reorder_window_s * 1e9)
        node.in_stamp_order(self.take, window_ns, config.inputs.max_waiting_frames)
        self.pace = PaceReporter(node, upstream=keys.CAMERA_IMAGE, window_ns=window_ns)  # once subscribed
        self.zero: Pose | None = None
        self.last_saved: Pose | None = None
        self.last_image_stamp = -1
        self.size: tuple[int, int] | None = None

    def publish_state(self, state: str, reason: str = "") -> None:
        writer = self.writer
        self.state_pub.put(messages.PlannerState(self.state_pub.next_seq(), self.node.now_ns(), "", state,
                                                 self.route, reason, writer.count - 1, writer.count))

    def take(self, event: Odometry[messages.WheelOdometry] | Frame[messages.Image]) -> None:
        """One input, in stamp order."""
        if isinstance(event, Odometry):
            odom = event.item
            if not self.odometry.append(odom.stamp_ns, (odom.x_m, odom.y_m, odom.yaw_rad)):
                self.counters.add("odometry_out_of_order")
            return
        if event.skipped:
            self.counters.add("frames_skipped")
        else:
            self.counters.add("frames_judged")
            self.on_frame(event.item)
        self.pace.update(handled_ns=event.stamp_ns)

    def on_frame(self, image: messages.Image) -> None:
        if image.stamp_ns <= self.last_image_stamp:
            self.counters.add("image_out_of_order")
            return
        self.last_image_stamp = image.stamp_ns
        at = self.odometry.pose_at(image.stamp_ns)
        if at is None:
            return
        try:
            frame = decode_frame(image)
        except FrameError as exc:
            self.counters.add("image_rejected")
            self.log.warning("camera frame %d rejected: %s", image.seq, exc)
            return
        writer = self.writer
        if self.size is None and says_anything(camera_settings(image)):
            taught_with = camera_settings(image).applied_to(writer.config)
            if taught_with != writer.config:  # the camera's crop and FOV go into the route
                writer.set_config(taught_with)
                self.log.info("camera settings stored with the route: crop top %.2f bottom %.2f, fov %.1f°",
                              taught_with.image.crop_top, taught_with.image.crop_bottom, taught_with.image.fov_deg)
        if self.size is not None and (image.width, image.height) != self.size:
            self.counters.add("image_rejected")
            self.log.warning("camera frame %dx%d differs from the route's %dx%d: rejected",
                             image.width, image.height, *self.size)
            return
        pose = at.pose
        if self.zero is None:
            self.zero = pose
        taught = zeroed(self.zero, pose)
        teach = self.config.teach
        if keyframe_due(self.last_saved, taught, teach.keyframe_distance_m, teach.keyframe_angle_deg):
            writer.append(image.stamp_ns, taught, frame)
            self.last_saved, self.size = taught, (image.width, image.height)
            self.counters.add("keyframes")
            self.node.info["keyframes"] = str(writer.count)
            self.publish_state("teaching", "keyframe saved")


def main(argv: list[str] | None = None) -> int:
    """Teach until stopped; exit 1 with a reason if the route cannot be created."""
    args = build_parser().parse_args(argv)
    try:
        config = config_from_args(args)
    except ConfigError as exc:
        print(f"retrace teach: {exc}", file=sys.stderr)
        return 2
    node = Node(SPEC, args)
    try:
        writer = RouteWriter(args.route, config, created_ns=node.now_ns(), overwrite=args.overwrite)
    except (RouteError, OSError) as exc:
        node.log.error("cannot create route: %s", exc)
        node.close()
        return 1
    teacher = Teacher(node, writer, config, str(args.route))
    node.state = "teaching"
    teacher.publish_state("teaching", "waiting for odometry and images")
    try:
        node.run()
    except (RouteError, OSError) as exc:
        node.log.error("teach stopped: %s", exc)
        return 1
    finally:
        writer.close()
        node.log.info("route %s: %d keyframes", args.route, writer.count)
        try:
            teacher.publish_state("idle", f"taught {writer.count} keyframes")
        finally:
            node.close()
    return 0
