"""``retrace ros2-bridge``: drive a ROS 2 robot from retrace over Zenoh, with no ROS on this machine.

The bridge joins the robot's ROS 2 graph as a node (``--node-name`` in ``--namespace``) on a
Zenoh session of its own, by default a client of the robot's router (rmw_zenohd, tcp/7447), and
maps, with topic names relative to the namespace:

* retrace ``cmd_vel`` → ROS 2 ``cmd_vel``: geometry_msgs/TwistStamped whose header.stamp is the
  command's own stamp (the robot's clock), or geometry_msgs/Twist with ``--unstamped`` (Humble);
* ROS 2 nav_msgs/Odometry (``--odom-topic``, default platform/odom/filtered) → retrace ``odom``,
  stamped with its header stamp;
* ROS 2 sensor_msgs/Image or, with ``--compressed``, CompressedImage (``--image-topic``) →
  retrace ``camera/image``, stamped with the capture stamp, at most ``--image-rate-hz``;
* the robot's e-stop (std_msgs/Bool) and battery (sensor_msgs/BatteryState) → retrace ``status``.

Wire profiles: ``rmw_zenoh`` (ROS 2 Jazzy and later; keys with type and hash, rmw_zenoh's
attachment, graph tokens so that ``ros2 node list`` shows the bridge) or ``ros2dds`` (a robot
running zenoh-bridge-ros2dds, e.g. Humble: keys are the topic names, plain CDR).

Safety, as the Jackal driver's: a command stamped more than ``--max-age-s`` away from this
process's clock is refused; while no fresh command came for ``--watchdog-s`` (or before the
first) the bridge sends explicit zeros at ``--rate-hz``, the first within ``--watchdog-s`` of the
last command; a non-finite value never crosses, either way. See docs/ros2.md.
"""

from __future__ import annotations

import argparse
import math
import os
import threading
import time
from typing import Any

import zenoh

from retrace import messages
from retrace.bus import keys
from retrace.bus.ros2_node import Ros2Node, ros2_config
from retrace.jackal.drive import CommandGate
from retrace.ros2 import convert, liveliness, names, types
from retrace.ros2.attachment import Attachment
from retrace.runtime.arguments import ArgumentParser
from retrace.runtime.help_text import plain
from retrace.runtime.node import InputSpec, Node, NodeSpec, OutputSpec, option
from retrace.runtime.pace import PaceReporter
from retrace.runtime.process import add_process_arguments

CHECK_PERIOD_S = 0.005
#: The watchdog trips this much early, so that the zero reaches the robot (one more hop than the
#: driver's serial port: the robot's router) within --watchdog-s.
WATCHDOG_MARGIN_S = 5 * CHECK_PERIOD_S
STATUS_PERIOD_S = 1.0
#: Odometry older than this (wall time since it arrived) means the robot's side is gone.
ODOMETRY_SILENCE_S = 1.0
RECONNECT_S = 1.0
#: Sensor streams: best effort, shallow (what `ros2 topic info -v` shows; rmw_zenoh matches any QoS).
SENSOR_QOS = liveliness.Qos(reliability=liveliness.BEST_EFFORT, depth=5)
SHOWN_COUNTERS = ("forwarded_commands", "rejected_commands", "explicit_zeros", "watchdog_trips", "odometry",
                  "images", "ros2_rejected", "ros2_no_attachment", "ros2_bad_attachment", "ros2_lost")


