"""``retrace repeat ROUTE``: localise along a taught route and publish the controller's reference.

Inputs ``odom`` (a FIFO) and ``camera/image`` (a FIFO of frames), which the runtime hands it in
stamp order (``retrace.runtime.stamp_order``): each odometry message at once, each frame right
after the first odometry ``reorder_window_s`` past its stamp. So the outputs are a function of the
inputs' stamps, live or replayed, whatever the load. A frame that comes later than that is taken
at once and marked late; one that had to be skipped because too many waited is marked skipped.

Publishes ``planner/reference`` once per odometry message, stamped with its stamp (``stop`` set
when lost or finished); ``planner/correction`` for every frame, with how it was handled;
``planner/state`` on change (repeating, lost, finished, with the reason); ``planner/setup`` (the
route, its digest and every setting) at start and every few seconds, so that ``retrace replay
REC --check`` can start the same planner. The core is
:class:`retrace.core.localisation.RepeatLocaliser`; this module only wires it to the bus.
"""

from __future__ import annotations

import argparse
import collections
import dataclasses
import math
import sys
import time

import numpy as np

from retrace import messages
from retrace.bus import keys
from retrace.camera.frames import FrameError, camera_settings, decode_frame, says_anything
from retrace.core.fields import by_name
from retrace.core.localisation import CorrectionResult, ReferenceSample, RepeatLocaliser
from retrace.core.localisation.input_order import Frame, Odometry
from retrace.core.planner_config import CameraSettings, ConfigError
from retrace.route.bank import normalise_frame, prepare_route
from retrace.route.format import RouteError, load_route
from retrace.route.settings import config_from_args, planner_parser, setup_message
from retrace.runtime.help_text import plain
from retrace.runtime.inputs import fifo
from retrace.runtime.node import InputSpec, Node, NodeSpec, OutputSpec
from retrace.runtime.pace import PaceReporter

#: Odometry messages kept while the loop is busy (50 Hz × 20 s).
ODOM_QUEUE = 1000
#: Camera frames kept while the loop is busy, before the input order sees them.
FRAME_QUEUE = 64
#: A stamp this far from the stream's last one is a jump, taken only once the next ones agree.
MAX_STAMP_JUMP_NS = 5_000_000_000
#: planner/setup is repeated this often (wall time), for a recorder that starts late.
SETUP_PERIOD_S = 2.0
#: The status figures (progress, frame lag) are brought up to date this often (wall time).
INFO_PERIOD_S = 0.5


def build_parser() -> argparse.ArgumentParser:
    """Options of ``retrace repeat``."""
    return planner_parser("repeat", plain(__doc__), "route folder made by `retrace teach`",
                          "--loop", "start again at keyframe 0 at the end")


SPEC = NodeSpec(
    name="planner", command="repeat", parser=build_parser, paced=True,
    about="localises along a taught route and publishes the controllers' reference",
    inputs=(
        InputSpec(keys.ODOM, messages.WheelOdometry, "wheel odometry: a reference for each", policy=fifo(ODOM_QUEUE),
                  ordered=True),
        InputSpec(keys.CAMERA_IMAGE, messages.Image, "frames, each judged once odometry a reorder window past it "
                  "has come", policy=fifo(FRAME_QUEUE), ordered=True),
    ),
    outputs=(
        OutputSpec(keys.PLANNER_REFERENCE, messages.Reference, "one per odometry message",
                   "the pose and velocities to track (stop when lost or finished)", command=True),
        OutputSpec(keys.PLANNER_CORRECTION, messages.Correction, "one per frame",
                   "how each frame was handled and what it corrected", tools=True),
        OutputSpec(keys.PLANNER_STATE, messages.PlannerState, "on change", "repeating, lost, finished, why",
                   tools=True),
        OutputSpec(keys.PLANNER_SETUP, messages.PlannerSetup, "at start, every 2 s",
                   "route, digest and every setting, for replay --check", tools=True),
    ),
)


def _reference_message(seq: int, stamp_ns: int, s: ReferenceSample) -> messages.Reference:
    return by_name(messages.Reference, s, seq=seq, stamp_ns=stamp_ns, frame_id="odom")


def _correction_message(seq: int, c: CorrectionResult, late_after_odom_ns: int,
                        route: tuple[float, float, float]) -> messages.Correction:
    return by_name(messages.Correction, c, seq=seq, frame_id="odom", handling="judged",
                   late_after_odom_ns=late_after_odom_ns, belief_lambda=c.progress, route_x_m=route[0],
                   route_y_m=route[1], route_yaw_rad=route[2])


