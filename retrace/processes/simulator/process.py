"""``retrace sim``: the simulated Jackal — the robot, its MCU over a pty, the sim clock and ground truth.

Loop (fixed step 5 ms of sim time, 200 Hz, paced against the wall clock at ``--rate``× real time;
``--rate 0`` runs as fast as the CPU allows):

1. read the emulated MCU's wheel targets (``SimulatedWheels``, the ``WheelModel`` the emulator
   drives) and turn them into the references (vx_r, ω_r) with the Jackal kinematics;
2. step the :class:`~retrace.sim.robot.SimulatedRobot`: eq. (2) dynamics, eq. (1) kinematics with
   the plant's x0 and the terrain's slip/skid layers → true pose; the wheels' travel integrates
   the model velocities, not the slip;
3. ``emulator.tick(sim_now_s)`` so the MCU emulator answers the driver (``retrace jackal-driver
   --port <pty>``) on sim time, exactly as the real MCU would;
4. publish ``sim/clock`` (``Clock``) every 10 ms and ``sim/ground_truth`` (``GroundTruth``, frame
   ``world``) every 20 ms of sim time. Sim time starts at :data:`SIM_EPOCH_NS` (1 s), never 0,
   because 0 means "no clock yet" to the processes running with ``--sim-time``.

``--direct`` skips the MCU: the simulator then takes ``cmd_vel`` itself (it stops 0.5 s of sim time
after the last command arrived) and publishes ``odom`` from its wheel odometry, for fast closed-loop runs without a
driver. All randomness comes from ``--seed``: the same seed gives the same trajectory.
"""

from __future__ import annotations

import argparse
import importlib
import math
import threading
import time
from typing import Any

from retrace import messages
from retrace.bus import keys
from retrace.jackal.kinematics import WHEEL_RADIUS_M, wheel_speeds_from_twist
from retrace.runtime.arguments import ArgumentParser, non_negative_float, positive_float
from retrace.runtime.process import ProcessRuntime, add_process_arguments
from retrace.sim.robot import STEP_S, SimulatedRobot
from retrace.sim.terrain import TERRAINS, TerrainMap
from retrace.sim.wheels import SimulatedWheels
from retrace.sim.world import WorldError, load_world

#: Sim time of the first step, ns (non-zero: BusClock treats 0 as "no clock yet").
SIM_EPOCH_NS = 1_000_000_000
CLOCK_EVERY_STEPS = 2          # 10 ms
GROUND_TRUTH_EVERY_STEPS = 4   # 20 ms, 50 Hz
ODOM_EVERY_STEPS = 4
DIRECT_COMMAND_TIMEOUT_S = 0.5