def _topic(text: str) -> str:
    if text:
        try:
            names.qualified_name("/", text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(str(exc)) from None
    return text


def build_parser() -> argparse.ArgumentParser:
    """Command-line options of the bridge."""
    parser = ArgumentParser(prog="retrace ros2-bridge", description=plain(__doc__),
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    ros = parser.add_argument_group("the ROS 2 side")
    ros.add_argument("--profile", choices=names.PROFILES, default=names.RMW_ZENOH,
                     help="rmw_zenoh (Jazzy and later, default) or ros2dds (zenoh-bridge-ros2dds, e.g. Humble)")
    ros.add_argument("--namespace", default="", help="the robot's ROS namespace, e.g. j100_0123 (default: none)")
    ros.add_argument("--domain-id", type=int, default=int(os.environ.get("ROS_DOMAIN_ID") or 0),
                     help="ROS_DOMAIN_ID of the robot (default: $ROS_DOMAIN_ID or 0)")
    ros.add_argument("--node-name", default="retrace_bridge", help="this bridge's node name in the ROS graph")
    ros.add_argument("--ros2-connect", action="append", default=None, metavar="ENDPOINT",
                     help="Zenoh router of the robot (default tcp/127.0.0.1:7447; repeatable)")
    ros.add_argument("--ros2-mode", choices=["client", "peer"], default="client",
                     help="Zenoh mode of the ROS 2 session (default client, as rmw_zenohd expects)")
    ros.add_argument("--ros2-zenoh-config", default=None, metavar="FILE",
                     help="Zenoh JSON5 config of the ROS 2 session (TLS, authentication)")
    ros.add_argument("--bridge-namespace", default="/",
                     help="ros2dds only: the zenoh-bridge-ros2dds 'namespace' setting (default /)")
    topics = parser.add_argument_group("topics (relative to --namespace; '' turns one off)")
    topics.add_argument("--cmd-vel-topic", type=_topic, default="cmd_vel")
    topics.add_argument("--unstamped", action="store_true",
                        help="send geometry_msgs/Twist instead of TwistStamped (Humble's cmd_vel)")
    topics.add_argument("--odom-topic", type=_topic, default="platform/odom/filtered")
    topics.add_argument("--image-topic", type=_topic, default="",
                        help="camera topic, e.g. sensors/camera_0/color/image (default: none)")
    topics.add_argument("--compressed", action="store_true", help="the image topic is a CompressedImage")
    topics.add_argument("--image-rate-hz", type=float, default=0.0,
                        help="pass at most this many frames a second, by their stamps (default 0: all)")
    topics.add_argument("--estop-topic", type=_topic, default="platform/emergency_stop")
    topics.add_argument("--battery-topic", type=_topic, default="platform/bms/state")
    safety = parser.add_argument_group("safety")
    safety.add_argument("--watchdog-s", type=float, default=0.25,
                        help="explicit zero when no fresh command came for this long (default 0.25 s)")
    safety.add_argument("--max-age-s", type=float, default=None,
                        help="refuse commands stamped further than this from this clock (default: --watchdog-s)")
    safety.add_argument("--rate-hz", type=float, default=50.0, help="rate of the explicit zeros (default 50 Hz)")
    add_process_arguments(parser, default_name="ros2_bridge")
    return parser


SPEC = NodeSpec(
    name="ros2_bridge", parser=build_parser, paced=True,
    about="drives a ROS 2 robot over Zenoh with no ROS here: commands out, odometry, camera and status back",
    inputs=(InputSpec(keys.CMD_VEL, messages.VelocityCommand, "commands for the robot's ROS 2 cmd_vel"),),
    outputs=(
        OutputSpec(keys.ODOM, messages.WheelOdometry, "per ROS 2 odometry message", "the robot's odometry",
                   when=option("odom_topic")),
        OutputSpec(keys.CAMERA_IMAGE, messages.Image, "per ROS 2 image, at most --image-rate-hz",
                   "the robot's camera", when=option("image_topic")),
        OutputSpec(keys.STATUS, messages.RobotStatus, "on change, 1 Hz", "e-stop, battery, link", tools=True),
    ),
)


class Bridge:
    """retrace commands out on the main loop and the command callback; ROS 2 samples in on Zenoh threads."""

    def __init__(self, runtime: Node, node: Ros2Node, args: argparse.Namespace) -> None:
        self.runtime, self.node, self.args = runtime, node, args
        self.log, self.counters, self.warn = runtime.log, runtime.counters, runtime.limited_log.warning
        self.sim_time = bool(args.sim_time)
        self.max_age_ns = round((args.max_age_s if args.max_age_s is not None else args.watchdog_s) * 1e9)
        self.zero_period_s = 1.0 / args.rate_hz
        # under sim time the watchdog counts sim time only: a lockstep simulator holds its clock
        # (and its robot) while it waits, and zeros in a hold would change the run
        self.gate = CommandGate(args.watchdog_s, check_period_s=WATCHDOG_MARGIN_S, wall_watchdog=not runtime.sim_time)
        self.lock = threading.Lock()  # gate and command publisher: a zero never overtakes a command
        self._tripped = True
        self._last_zero_s = -math.inf
        self.cmd_pub = node.publisher(args.cmd_vel_topic, types.TWIST if args.unstamped else types.TWIST_STAMPED,
                                      express=True) if args.cmd_vel_topic else None
        self.odom_pub = runtime.output(keys.ODOM) if args.odom_topic else None
        self.status_pub = runtime.output(keys.STATUS)
        self.image_pub = runtime.output(keys.CAMERA_IMAGE) if args.image_topic else None
        self.odometry = convert.OdometryFromRos()
        self._odometry_at_s = -math.inf
        self._last_image_ns: int | None = None
        self._estop: bool | None = None
        self._battery_v: float | None = None
        self._last_status: tuple | None = None
        self._next_status_s = 0.0
        if args.odom_topic:
            node.subscribe(args.odom_topic, types.ODOMETRY, self.on_odometry)
        if args.image_topic:
            node.subscribe(args.image_topic, types.COMPRESSED_IMAGE if args.compressed else types.IMAGE,
                           self.on_image, SENSOR_QOS)
        if args.estop_topic:
            node.subscribe(args.estop_topic, types.BOOL, self.on_estop, SENSOR_QOS)
        if args.battery_topic:
            node.subscribe(args.battery_topic, types.BATTERY_STATE, self.on_battery, SENSOR_QOS)
        runtime.subscribe(keys.CMD_VEL, self.on_command)
        runtime.info.update(profile=node.profile, namespace=node.namespace,
                            cmd_vel=self.cmd_pub.key if self.cmd_pub else "off")
        for name in SHOWN_COUNTERS:
            self.counters.add(name, 0)

    # ------------------------------------------------------------------ commands: retrace → ROS 2
    def on_command(self, command: messages.VelocityCommand) -> None:
        """Forward a fresh command at once, stamped with its own stamp."""
        now_ns, wall_s = self.runtime.now_ns(), time.monotonic()
        age_ns = now_ns - command.stamp_ns
        if abs(age_ns) > self.max_age_ns:
            self.counters.add("rejected_commands")
            self.warn("stale", "refused a command stamped %+.3f s from this clock (limit %.3f s): "
                      "are the clocks of this machine and the controller's in sync?", -age_ns / 1e9,
                      self.max_age_ns / 1e9)
            return
        with self.lock:
            reason = self.gate.offer(command, now_ns / 1e9, wall_s)
            if reason is not None:
                self.counters.add("rejected_commands")
                self.warn("gate", "refused a command: %s", reason)
                return
            if self._send(command.vx_mps, command.omega_radps, command.stamp_ns, command.frame_id):
                self.counters.add("forwarded_commands")

    def _send(self, vx_mps: float, omega_radps: float, stamp_ns: int, frame_id: str = convert.BASE_FRAME) -> bool:
        """Publish one command on the ROS 2 side (caller holds the lock); False if refused."""
        if self.cmd_pub is None:
            return False
        try:
            message = (convert.twist(vx_mps, omega_radps) if self.args.unstamped
                       else convert.twist_stamped(vx_mps, omega_radps, stamp_ns, frame_id or convert.BASE_FRAME))
        except types.Ros2Error as exc:  # NaN, or a stamp ROS cannot hold: never sent
            self.counters.add("rejected_commands")
            self.warn("convert", "command not sent: %s", exc)
            return False
        self.cmd_pub.put(message)
        return True

    def tick(self) -> None:
        """Explicit zeros while no fresh command; status now and then."""
        wall_s = time.monotonic()
        now_ns = self.runtime.now_ns()
        with self.lock:
            out = self.gate.output(now_ns / 1e9, wall_s)
            if out.tripped and not self._tripped:
                self.counters.add("watchdog_trips")
                self.log.info("no fresh command for %.0f ms: explicit zeros", out.age_s * 1e3)
            if out.tripped and wall_s - self._last_zero_s >= self.zero_period_s - 1e-4:
                self._last_zero_s = wall_s
                if self._send(0.0, 0.0, now_ns):
                    self.counters.add("explicit_zeros")
            self._tripped = out.tripped
        self._publish_status(wall_s)

    def run(self) -> None:
        """The loop until asked to stop; a few zeros on the way out."""
        self.runtime.state = "running"
        while not self.runtime.stop_event.wait(CHECK_PERIOD_S):
            self.tick()
        with self.lock:
            for _ in range(3):
                self._send(0.0, 0.0, self.runtime.now_ns())

    # ------------------------------------------------------------------ ROS 2 → retrace
    def on_odometry(self, message: Any, _attached: Attachment | None) -> None:
        if self.runtime.stop_event.is_set():  # shutting down: the retrace side may be closed
            return
        assert self.odom_pub is not None  # subscribed only with an odometry topic
        odom = self.odometry.convert(message, self.odom_pub.next_seq())
        self.odom_pub.put(odom)
        self._odometry_at_s = time.monotonic()
        self.counters.add("odometry")

    def on_image(self, message: Any, _attached: Attachment | None) -> None:
        if self.runtime.stop_event.is_set():
            return
        stamp = convert.stamp_ns(message.header.stamp)
        rate = self.args.image_rate_hz
        if rate > 0 and self._last_image_ns is not None and 0 <= stamp - self._last_image_ns < 1e9 / rate - 1e6:
            self.counters.add("images_skipped")
            return
        convert_one = convert.compressed_image_from_ros if self.args.compressed else convert.image_from_ros
        assert self.image_pub is not None  # subscribed only with an image topic
        image = convert_one(message, self.image_pub.next_seq())
        try:
            self.image_pub.put(image)
        except messages.MessageError as exc:
            raise types.Ros2Error(str(exc)) from None
        self._last_image_ns = stamp
        self.counters.add("images")

    def on_estop(self, message: Any, _attached: Attachment | None) -> None:
        self._estop = convert.estop_from_ros(message)

    def on_battery(self, message: Any, _attached: Attachment | None) -> None:
        self._battery_v = convert.battery_voltage_from_ros(message)

    def _publish_status(self, wall_s: float) -> None:
        """RobotStatus once a second and at once on a change."""
        connected = wall_s - self._odometry_at_s < ODOMETRY_SILENCE_S
        faults = [] if connected else ["no_odometry"]
        if self._estop:
            faults.append("estop")
        fields = (bool(self._estop), "ros2" if connected else "disconnected", round(self._battery_v or 0.0, 1),
                  tuple(faults), connected, self._tripped)
        if fields == self._last_status and wall_s < self._next_status_s:
            return
        self._last_status, self._next_status_s = fields, wall_s + STATUS_PERIOD_S
        self.status_pub.put(messages.RobotStatus(self.status_pub.next_seq(), self.runtime.now_ns(), "base_link",
                                                 *fields))


def _open_session(runtime: Node, config: zenoh.Config, connect: tuple[str, ...]) -> zenoh.Session | None:
    """The ROS 2 session; retried every second until the robot's router answers (None: stopped)."""
    said = False
    while not runtime.stop_event.is_set():
        try:
            return zenoh.open(config)
        except zenoh.ZError as exc:
            if not said:
                runtime.log.warning("no ROS 2 router at %s yet (%s); retrying every %.0f s", ", ".join(connect),
                                    str(exc).split(" at ")[0], RECONNECT_S)
                said = True
            runtime.stop_event.wait(RECONNECT_S)
    return None


def main(argv: list[str] | None = None) -> int:
    """Run the bridge until SIGINT/SIGTERM."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not (args.watchdog_s > 0 and args.rate_hz > 0 and (args.max_age_s is None or args.max_age_s > 0)
            and args.image_rate_hz >= 0):
        parser.error("--watchdog-s, --rate-hz and --max-age-s must be positive, --image-rate-hz not negative")
    try:
        names.namespace(args.namespace)
        names.namespace(args.bridge_namespace)
    except ValueError as exc:
        parser.error(str(exc))
    if not 0 <= args.domain_id <= 232:
        parser.error("--domain-id must be within 0…232")
    if args.ros2_zenoh_config and not os.path.isfile(args.ros2_zenoh_config):
        parser.error(f"--ros2-zenoh-config {args.ros2_zenoh_config}: no such file")
    connect = tuple(args.ros2_connect or ["tcp/127.0.0.1:7447"])
    try:
        config = ros2_config(args.ros2_mode, connect, config_file=args.ros2_zenoh_config)
    except zenoh.ZError as exc:
        parser.error(f"the ROS 2 session's Zenoh config: {str(exc).split(' at ')[0]}")
    runtime = Node(SPEC, args)
    session = None
    node = None
    try:
        session = _open_session(runtime, config, connect)
        if session is None:
            return 0
        node = Ros2Node(session, runtime.counters, profile=args.profile, domain_id=args.domain_id,
                        namespace=args.namespace, node_name=args.node_name, bridge_namespace=args.bridge_namespace)
        bridge = Bridge(runtime, node, args)
        PaceReporter(runtime)  # subscribed on both sides: a lockstep simulator may start
        runtime.log.info("on the ROS 2 graph as %s/%s (%s, domain %d)", node.namespace.rstrip("/"), args.node_name,
                         args.profile, args.domain_id)
        bridge.run()
    finally:
        if node is not None:
            node.close()
        if session is not None:
            session.close()
        runtime.close()
    return 0
