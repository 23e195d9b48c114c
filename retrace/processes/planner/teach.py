"""``retrace teach ROUTE``: save a keyframe (image + zeroed odometry pose) every τ_s metres or τ_θ
degrees while the robot is driven (teleop, any velocity source, or a scripted simulator drive).

Subscribes ``odom`` and ``camera/image`` (latest only); a keyframe's pose is the odometry at its
image's stamp (interpolated), so a camera's latency does not shift the keyframes along the route.
Publishes ``planner/state`` ("teaching", keyframe index and count) after each keyframe. Stop
with SIGINT/SIGTERM: every keyframe saved so far is already on disk (see :mod:`retrace.route.format`).
"""

from __future__ import annotations

import argparse
import sys
import threading

from retrace import messages
from retrace.bus import keys
from retrace.core.localisation.keyframes import keyframe_due, zeroed
from retrace.core.localisation.odometry_history import OdometryHistory
from retrace.core.planner_config import ConfigError, add_config_arguments, config_from_args
from retrace.processes.planner.frames import FrameError, decode_frame
from retrace.route.format import RouteError, RouteWriter
from retrace.runtime.arguments import ArgumentParser
from retrace.runtime.process import ProcessRuntime, add_process_arguments


def build_parser() -> argparse.ArgumentParser:
    """Options of ``retrace teach``."""
    parser = ArgumentParser(prog="retrace teach", description=__doc__,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("route", help="route folder to create")
    parser.add_argument("--overwrite", action="store_true", help="replace an existing route folder")
    add_config_arguments(parser)
    add_process_arguments(parser, default_name="teach")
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
    lock = threading.Lock()
    odometry = OdometryHistory()  # each keyframe gets the pose at its image's stamp

    def on_odom(odom: messages.WheelOdometry) -> None:
        with lock:
            if not odometry.append(odom.stamp_ns, (odom.x_m, odom.y_m, odom.yaw_rad)):
                runtime.counters.add("odometry_out_of_order")

    def publish_state(state: str, reason: str = "") -> None:
        state_pub.put(messages.PlannerState(state_pub.next_seq(), runtime.now_ns(), "", state, str(args.route),
                                            reason, writer.count - 1, writer.count))

    runtime.bus.subscribe(keys.ODOM, messages.WheelOdometry, on_odom)
    camera = runtime.bus.latest(keys.CAMERA_IMAGE, messages.Image)
    runtime.state = "teaching"
    publish_state("teaching", "waiting for odometry and images")
    zero = last_saved = None
    last_image_stamp = -1
    size = None
    try:
        while not runtime.stop_event.is_set():
            image = camera.take(0.1)
            if image is None:
                continue
            if image.stamp_ns <= last_image_stamp:
                runtime.counters.add("image_out_of_order")
                continue
            last_image_stamp = image.stamp_ns
            with lock:
                at = odometry.pose_at(image.stamp_ns)
            if at is None:
                continue
            try:
                frame = decode_frame(image)
            except FrameError as exc:
                runtime.counters.add("image_rejected")
                log.warning("camera frame %d rejected: %s", image.seq, exc)
                continue
            if size is not None and (image.width, image.height) != size:
                runtime.counters.add("image_rejected")
                log.warning("camera frame %dx%d differs from the route's %dx%d: rejected",
                            image.width, image.height, *size)
                continue
            pose = at.pose
            if zero is None:
                zero = pose
            taught = zeroed(zero, pose)
            if keyframe_due(last_saved, taught, config.keyframe_distance_m, config.keyframe_angle_deg):
                writer.append(image.stamp_ns, taught, frame)
                last_saved, size = taught, (image.width, image.height)
                runtime.counters.add("keyframes")
                runtime.info["keyframes"] = str(writer.count)
                publish_state("teaching", "keyframe saved")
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
