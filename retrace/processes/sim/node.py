"""``retrace sim``: the simulated Jackal — the robot, its MCU over a pty, the sim clock and ground truth.

Loop (fixed step 5 ms of sim time, 200 Hz, never faster than ``--rate``× real time; ``--rate 0``
sets no limit):

1. read the emulated MCU's wheel targets (``SimulatedWheels``, the ``WheelModel`` the emulator
   drives) and turn them into the references (vx_r, ω_r) with the Jackal kinematics;
2. step the :class:`~retrace.sim.robot.SimulatedRobot`: eq. (2) dynamics, eq. (1) kinematics with
   the plant's x0 and the terrain's slip/skid layers → true pose; the wheels' travel integrates
   the model velocities, not the slip;
3. ``emulator.tick(sim_now_s)`` so the MCU emulator answers the driver (``retrace jackal-driver
   --port <pty>``) on sim time, exactly as the real MCU would;
4. publish ``sim/clock`` (``Clock``, every 20 ms and whenever it holds) and ``sim/ground_truth``
   (``GroundTruth``, frame ``world``) every 20 ms of sim time. Sim time starts at :data:`SIM_EPOCH_NS` (1 s), never 0,
   because 0 means "no clock yet" to the processes running with ``--sim-time``.

``--lockstep NAME,…`` paces the simulation by the pipeline (lockstep, see ``retrace.sim.pacing``):
sim time starts once every named participant has reported on ``sim/pace``, and advances only
while they keep up: the camera (``camera``) has rendered its frame, the planner (``planner``) has
taken every frame a reorder window behind, the driver (``jackal_driver``) has written the command
answering each odometry message (``cmd_vel`` with ``--direct``: the simulator has received it).
While it holds, the emulated MCU keeps serving the driver at the held time. Without it the
simulation runs by the wall clock alone, whether or not the pipeline keeps up.

``--direct`` skips the MCU: the simulator then takes ``cmd_vel`` itself (it stops 0.5 s of sim time
after the last command arrived) and publishes ``odom`` from its wheel odometry, for fast closed-loop runs without a
driver. All randomness comes from ``--seed``: the same seed gives the same trajectory.
``--ros2 ENDPOINT`` skips the MCU too: the simulator is then a ROS 2 Jackal over rmw_zenoh (``sim.ros2_robot``).
"""

from __future__ import annotations

import argparse
import contextlib
import importlib
import math
import os
import select
import threading
import time
from collections.abc import Callable
from typing import Any

from retrace import messages
from retrace.bus import keys
from retrace.jackal.kinematics import WHEEL_RADIUS_M, wheel_speeds_from_twist
from retrace.runtime.arguments import ArgumentParser, non_negative_float, positive_float
from retrace.runtime.help_text import plain
from retrace.runtime.node import InputSpec, Node, NodeSpec, OutputSpec, option
from retrace.runtime.process import add_process_arguments
from retrace.sim.pacing import SIMULATOR, LagMeter, Lockstep
from retrace.sim.robot import STEP_S, SimulatedRobot
from retrace.sim.schedule import CLOCK_EVERY_STEPS, GROUND_TRUTH_EVERY_STEPS, ODOM_EVERY_STEPS, SIM_EPOCH_NS, STEP_NS
from retrace.sim.terrain import TERRAINS, TerrainMap
from retrace.sim.wheels import SimulatedWheels
from retrace.sim.world import WorldError, load_world

DIRECT_COMMAND_TIMEOUT_S = 0.5
#: While the simulation holds, sim/clock is repeated this often (wall time).
CLOCK_REPEAT_S = 0.1
#: Lockstep starts this long (wall time) after the last participant reported.
START_SETTLE_S = 0.3
#: Before the start the simulator holds this much before its first step's time.
START_MARGIN_NS = 1_000_000
#: --direct --lockstep: the participant that stands for commands the simulator takes itself.
DIRECT_PARTICIPANT = "cmd_vel"


