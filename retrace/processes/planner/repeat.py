"""``retrace repeat ROUTE``: localise along a taught route and publish the controller's reference.

Subscribes ``odom`` (every message, in order) and ``camera/image`` (latest only). Publishes
``planner/reference`` once per odometry message, stamped with its stamp; ``planner/correction``
per camera frame; ``planner/state`` on change (repeating, lost, finished, with the reason).
When lost or finished the reference has ``stop`` set. The core is
:class:`retrace.core.localisation.RepeatLocaliser`; this module only wires it to the bus.
"""

from __future__ import annotations

import argparse
import collections
import math
import sys
import threading
import time

from retrace import messages
from retrace.bus import keys
from retrace.core.localisation import CorrectionResult, ReferenceSample, RepeatLocaliser
from retrace.core.planner_config import ConfigError, add_config_arguments, config_from_args
from retrace.processes.planner.frames import FrameError, decode_frame
from retrace.route.bank import normalise_frame, prepare_route
from retrace.route.format import RouteError, load_route
from retrace.runtime.arguments import ArgumentParser
from retrace.runtime.process import ProcessRuntime, add_process_arguments

#: Odometry messages kept while the loop is busy (50 Hz × 20 s).
ODOM_QUEUE = 1000
#: Frames waiting for the odometry stamped at or after them (a few frames at most in practice).
FRAME_QUEUE = 16
#: A frame whose later odometry has not come after this long (wall time) is used anyway: odometry
#: stopped (it comes at 50 Hz), or the replay ended.
FRAME_HOLD_S = 0.05