def _pose(text: str) -> tuple[float, float, float]:
    try:
        x, y, yaw = (float(v) for v in text.split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(f"--start-pose wants X,Y,YAW (m, m, rad), got {text!r}") from None
    if not all(math.isfinite(v) for v in (x, y, yaw)):
        raise argparse.ArgumentTypeError("--start-pose must be finite")
    return x, y, yaw


def build_parser() -> argparse.ArgumentParser:
    """Command-line options of the simulator."""
    parser = ArgumentParser(prog="retrace sim", description=__doc__,
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--terrain", choices=sorted(TERRAINS), default=None,
                        help="terrain everywhere the world has no patch (default: the world's, i.e. indoor)")
    parser.add_argument("--world", default=None, metavar="FILE", help="world TOML file (default: built-in)")
    parser.add_argument("--seed", type=int, default=0, help="seed of every random layer (default 0)")
    parser.add_argument("--rate", type=non_negative_float, default=1.0,
                        help="sim seconds per wall second (default 1; 0 = as fast as possible)")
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
    add_process_arguments(parser, default_name="sim")
    return parser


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

    def __init__(self, wheels: SimulatedWheels) -> None:
        self.wheels = wheels
        self._lock = threading.Lock()
        self._now_s = 0.0
        self._latest: tuple[float, float, float] | None = None  # (arrival sim s, vx, ω)

    def on_command(self, cmd: messages.VelocityCommand) -> None:
        """Keep the newest command and when it arrived."""
        with self._lock:
            self._latest = (self._now_s, cmd.vx_mps, cmd.omega_radps)

    def apply(self, now_s: float) -> None:
        """Set the wheel targets from the newest command, or zero if it is older than the timeout."""
        with self._lock:
            self._now_s = now_s
            latest = self._latest
        if latest is None or now_s - latest[0] > DIRECT_COMMAND_TIMEOUT_S:
            self.wheels.set_targets(0.0, 0.0)
        else:
            self.wheels.set_targets(*wheel_speeds_from_twist(latest[1], latest[2]))


def _make_emulator(wheels: SimulatedWheels, link: str | None, runtime: ProcessRuntime, imu_rate_hz: float = 0.0) -> Any:
    """The MCU emulator on a fresh pty (None if the emulator module is not installed)."""
    try:
        emulator_mod = importlib.import_module("retrace.jackal.emulator")
    except ImportError as exc:
        runtime.log.error("MCU emulator unavailable (%s): use --direct", exc)
        return None
    emulator = emulator_mod.McuEmulator(wheels, emulator_mod.EmulatorConfig(imu_rate_hz=imu_rate_hz))
    path = emulator.open(link)
    runtime.info["pty"] = str(link or path)
    runtime.log.info("emulated MCU on %s%s", path, f" (link {link})" if link else "")
    return emulator


def main(argv: list[str] | None = None) -> int:
    """Run the simulation until SIGINT/SIGTERM."""
    args = build_parser().parse_args(argv)
    if args.rate < 0 or not math.isfinite(args.rate):
        raise SystemExit("retrace sim: --rate must be ≥ 0")
    try:
        world = load_world(args.world)
    except WorldError as exc:
        raise SystemExit(f"retrace sim: {exc}") from None
    terrain_map = world.terrain if args.terrain is None else TerrainMap(args.terrain, world.terrain.patches)
    start = args.start_pose or _start_pose(world.route)
    runtime = ProcessRuntime("simulator", args)
    robot = SimulatedRobot(terrain_map, args.seed, start_pose=start, odom_scale=args.odom_scale,
                           gyro_heading=args.gyro_heading)
    wheels = SimulatedWheels(robot)
    runtime.info.update({"terrain": terrain_map.default, "seed": str(args.seed), "rate": str(args.rate),
                         "world": world.name})
    clock_pub = runtime.bus.publisher(keys.SIM_CLOCK, messages.Clock)
    truth_pub = runtime.bus.publisher(keys.SIM_GROUND_TRUTH, messages.GroundTruth)
    direct = DirectCommands(wheels) if args.direct else None
    odom_pub = runtime.bus.publisher(keys.ODOM, messages.WheelOdometry) if direct else None
    if direct:
        runtime.bus.subscribe(keys.CMD_VEL, messages.VelocityCommand, direct.on_command)
    emulator = None if direct else _make_emulator(wheels, args.pty_link, runtime, args.imu_rate_hz)
    runtime.state = "running"
    try:
        _run(runtime, robot, wheels, emulator, direct, clock_pub, truth_pub, odom_pub, args.rate)
    finally:
        if emulator is not None:
            emulator.stop()
        runtime.close()
    return 0


def _run(runtime: ProcessRuntime, robot: SimulatedRobot, wheels: SimulatedWheels, emulator: Any,
         direct: DirectCommands | None, clock_pub: Any, truth_pub: Any, odom_pub: Any, rate: float) -> None:
    """The fixed-step loop, paced at ``rate``× real time."""
    step = 0
    wall_start = time.monotonic()
    sim_start_s = SIM_EPOCH_NS / 1e9
    while not runtime.stop_event.is_set():
        now_ns = SIM_EPOCH_NS + round(step * STEP_S * 1e9)
        now_s = now_ns / 1e9
        if direct is not None:
            direct.apply(now_s)
        if emulator is not None:
            emulator.tick(now_s)
        if step % CLOCK_EVERY_STEPS == 0:
            clock_pub.put(messages.Clock(clock_pub.next_seq(), now_ns, "", rate=rate))
        if step % GROUND_TRUTH_EVERY_STEPS == 0:
            truth = robot.ground_truth()
            truth_pub.put(messages.GroundTruth(truth_pub.next_seq(), now_ns, "world", truth.x_m, truth.y_m,
                                               truth.yaw_rad, truth.vx_mps, truth.vy_mps, truth.omega_radps,
                                               truth.terrain))
        if odom_pub is not None and step % ODOM_EVERY_STEPS == 0:
            _publish_odom(odom_pub, robot, now_ns)
        wheels.step(STEP_S)
        step += 1
        runtime.counters.add("steps")
        if rate > 0:
            ahead_s = wall_start + (step * STEP_S) / rate - time.monotonic()
            if ahead_s > 0.002:
                runtime.stop_event.wait(ahead_s)
            elif ahead_s < -0.5:  # fell far behind (machine busy): resynchronise, do not burst
                runtime.counters.add("late_resync")
                wall_start = time.monotonic() - (step * STEP_S) / rate
    runtime.log.info("stopped at sim time %.3f s after %d steps", sim_start_s + step * STEP_S, step)


def _publish_odom(pub: Any, robot: SimulatedRobot, now_ns: int) -> None:
    odom = robot.odometry()
    vx, omega = robot.model_velocity
    reading = robot.wheel_reading()
    pub.put(messages.WheelOdometry(
        pub.next_seq(), now_ns, "odom", odom.x_m, odom.y_m, odom.yaw_rad, vx, omega,
        reading.left_travel_rad * WHEEL_RADIUS_M, reading.right_travel_rad * WHEEL_RADIUS_M,
        reading.left_velocity_radps * WHEEL_RADIUS_M, reading.right_velocity_radps * WHEEL_RADIUS_M,
    ))