def _pose(text: str) -> tuple[float, float, float]:
    try:
        x, y, yaw = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--start-pose wants X,Y,YAW (m, m, rad), got {text!r}") from None
    if not all(math.isfinite(v) for v in (x, y, yaw)):
        raise argparse.ArgumentTypeError("--start-pose must be finite")
    return x, y, yaw


def _names(text: str) -> tuple[str, ...]:
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    try:
        for name in names:
            keys.check_chunk(name)
    except ValueError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None
    return names


def build_parser() -> argparse.ArgumentParser:
    """Command-line options of the simulator."""
    parser = ArgumentParser(prog="retrace sim", description=plain(__doc__),
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--terrain", choices=sorted(TERRAINS), default=None,
                        help="terrain everywhere the world has no patch (default: the world's, i.e. indoor)")
    parser.add_argument("--world", default=None, metavar="FILE", help="world TOML file (default: built-in)")
    parser.add_argument("--seed", type=int, default=0, help="seed of every random layer (default 0)")
    parser.add_argument("--rate", type=non_negative_float, default=1.0,
                        help="at most this many sim seconds per wall second (default 1; 0: no limit)")
    parser.add_argument("--lockstep", type=_names, default=(), metavar="NAME,…",
                        help="wait for these participants (their process names: camera, planner, "
                             "jackal_driver; cmd_vel with --direct): sim time moves only while they keep up")
    parser.add_argument("--lockstep-timeout-s", type=positive_float, default=5.0,
                        help="a participant that holds the simulation this long (wall time) is skipped "
                             "until it reports again (default 5)")
    parser.add_argument("--lockstep-start-timeout-s", type=positive_float, default=60.0,
                        help="start without the participants that have not reported after this long (default 60)")
    parser.add_argument("--pty-link", default=None, metavar="PATH",
                        help="symlink to the emulated MCU's pty (give it to jackal-driver --port)")
    parser.add_argument("--start-pose", type=_pose, default=None, metavar="X,Y,YAW",
                        help="initial pose in the world (m, m, rad; default: the route's start)")
    parser.add_argument("--odom-scale", type=positive_float, default=1.0,
                        help="encoder scale factor k (0.7–1.3 corrupts odometry; default 1)")
    parser.add_argument("--gyro-heading", action="store_true",
                        help="--direct odometry takes heading from a simulated gyro, not the wheels")
    parser.add_argument("--imu-rate-hz", type=non_negative_float, default=0.0,
                        help="the emulated MCU publishes imu/data_raw (the true yaw rate) at this rate (0: not)")
    parser.add_argument("--direct", action="store_true",
                        help="no MCU/driver: take cmd_vel directly and publish odom")
    parser.add_argument("--ros2", default=None, metavar="ENDPOINT",
                        help="no MCU: be a ROS 2 Jazzy Jackal over rmw_zenoh, a Zenoh router on ENDPOINT "
                             "(drive it with retrace ros2-bridge --ros2-connect ENDPOINT; see sim/ros2_robot.py)")
    parser.add_argument("--ros2-namespace", default="j100_0000", help="its ROS namespace (default j100_0000)")
    add_process_arguments(parser, default_name="sim")
    return parser


SPEC = NodeSpec(
    name="sim", parser=build_parser,
    about="the simulated Jackal: the robot and its slip, the emulated MCU on a pty, sim time, ground truth",
    inputs=(
        InputSpec(keys.SIM_PACE + "/*", messages.Pace, "where each lockstep participant stands", optional=True),
        InputSpec(keys.CMD_VEL, messages.VelocityCommand, "commands taken directly (no MCU, no driver)",
                  when=option("direct")),
    ),
    outputs=(
        OutputSpec(keys.SIM_CLOCK, messages.Clock, "every 20 ms of sim time and at each hold", "simulation time"),
        OutputSpec(keys.SIM_GROUND_TRUTH, messages.GroundTruth, "every 20 ms of sim time (50 Hz)",
                   "the robot's true pose and velocity"),
        OutputSpec(keys.ODOM, messages.WheelOdometry, "50 Hz of sim time", "wheel odometry, with no driver",
                   when=option("direct")),
    ),
)


