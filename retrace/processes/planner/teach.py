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
from retrace.core.localisation.input_order import InputOrder, Odometry
from retrace.core.localisation.keyframes import keyframe_due, zeroed
from retrace.core.localisation.odometry_history import OdometryHistory
from retrace.core.planner_config import ConfigError
from retrace.processes.planner.repeat import merged_by_stamp
from retrace.route.format import RouteError, RouteWriter
from retrace.route.settings import add_config_arguments, config_from_args
from retrace.runtime.arguments import ArgumentParser
from retrace.runtime.help_text import plain
from retrace.runtime.inputs import Inputs, fifo
from retrace.runtime.pace import PaceReporter
from retrace.runtime.process import ProcessRuntime, add_process_arguments


def build_parser() -> argparse.ArgumentParser:
    """Options of ``retrace teach``."""
    parser = ArgumentParser(prog="retrace teach", description=plain(__doc__),
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("route", help="route folder to create")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing route folder")
    add_config_arguments(parser)
    add_process_arguments(parser, default_name="planner")
    return parser


def main(argv: list[str] | None = None) -> int:
    """Teach until stopped; exit 1 with a reason if the route cannot be created."""
    args = build_parser().parse_args(argv)
    try:
        config = config_from_args(args)
    except ConfigError as exc:
        print(f"retrace teach: {exc}", file=sys.stderr)
        return 2
    runtime = ProcessRuntime("planner", args)
    log = runtime.log
    try:
        writer = RouteWriter(args.route, config, created_ns=runtime.now_ns(), overwrite=args.overwrite)
    except (RouteError, OSError) as exc:
        log.error("cannot create route: %s", exc)
        runtime.close()
        return 1
    state_pub = runtime.bus.publisher(keys.PLANNER_STATE, messages.PlannerState)
    odometry = OdometryHistory()  # each keyframe gets the pose at its image's stamp
    window_ns = round(config.inputs.reorder_window_s * 1e9)
    order: InputOrder[messages.Image] = InputOrder(window_ns, config.inputs.max_waiting_frames)
    inputs = Inputs(runtime.bus)
    odom_in = inputs.add(keys.ODOM, messages.WheelOdometry, fifo(1000))
    frame_in = inputs.add(keys.CAMERA_IMAGE, messages.Image, fifo(64))
    pace = PaceReporter(runtime, upstream=keys.CAMERA_IMAGE, window_ns=window_ns)  # once subscribed

    def publish_state(state: str, reason: str = "") -> None:
        state_pub.put(messages.PlannerState(state_pub.next_seq(), runtime.now_ns(), "", state, str(args.route),
                                            reason, writer.count - 1, writer.count))

    runtime.state = "teaching"
    publish_state("teaching", "waiting for odometry and images")
    zero = last_saved = None
    last_image_stamp = -1
    size = None

    def on_frame(image: messages.Image) -> None:
        nonlocal zero, last_saved, last_image_stamp, size
        if image.stamp_ns <= last_image_stamp:
            runtime.counters.add("image_out_of_order")
            return
        last_image_stamp = image.stamp_ns
        at = odometry.pose_at(image.stamp_ns)
        if at is None:
            return
        try:
            frame = decode_frame(image)
        except FrameError as exc:
            runtime.counters.add("image_rejected")
            log.warning("camera frame %d rejected: %s", image.seq, exc)
            return
        if size is None and says_anything(camera_settings(image)):
            taught_with = camera_settings(image).applied_to(writer.config)
            if taught_with != writer.config:  # the camera's crop and FOV go into the route
                writer.set_config(taught_with)
                log.info("camera settings stored with the route: crop top %.2f bottom %.2f, fov %.1f°",
                         taught_with.image.crop_top, taught_with.image.crop_bottom, taught_with.image.fov_deg)
        if size is not None and (image.width, image.height) != size:
            runtime.counters.add("image_rejected")
            log.warning("camera frame %dx%d differs from the route's %dx%d: rejected",
                        image.width, image.height, *size)
            return
        pose = at.pose
        if zero is None:
            zero = pose
        taught = zeroed(zero, pose)
        if keyframe_due(last_saved, taught, config.teach.keyframe_distance_m, config.teach.keyframe_angle_deg):
            writer.append(image.stamp_ns, taught, frame)
            last_saved, size = taught, (image.width, image.height)
            runtime.counters.add("keyframes")
            runtime.info["keyframes"] = str(writer.count)
            publish_state("teaching", "keyframe saved")

    try:
        while not runtime.stop_event.is_set():
            inputs.wait(0.05)
            for message in merged_by_stamp(odom_in.take_all(), frame_in.take_all()):
                if isinstance(message, messages.WheelOdometry):
                    events = order.odometry(message.stamp_ns, message)
                else:
                    runtime.counters.add("frames_received")
                    events = order.frame(message.stamp_ns, message)
                for event in events:
                    if isinstance(event, Odometry):
                        odom = event.item
                        if not odometry.append(odom.stamp_ns, (odom.x_m, odom.y_m, odom.yaw_rad)):
                            runtime.counters.add("odometry_out_of_order")
                        continue
                    if event.skipped:
                        runtime.counters.add("frames_skipped")
                    else:
                        runtime.counters.add("frames_judged")
                        on_frame(event.item)
                    pace.update(handled_ns=event.stamp_ns)
    except (RouteError, OSError) as exc:
        log.error("teach stopped: %s", exc)
        return 1
    finally:
        writer.close()
        log.info("route %s: %d keyframes", args.route, writer.count)
        try:
            publish_state("idle", f"taught {writer.count} keyframes")
        finally:
            runtime.close()
    return 0