def _no_correction(seq: int, stamp_ns: int, handling: str, late_after_odom_ns: int) -> messages.Correction:
    return messages.Correction(seq, stamp_ns, "odom", 0.0, 0.0, -1, (), (), (), 0.0, handling[:200],
                               late_after_odom_ns)


class RepeatPlanner:
    """The localiser and its outputs; the runtime hands it its inputs in stamp order."""

    def __init__(self, runtime: Node, route, config, localiser: RepeatLocaliser) -> None:
        self.runtime, self.route, self.config, self.localiser = runtime, route, config, localiser
        self.log = runtime.log
        self.ref_pub = runtime.output(keys.PLANNER_REFERENCE)
        self.corr_pub = runtime.output(keys.PLANNER_CORRECTION)
        self.state_pub = runtime.output(keys.PLANNER_STATE)
        self.setup_pub = runtime.output(keys.PLANNER_SETUP)
        window_ns = round(config.inputs.reorder_window_s * 1e9)
        self.order = runtime.in_stamp_order(self.take, window_ns, config.inputs.max_waiting_frames,
                                            max_stamp_jump_ns=MAX_STAMP_JUMP_NS)
        self.pace = PaceReporter(runtime, upstream=keys.CAMERA_IMAGE, window_ns=window_ns)  # inputs subscribed
        self.frame_lags_ns: collections.deque[int] = collections.deque(maxlen=1000)
        self.camera_seen: CameraSettings | None = None
        self.camera_differs = False
        self.next_setup_s = self.next_info_s = 0.0
        self.setup: messages.PlannerSetup | None = None

    # ------------------------------------------------------------------ inputs
    def take(self, event: Odometry[messages.WheelOdometry] | Frame[messages.Image]) -> None:
        """One input, in stamp order."""
        if isinstance(event, Odometry):
            self.on_odometry(event.item)
        else:
            self.on_frame(event)

    def on_odometry(self, odom: messages.WheelOdometry) -> None:
        sample = self.localiser.on_odometry(odom.stamp_ns, (odom.x_m, odom.y_m, odom.yaw_rad))
        if sample is None:
            self.runtime.counters.add("odometry_rejected")
            return
        self.ref_pub.put(_reference_message(self.ref_pub.next_seq(), odom.stamp_ns, sample))
        self.publish_changes()

    def on_frame(self, frame: Frame[messages.Image]) -> None:
        image, late = frame.item, frame.late_after_odom_ns
        counters = self.runtime.counters
        if late:
            counters.add("frames_late")
        if frame.skipped:
            counters.add("frames_skipped")
            self.log.warning("frame %.3f s skipped: %s", frame.stamp_ns / 1e9, frame.skipped)
            self.publish_correction(_no_correction(self.corr_pub.next_seq(), frame.stamp_ns,
                                                   f"skipped: {frame.skipped}", 0))
            return
        if self.localiser.odom_stamp_ns is not None:
            self.frame_lags_ns.append(self.localiser.odom_stamp_ns - frame.stamp_ns)
        result, why = self.judge(image)
        if result is None:
            counters.add("frames_ignored")
            self.publish_correction(_no_correction(self.corr_pub.next_seq(), frame.stamp_ns, f"ignored: {why}", late))
        else:
            counters.add("frames_judged")
            self.publish_correction(_correction_message(self.corr_pub.next_seq(), result, late,
                                                        self.localiser.transform))
            self.runtime.info["matched_keyframe"] = str(result.matched_keyframe)
            if self.config.offset_filter.enabled:  # how sure the planner is of the robot's place across the path
                cov = self.localiser.offset_covariance
                self.runtime.info["offset_std_cm"] = f"{cov.lateral_std_m * 100:.1f}"
                self.runtime.info["heading_std_deg"] = f"{math.degrees(cov.heading_std_rad):.2f}"
        self.publish_changes()

    def judge(self, image: messages.Image) -> tuple[CorrectionResult | None, str]:
        """The localiser's verdict on one frame, or why it could not give one."""
        camera, config = camera_settings(image), self.config
        if camera != self.camera_seen:  # compared with the route's once per camera setting, not per frame
            self.camera_seen = camera
            self.camera_differs = says_anything(camera) and camera.applied_to(config) != config
        if self.camera_differs and not self.runtime.counters["camera_differs"]:
            self.runtime.counters.add("camera_differs")  # the route's crop and FOV are used, as taught
            self.log.warning("the camera's settings %s differ from the route's (crop %.2f/%.2f, fov %.1f°)", camera,
                             config.image.crop_top, config.image.crop_bottom, config.image.fov_deg)
        size = self.route.camera_size
        if (image.width, image.height) != size:
            self.runtime.counters.add("image_rejected")
            self.log.warning("camera frame %dx%d differs from the route's %dx%d: rejected",
                             image.width, image.height, *size)
            return None, f"size {image.width}x{image.height} is not the route's {size[0]}x{size[1]}"
        try:
            frame = normalise_frame(decode_frame(image), self.config)
        except (FrameError, ValueError) as exc:
            self.runtime.counters.add("image_rejected")
            self.log.warning("camera frame %d rejected: %s", image.seq, exc)
            return None, str(exc)
        result = self.localiser.on_image(image.stamp_ns, frame)
        return result, self.localiser.ignored

    # ------------------------------------------------------------------ outputs
    def publish_correction(self, correction: messages.Correction) -> None:
        self.corr_pub.put(correction)
        self.pace.update(handled_ns=correction.stamp_ns)

    def publish_changes(self) -> None:
        localiser = self.localiser
        for change in localiser.pop_changes():
            self.log.info("planner %s: %s", change.state, change.reason)
            self.runtime.state = change.state
            self.publish_state(change.state, change.reason, localiser.odom_stamp_ns or self.runtime.now_ns())

    def publish_state(self, state: str, reason: str, stamp_ns: int) -> None:
        self.state_pub.put(messages.PlannerState(self.state_pub.next_seq(), stamp_ns, "", state, str(self.route.path),
                                                 reason, self.localiser.belief_keyframe, self.localiser.count))

    def housekeeping(self) -> None:
        """planner/setup now and then; status figures twice a second (not on every input)."""
        now = time.monotonic()
        if now >= self.next_setup_s:
            self.next_setup_s = now + SETUP_PERIOD_S
            if self.setup is None:  # the route and the settings do not change: its digest once
                self.setup = setup_message(0, 0, self.route, self.config)
            self.setup_pub.put(dataclasses.replace(self.setup, seq=self.setup_pub.next_seq(),
                                                   stamp_ns=self.runtime.now_ns()))
        if now < self.next_info_s:
            return
        self.next_info_s = now + INFO_PERIOD_S
        info = self.runtime.info
        info["progress"] = f"{self.localiser.progress_lambda:.2f}"
        info["frames_waiting"] = str(self.order.waiting)
        if self.frame_lags_ns:
            lags = np.asarray(self.frame_lags_ns, dtype=np.float64) / 1e6
            info["frame_lag_ms"] = f"{np.percentile(lags, 50):.0f}/{np.percentile(lags, 99):.0f}"  # p50/p99
        for reason, count in self.localiser.rejected.items():
            info[f"rejected_{reason}"] = str(count)


def main(argv: list[str] | None = None) -> int:
    """Repeat until stopped; exit 1 with a reason for a route that cannot be used."""
    args = build_parser().parse_args(argv)
    try:
        config = config_from_args(args)
        if args.loop:
            config = config.replace(loop=True)
        route = load_route(args.route)
        config = config.replace(**route.config.image_keys())  # images must be comparable with the route's
        poses, bank, near_bank = prepare_route(route, config)
    except (ConfigError, RouteError) as exc:
        print(f"retrace repeat: {exc}", file=sys.stderr)
        return 1
    node = Node(SPEC, args)
    for warning in route.warnings:
        node.log.warning("route %s: %s", route.path, warning)
    planner = RepeatPlanner(node, route, config, RepeatLocaliser(poses, bank, config, near_bank))
    node.state = planner.localiser.state
    planner.publish_state(planner.localiser.state, planner.localiser.reason, node.now_ns())
    node.log.info("repeating route %s: %d keyframes, %.2f m/s", route.path, planner.localiser.count,
                  config.reference.speed_mps)
    try:
        node.run(tick=planner.housekeeping)
    finally:
        try:
            planner.publish_state("idle", "repeat stopped", node.now_ns())
        finally:
            node.close()
    return 0