def _start_pose(world_route: tuple[tuple[float, float], ...]) -> tuple[float, float, float]:
    if len(world_route) >= 2:
        (x0, y0), (x1, y1) = world_route[0], world_route[1]
        return x0, y0, math.atan2(y1 - y0, x1 - x0)
    return (0.0, 0.0, 0.0)


class DirectCommands:
    """``cmd_vel`` straight to the wheels (``--direct``), stopping when commands go stale.

    Staleness is judged on the sim time at which a command *arrived*, not on its stamp, so a
    command stamped on another clock can neither be refused for ever nor hold the wheels turning.
    """

    def __init__(self, wheels: SimulatedWheels, on_command: Callable[[int], None] | None = None) -> None:
        self.wheels = wheels
        self.on_command_stamp = on_command
        self._lock = threading.Lock()
        self._now_s = 0.0
        self._latest: tuple[float, float, float] | None = None  # (arrival sim s, vx, ω)

    def on_command(self, cmd: messages.VelocityCommand) -> None:
        """Keep the newest command and when it arrived."""
        with self._lock:
            self._latest = (self._now_s, cmd.vx_mps, cmd.omega_radps)
        if self.on_command_stamp is not None:  # lockstep: the command answering our odometry came
            self.on_command_stamp(cmd.stamp_ns)

    def apply(self, now_s: float) -> None:
        """Set the wheel targets from the newest command, or zero if it is older than the timeout."""
        with self._lock:
            self._now_s = now_s
            latest = self._latest
        if latest is None or now_s - latest[0] > DIRECT_COMMAND_TIMEOUT_S:
            self.wheels.set_targets(0.0, 0.0)
        else:
            self.wheels.set_targets(*wheel_speeds_from_twist(latest[1], latest[2]))


def _make_emulator(wheels: SimulatedWheels, link: str | None, runtime: Node,
                   imu_rate_hz: float = 0.0) -> Any:
    """The MCU emulator on a fresh pty (None if the emulator module is not installed)."""
    try:
        emulator_mod = importlib.import_module("retrace.jackal.emulator")
    except ImportError as exc:
        runtime.log.error("MCU emulator unavailable (%s): use --direct", exc)
        return None
    # The driver runs on sim time too: the MCU's clock is the host's (exact stamps, Feedback on a grid).
    emulator = emulator_mod.McuEmulator(wheels, emulator_mod.EmulatorConfig(imu_rate_hz=imu_rate_hz,
                                                                             clock_is_host_time=True))
    path = emulator.open(link)
    runtime.info["pty"] = str(link or path)
    runtime.log.info("emulated MCU on %s%s", path, f" (link {link})" if link else "")
    return emulator


def main(argv: list[str] | None = None) -> int:
    """Run the simulation until SIGINT/SIGTERM."""
    args = build_parser().parse_args(argv)
    if args.rate < 0 or not math.isfinite(args.rate):
        raise SystemExit("retrace sim: --rate must be ≥ 0")
    if not (args.lockstep_timeout_s > 0 and args.lockstep_start_timeout_s > 0):
        raise SystemExit("retrace sim: --lockstep-timeout-s and --lockstep-start-timeout-s must be positive")
    try:
        world = load_world(args.world)
    except WorldError as exc:
        raise SystemExit(f"retrace sim: {exc}") from None
    terrain_map = world.terrain if args.terrain is None else TerrainMap(args.terrain, world.terrain.patches)
    start = args.start_pose or _start_pose(world.route)
    runtime = Node(SPEC, args)
    robot = SimulatedRobot(terrain_map, args.seed, start_pose=start, odom_scale=args.odom_scale,
                           gyro_heading=args.gyro_heading)
    wheels = SimulatedWheels(robot)
    runtime.info.update({"terrain": terrain_map.default, "seed": str(args.seed), "rate": str(args.rate),
                         "world": world.name, "lockstep": ",".join(args.lockstep)})
    loop = SimLoop(runtime, robot, wheels, args)
    runtime.state = "running"
    try:
        loop.run()
    finally:
        loop.close()
        runtime.close()
    return 0