def build_parser() -> argparse.ArgumentParser:
    """Options of ``retrace repeat``."""
    parser = ArgumentParser(prog="retrace repeat", description=__doc__,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("route", help="route folder made by `retrace teach`")
    parser.add_argument("--loop", action="store_true", help="start again at keyframe 0 at the end")
    add_config_arguments(parser)
    add_process_arguments(parser, default_name="repeat")
    return parser


def _reference_message(seq: int, stamp_ns: int, s: ReferenceSample) -> messages.Reference:
    return messages.Reference(seq, stamp_ns, "odom", s.x_m, s.y_m, s.yaw_rad, s.vx_mps, s.omega_radps,
                              s.ax_mps2, s.alpha_radps2, s.route_index, s.progress, s.stop)


def _correction_message(seq: int, c: CorrectionResult) -> messages.Correction:
    return messages.Correction(seq, c.stamp_ns, "odom", c.heading_correction_rad, c.along_path_correction_m,
                               c.matched_keyframe, c.keyframe_indices, c.offsets_px, c.correlations,
                               c.lateral_correction_m)


def main(argv: list[str] | None = None) -> int:
    """Repeat until stopped; exit 1 with a reason for a route that cannot be used."""
    args = build_parser().parse_args(argv)
    try:
        config = config_from_args(args)
        if args.loop:
            config = config.replace(loop=True)
        route = load_route(args.route)
        config = config.replace(**route.config.image_keys())  # images must be comparable with the route's
        poses, bank = prepare_route(route, config)
    except (ConfigError, RouteError) as exc:
        print(f"retrace repeat: {exc}", file=sys.stderr)
        return 1
    runtime = ProcessRuntime("planner", args)
    log = runtime.log
    for warning in route.warnings:
        log.warning("route %s: %s", route.path, warning)
    localiser = RepeatLocaliser(poses, bank, config)
    camera_size = route.camera_size
    ref_pub = runtime.bus.publisher(keys.PLANNER_REFERENCE, messages.Reference, command=True)
    corr_pub = runtime.bus.publisher(keys.PLANNER_CORRECTION, messages.Correction)
    state_pub = runtime.bus.publisher(keys.PLANNER_STATE, messages.PlannerState)
    # Inputs are handled strictly in stamp order, whatever order the two streams arrive in: a frame
    # waits until odometry stamped at or after it has been handled. So live, replayed and
    # recomputed runs give identical references and corrections (determinism on stamps).
    odoms: collections.deque[messages.WheelOdometry] = collections.deque(maxlen=ODOM_QUEUE)
    frames: collections.deque[messages.Image] = collections.deque()
    arrived = threading.Event()

    def on_odometry(odom: messages.WheelOdometry) -> None:
        odoms.append(odom)
        arrived.set()

    def on_frame(image: messages.Image) -> None:
        if len(frames) >= FRAME_QUEUE:  # the loop is far behind: drop the oldest, but say so
            frames.popleft()
            runtime.counters.add("frames_dropped")
        frames.append(image)
        arrived.set()

    # In arrival order across the two: with the loop below, a frame sent before an odometry
    # message is handled before it (a replay sends both in stamp order and need not wait).
    runtime.bus.subscribe(keys.ODOM, messages.WheelOdometry, on_odometry, in_arrival_order=True)
    runtime.bus.subscribe(keys.CAMERA_IMAGE, messages.Image, on_frame, in_arrival_order=True)

    def publish_changes() -> None:
        for change in localiser.pop_changes():
            log.info("planner %s: %s", change.state, change.reason)
            runtime.state = change.state
            state_pub.put(messages.PlannerState(
                state_pub.next_seq(), localiser.odom_stamp_ns or runtime.now_ns(), "", change.state,
                str(route.path), change.reason, localiser.belief_keyframe, localiser.count))

    def handle_odometry(odom: messages.WheelOdometry) -> None:
        sample = localiser.on_odometry(odom.stamp_ns, (odom.x_m, odom.y_m, odom.yaw_rad))
        if sample is None:
            runtime.counters.add("odometry_rejected")
            return
        ref_pub.put(_reference_message(ref_pub.next_seq(), odom.stamp_ns, sample))
        publish_changes()

    def handle_image(image: messages.Image) -> None:
        if (image.width, image.height) != camera_size:
            runtime.counters.add("image_rejected")
            log.warning("camera frame %dx%d differs from the route's %dx%d: rejected",
                        image.width, image.height, *camera_size)
            return
        try:
            frame = normalise_frame(decode_frame(image), config)
        except (FrameError, ValueError) as exc:
            runtime.counters.add("image_rejected")
            log.warning("camera frame %d rejected: %s", image.seq, exc)
            return
        result = localiser.on_image(image.stamp_ns, frame)
        if result is not None:
            corr_pub.put(_correction_message(corr_pub.next_seq(), result))
            runtime.info["matched_keyframe"] = str(result.matched_keyframe)
            runtime.info["image_lag_ms"] = f"{localiser.capture_lag_s * 1e3:.0f}"  # newest odometry − frame stamp
            if config.offset_filter:  # how sure the planner is of the robot's place across the path
                runtime.info["offset_std_cm"] = f"{localiser.offset_covariance.lateral_std_m * 100:.1f}"
                runtime.info["heading_std_deg"] = f"{math.degrees(localiser.offset_covariance.heading_std_rad):.2f}"
        publish_changes()

    runtime.state = localiser.state
    state_pub.put(messages.PlannerState(state_pub.next_seq(), runtime.now_ns(), "", localiser.state,
                                        str(route.path), localiser.reason, -1, localiser.count))
    log.info("repeating route %s: %d keyframes, %.2f m/s", route.path, localiser.count, config.speed_mps)
    try:
        pending: list[tuple[messages.Image, float]] = []  # frames waiting for later odometry
        latest_odom_ns = -1
        while not runtime.stop_event.is_set():
            arrived.wait(0.05)
            arrived.clear()
            # Odometry first, then frames: both arrive in send order, so a frame sent before the
            # last odometry taken here is already queued, and goes in ahead of it by stamp.
            batch = []
            while odoms:
                batch.append(odoms.popleft())
            while frames:
                pending.append((frames.popleft(), time.monotonic()))
            pending.sort(key=lambda item: item[0].stamp_ns)
            for odom in batch:
                while pending and pending[0][0].stamp_ns < odom.stamp_ns:
                    handle_image(pending.pop(0)[0])
                handle_odometry(odom)
                latest_odom_ns = max(latest_odom_ns, odom.stamp_ns)
            now = time.monotonic()
            while pending and (pending[0][0].stamp_ns <= latest_odom_ns or now - pending[0][1] > FRAME_HOLD_S):
                handle_image(pending.pop(0)[0])
            runtime.info["progress"] = f"{localiser.progress_lambda:.2f}"
            for reason, count in localiser.rejected.items():
                runtime.info[f"rejected_{reason}"] = str(count)
    finally:
        try:
            state_pub.put(messages.PlannerState(state_pub.next_seq(), runtime.now_ns(), "", "idle",
                                                str(route.path), "repeat stopped", localiser.belief_keyframe,
                                                localiser.count))
        finally:
            runtime.close()
    return 0