def _ros2_robot(wheels: SimulatedWheels, runtime: Node, args: argparse.Namespace,
                on_command: Callable[[int], None]) -> Any:
    from retrace.sim.ros2_robot import Ros2Robot

    try:
        return Ros2Robot(wheels, runtime, args.ros2, args.ros2_namespace, on_command)
    except ValueError as exc:
        runtime.close()
        raise SystemExit(f"retrace sim: --ros2: {exc}") from None


class SimLoop:
    """The fixed-step loop: physics, the emulated MCU, clock and ground truth, paced by the wall
    clock (``--rate``) and, with ``--lockstep``, by the pipeline."""

    def __init__(self, runtime: Node, robot: SimulatedRobot, wheels: SimulatedWheels,
                 args: argparse.Namespace) -> None:
        self.runtime, self.robot, self.wheels, self.rate = runtime, robot, wheels, args.rate
        self._now_ns = SIM_EPOCH_NS  # the step being taken (pace callbacks read it)
        self.clock_pub = runtime.output(keys.SIM_CLOCK)
        self.truth_pub = runtime.output(keys.SIM_GROUND_TRUTH)
        self.lockstep = Lockstep(args.lockstep, args.lockstep_timeout_s) if args.lockstep else None
        self.start_timeout_s = args.lockstep_start_timeout_s
        self.lags = LagMeter()
        self._cond = threading.Condition()
        self._wake_r, self._wake_w = os.pipe()  # a pace report wakes a loop waiting on the pty
        os.set_blocking(self._wake_w, False)
        self.ros2 = _ros2_robot(wheels, runtime, args, self._on_direct_command) if args.ros2 else None
        self.direct = self.ros2 or (DirectCommands(wheels, self._on_direct_command) if args.direct else None)
        self.odom_pub = (self.ros2.odometry if self.ros2 else runtime.output(keys.ODOM) if self.direct else None)
        if self.direct and not self.ros2:
            runtime.subscribe(keys.CMD_VEL, self.direct.on_command)
        runtime.subscribe(keys.SIM_PACE + "/*", self._on_pace)
        if self.lockstep is not None and self.direct is not None:  # the simulator takes the commands itself
            self.lockstep.on_pace(messages.Pace(0, 0, "", DIRECT_PARTICIPANT, upstream=SIMULATOR))
        self.emulator = None if self.direct else _make_emulator(wheels, args.pty_link, runtime, args.imu_rate_hz)
        self._last_clock_ns = 0
        self._clock_published_s = -1e9
        self._sent_feedback_s: float | None = None
        self.hold_wall_s = 0.0

    # ------------------------------------------------------------------ pacing input
    def _on_pace(self, pace: messages.Pace) -> None:
        with self._cond:
            if self.lockstep is not None and not self.lockstep.on_pace(pace, self._now_ns):
                self.runtime.counters.add("pace_refused")  # stamped after sim time: a clock gone wrong
                return
            self.lags.on_pace(pace, self._now_ns)
            self._cond.notify_all()
        with contextlib.suppress(OSError):
            os.write(self._wake_w, b"p")

    def _on_direct_command(self, stamp_ns: int) -> None:
        self._on_pace(messages.Pace(0, 0, "", DIRECT_PARTICIPANT, upstream=SIMULATOR, handled_ns=stamp_ns))

    # ------------------------------------------------------------------ the loop
    def run(self) -> None:
        stop = self.runtime.stop_event
        step = 0
        if self.lockstep is not None and not self._wait_for_participants():
            return
        started_wall = wall_anchor = time.monotonic()
        anchor_step = 0
        while not stop.is_set():
            now_ns = SIM_EPOCH_NS + step * STEP_NS
            if self.lockstep is not None and not self._hold(now_ns):
                break
            self._step(step, now_ns)
            step += 1
            self.runtime.counters.add("steps")
            wall = time.monotonic()
            if self.rate > 0:
                ahead_s = wall_anchor + ((step - anchor_step) * STEP_S) / self.rate - wall
                if ahead_s > 0.002:
                    stop.wait(ahead_s)
                elif ahead_s < (-0.02 if self.lockstep is not None else -0.5):
                    # behind (the pipeline held it, or the machine is busy): never burst to catch up
                    if self.lockstep is None:
                        self.runtime.counters.add("late_resync")
                    wall_anchor, anchor_step = wall, step
            if step % 200 == 0:  # once a second of sim time
                elapsed = max(1e-9, time.monotonic() - started_wall)
                self.runtime.info["real_time_factor"] = f"{step * STEP_S / elapsed:.2f}"
                with self._cond:
                    self.runtime.info.update(self.lags.summary())
                self.runtime.info["hold_wall_s"] = f"{self.hold_wall_s:.2f}"
        self.runtime.log.info("stopped at sim time %.3f s after %d steps", self._now_ns / 1e9, step)

    def _step(self, step: int, now_ns: int) -> None:
        now_s = now_ns / 1e9
        with self._cond:
            self._now_ns = now_ns
        if self.direct is not None:
            self.direct.apply(now_s)
        if self.emulator is not None:
            self.emulator.tick(now_s)
            self._note_feedback()
        if step % CLOCK_EVERY_STEPS == 0:
            self._publish_clock(now_ns)
        if step % GROUND_TRUTH_EVERY_STEPS == 0:
            truth = self.robot.ground_truth()
            self.truth_pub.put(messages.GroundTruth(
                self.truth_pub.next_seq(), now_ns, "world", truth.x_m, truth.y_m, truth.yaw_rad, truth.vx_mps,
                truth.vy_mps, truth.omega_radps, truth.terrain))
        if self.odom_pub is not None and step % ODOM_EVERY_STEPS == 0:
            _publish_odom(self.odom_pub, self.robot, now_ns)
            self._sent(now_ns)
        self.wheels.step(STEP_S)

    def _publish_clock(self, now_ns: int, again: bool = False) -> None:
        """sim/clock at ``now_ns`` (``again``: even if already published, for late joiners)."""
        if now_ns < self._last_clock_ns or (now_ns == self._last_clock_ns and not again):
            return
        self._clock_published_s = time.monotonic()
        # under lockstep the clock moves only with its messages: nobody runs it on during a hold
        rate = 0.0 if self.lockstep is not None else self.rate
        self.clock_pub.put(messages.Clock(self.clock_pub.next_seq(), now_ns, "", rate=rate))
        self._last_clock_ns = now_ns

    def _note_feedback(self) -> None:
        sent = self.emulator.last_feedback_s if self.emulator is not None else None
        if sent is not None and sent != self._sent_feedback_s:
            self._sent_feedback_s = sent
            self._sent(round(sent * 1e9))

    def _sent(self, stamp_ns: int) -> None:
        with self._cond:
            self.lags.on_sent(stamp_ns)
            if self.lockstep is not None:
                self.lockstep.sim_sent_ns = stamp_ns

    # ------------------------------------------------------------------ lockstep waits
    def _wait_for_participants(self) -> bool:
        """Hold sim time just before its start until every participant has reported, the last one
        START_SETTLE_S ago (so that everyone's subscriptions have reached everyone: the first
        odometry must not be lost), serving the driver's handshake meanwhile (False: stopped)."""
        assert self.lockstep is not None
        deadline = time.monotonic() + self.start_timeout_s
        before_start_ns = SIM_EPOCH_NS - START_MARGIN_NS  # no Feedback is due yet: it comes at the start
        self._publish_clock(before_start_ns)
        logged = 0.0
        complete_since: float | None = None
        while not self.runtime.stop_event.is_set():
            with self._cond:
                missing = self.lockstep.missing()
            if missing:
                complete_since = None
            elif complete_since is None:
                complete_since = time.monotonic()
            elif time.monotonic() - complete_since >= START_SETTLE_S:
                self.runtime.log.info("lockstep with %s: starting", ", ".join(sorted(self.lockstep.participants)))
                return True
            now = time.monotonic()
            if now > deadline:
                for name in missing:
                    self.runtime.counters.add("lockstep_timeouts")
                    self.runtime.log.warning("lockstep: %s did not report within %.0f s: starting without it",
                                             name, self.start_timeout_s)
                    with self._cond:
                        self.lockstep.give_up_waiting(name, "never reported")
                continue
            if missing and now - logged > 10.0:
                logged = now
                self.runtime.log.info("lockstep: waiting for %s", ", ".join(missing))
            self._serve(before_start_ns / 1e9, 0.05)
        return False

    def _hold(self, now_ns: int) -> bool:
        """Wait until the participants let the simulation step to ``now_ns`` (False: stopped)."""
        assert self.lockstep is not None
        began: float | None = None
        while True:
            with self._cond:
                verdict = self.lockstep.verdict(now_ns, time.monotonic())
                timeouts = list(self.lockstep.timeouts)
                self.lockstep.timeouts.clear()
            for what in timeouts:
                self.runtime.counters.add("lockstep_timeouts")
                self.runtime.log.warning("lockstep: not waiting for %s (skipped until it reports again)", what)
            if verdict.go:
                break
            if self.runtime.stop_event.is_set():
                return False
            if began is None:
                began = time.monotonic()
                self.runtime.counters.add("holds")
                self.runtime.counters.add(f"held_by_{verdict.holder}")
                self._publish_clock(now_ns)
            self._serve(now_ns / 1e9, 0.05)
        if began is not None:
            self.hold_wall_s += time.monotonic() - began
        return True

    def _serve(self, now_s: float, timeout_s: float) -> None:
        """Wait for a pace report or the driver's bytes, serving the emulated MCU at ``now_s``; the
        held time is published again every CLOCK_REPEAT_S, so a process that joins during a hold
        knows what time it is."""
        if time.monotonic() - self._clock_published_s > CLOCK_REPEAT_S:
            self._publish_clock(round(now_s * 1e9), again=True)
        fds = [self._wake_r]
        master = getattr(self.emulator, "master_fd", None)
        if master is not None:
            fds.append(master)
        try:
            ready, _, _ = select.select(fds, [], [], timeout_s)
        except (OSError, ValueError):
            ready = []
        if self._wake_r in ready:
            with contextlib.suppress(OSError):
                os.read(self._wake_r, 4096)
        if self.emulator is not None:
            self.emulator.tick(now_s)  # the driver's handshake and commands, at the held time
            self._note_feedback()

    def close(self) -> None:
        if self.emulator is not None:
            self.emulator.stop()
        if self.ros2 is not None:
            self.ros2.close()
        for fd in (self._wake_r, self._wake_w):
            with contextlib.suppress(OSError):
                os.close(fd)


def _publish_odom(pub: Any, robot: SimulatedRobot, now_ns: int) -> None:
    odom = robot.odometry()
    vx, omega = robot.model_velocity
    reading = robot.wheel_reading()
    pub.put(messages.WheelOdometry(
        pub.next_seq(), now_ns, "odom", odom.x_m, odom.y_m, odom.yaw_rad, vx, omega,
        reading.left_travel_rad * WHEEL_RADIUS_M, reading.right_travel_rad * WHEEL_RADIUS_M,
        reading.left_velocity_radps * WHEEL_RADIUS_M, reading.right_velocity_radps * WHEEL_RADIUS_M,
    ))
