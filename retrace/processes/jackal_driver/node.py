"""The Jackal base driver: ``cmd_vel`` in, ``Drive`` out over rosserial; ``odom`` and ``status`` back.

The only process that touches the motors, so the last software line of safety:

* Drive frames go out at 50 Hz on the process clock (sim time under ``--sim-time``) *and* at
  least at 50 Hz of wall time, zeros included, so a stopped simulation clock still gets zeros.
* Watchdog: no accepted command for ``--watchdog-s`` on either clock → zero wheels at once
  (not ramped); recovery ramps up again under the acceleration limits. The loop checks every
  5 ms and trips 15 ms early, so the zero is on the wire within ``--watchdog-s`` of the last
  command's receipt.
* Commands must be fresh: stamped within ``--max-command-age-s`` before the robot's clock (and
  not ``--max-command-ahead-s`` after it); per source, seq must increase; a source whose seq falls
  back to 1 or that was quiet for at least the watchdog time is taken as restarted
  (drive.CommandGate). Refused commands are counted and logged.
* Under ``--sim-time`` odometry is stamped with the MCU's Feedback stamp (the emulated MCU runs on
  sim time) and each accepted command goes out at once, its stamp reported on ``sim/pace``, so a
  lockstep simulator steps only once the command answering its odometry is on the wire.
* An md5 mismatch on ``cmd_drive`` or ``feedback`` means no Drive is ever sent; a mismatched
  ``status`` or ``imu/data_raw`` is not decoded. Until the MCU has announced ``status`` (and the
  IMU, with ``--heading imu``) topics are requested again, and while no Status (IMU sample) is
  fresh the fault ``no_status`` (``no_imu``) says so: an e-stop is only seen through Status.
* Serial garbage, bad checksums and malformed payloads are counted, logged (rate-limited) and
  skipped; a silent MCU is re-handshaken and a vanished port reopened, without a restart.
"""

from __future__ import annotations

import argparse
import collections
import contextlib
import math
import os
import select
import threading
import time

import serial

from retrace import messages
from retrace.bus import keys
from retrace.core.freshness import stamp_problem
from retrace.core.ssmr import Limits
from retrace.jackal import jackal_messages as jm
from retrace.jackal import rosserial
from retrace.jackal.drive import CommandGate, TwistLimiter, wheel_targets
from retrace.jackal.host_session import REFUSED, HostSession, SessionConfig
from retrace.jackal.kinematics import MAX_SPEED_MPS, MAX_YAW_RATE_RADPS, wheel_speeds_from_twist
from retrace.jackal.odometry import WheelOdometer
from retrace.runtime.arguments import ArgumentParser, float_up_to, non_negative_float, positive_float, positive_int
from retrace.runtime.help_text import plain
from retrace.runtime.node import InputSpec, Node, NodeSpec, OutputSpec
from retrace.runtime.pace import PaceReporter
from retrace.runtime.process import add_process_arguments
from retrace.sim.pacing import SIMULATOR

CHECK_PERIOD_S = 0.005  # watchdog and port poll granularity
#: The watchdog trips this much before --watchdog-s: one check period plus the time to get the
#: zero through the loop and the port, so the zero reaches the MCU within --watchdog-s.
WATCHDOG_MARGIN_S = 3 * CHECK_PERIOD_S
STATUS_PERIOD_S = 1.0
BATTERY_WARN_V = 24.0  # jackal_diagnostic_updater warning threshold
#: Status comes at 1 Hz, imu/data_raw at 50 Hz: older than this (process clock) is no news.
STATUS_TIMEOUT_S = 3.0
IMU_TIMEOUT_S = 0.5
SHOWN_COUNTERS = ("checksum_errors", "resyncs", "decode_errors", "unknown_topic_frames", "rejected_commands",
                  "handshakes", "sessions_lost", "watchdog_trips", "encoder_jumps", "port_errors",
                  "topic_rerequests")


def build_parser() -> argparse.ArgumentParser:
    """Command-line options of the driver."""
    parser = ArgumentParser(prog="retrace jackal-driver", description=plain(__doc__),
                            formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--port", required=True,
                        help="serial device of the MCU: /dev/jackal on the robot, a pty in tests")
    parser.add_argument("--baud", type=positive_int, default=115200, help="baud rate (default 115200, 8N1)")
    parser.add_argument("--watchdog-s", type=positive_float, default=0.25,
                        help="zero the wheels when no fresh command arrived for this long (s)")
    parser.add_argument("--max-speed-mps", type=float_up_to(MAX_SPEED_MPS, "m/s"), default=MAX_SPEED_MPS,
                        help=f"|v| limit (m/s, default and most {MAX_SPEED_MPS:g})")
    parser.add_argument("--max-yaw-rate-radps", type=float_up_to(MAX_YAW_RATE_RADPS, "rad/s"),
                        default=MAX_YAW_RATE_RADPS, help=f"|ω| limit (rad/s, default and most {MAX_YAW_RATE_RADPS:g})")
    parser.add_argument("--max-accel-mps2", type=positive_float, default=20.0, help="|dv/dt| limit (m/s²)")
    parser.add_argument("--max-yaw-accel-radps2", type=positive_float, default=25.0, help="|dω/dt| limit (rad/s²)")
    parser.add_argument("--drive-rate-hz", type=positive_float, default=50.0, help="Drive stream rate (Hz)")
    parser.add_argument("--silence-s", type=positive_float, default=1.0,
                        help="re-handshake when no Feedback arrived for this long (s)")
    parser.add_argument("--sync-timeout-s", type=positive_float, default=5.0,
                        help="re-handshake when no time request or TopicInfo arrived for this long (s)")
    parser.add_argument("--reopen-s", type=positive_float, default=2.0,
                        help="retry opening a missing port this often (s)")
    parser.add_argument("--max-command-age-s", type=positive_float, default=0.2,
                        help="refuse a command stamped longer than this before the robot's clock (s)")
    parser.add_argument("--max-command-ahead-s", type=non_negative_float, default=0.05,
                        help="refuse a command stamped longer than this after the robot's clock (s)")
    parser.add_argument("--odom-stamp", choices=["auto", "mcu", "arrival"], default="auto",
                        help="stamp odometry with the MCU's Feedback stamp or the time it arrived "
                             "(default auto: the MCU's under --sim-time, arrival otherwise)")
    parser.add_argument("--heading", choices=["wheels", "imu"], default="wheels",
                        help="odometry heading from the wheels, or integrated from the MCU's "
                             "imu/data_raw yaw rate (as the stock odometry/filtered; falls back to the "
                             "wheels while no IMU sample comes)")
    add_process_arguments(parser, default_name="jackal_driver")
    return parser


SPEC = NodeSpec(
    name="jackal_driver", parser=build_parser, paced=True,
    about="the Jackal's MCU over rosserial: velocity commands to the wheels, odometry and status back",
    inputs=(InputSpec(keys.CMD_VEL, messages.VelocityCommand, "the selected command: fresh by stamp, or zero"),),
    outputs=(
        OutputSpec(keys.ODOM, messages.WheelOdometry, "per MCU Feedback (50 Hz)", "wheel odometry"),
        OutputSpec(keys.STATUS, messages.RobotStatus, "on change, 1 Hz", "e-stop, battery, faults, watchdog",
                   tools=True),
    ),
)


class JackalDriver:
    """Serial loop on the main thread; commands arrive on a Zenoh callback thread."""

    def __init__(self, runtime: Node, args: argparse.Namespace) -> None:
        self.runtime, self.args = runtime, args
        self.log = runtime.log
        self.warn = runtime.limited_log
        self.counters = runtime.counters
        self.sim_time = bool(args.sim_time)
        self.period_s = 1.0 / args.drive_rate_hz
        self.gate = CommandGate(args.watchdog_s, check_period_s=WATCHDOG_MARGIN_S, wall_watchdog=not self.sim_time)
        self.max_age_ns = round(args.max_command_age_s * 1e9)
        self.max_ahead_ns = round(args.max_command_ahead_s * 1e9)
        self.mcu_stamps = args.odom_stamp == "mcu" or (args.odom_stamp == "auto" and self.sim_time)
        self.pace = PaceReporter(runtime, upstream=SIMULATOR, announce=False)  # joins once the MCU answers
        self._fresh: messages.VelocityCommand | None = None  # sim time: accepted, not yet written
        self._last_command_stamp_ns: int | None = None
        self._wake_r, self._wake_w = os.pipe()  # an accepted command wakes the serial loop
        os.set_blocking(self._wake_w, False)
        self.gate_lock = threading.Lock()
        self.limiter = TwistLimiter(Limits(args.max_speed_mps, args.max_yaw_rate_radps,
                                           args.max_accel_mps2, args.max_yaw_accel_radps2))
        wanted = (jm.STATUS.name, jm.IMU.name) if args.heading == "imu" else (jm.STATUS.name,)
        self.session = HostSession(SessionConfig(silence_s=args.silence_s, sync_timeout_s=args.sync_timeout_s,
                                                 wanted=wanted))
        self.parser = rosserial.FrameParser()
        top_wheel_radps = wheel_speeds_from_twist(args.max_speed_mps, args.max_yaw_rate_radps)[1]
        self.odometer = WheelOdometer(heading_from_gyro=args.heading == "imu", top_wheel_speed_radps=top_wheel_radps)
        self.port: serial.Serial | None = None
        self._next_open_s = 0.0
        self._reported: collections.Counter[str] = collections.Counter()
        self._last_drive_wall_s = -1e9
        self._last_drive_clock_s = -1e9
        self._tripped = True
        self._feedback: jm.Feedback | None = None
        self._status: jm.Status | None = None
        self._status_clock_s: float | None = None  # when this session's newest Status came
        self._imu_clock_s: float | None = None  # when this session's newest IMU sample came
        self._last_robot_status: tuple | None = None
        self._next_status_s = 0.0
        self._next_wifi_s = 0.0
        self._was_synced = False
        self._latched = False  # the odometer was latched for the current session
        self._oldest_accepted_ms = -math.inf
        self.odom_pub = runtime.output(keys.ODOM)
        self.status_pub = runtime.output(keys.STATUS)
        runtime.subscribe(keys.CMD_VEL, self.on_command)
        runtime.info.update(port=args.port, session="closed")
        for name in SHOWN_COUNTERS:  # shown by `retrace status` even while still zero
            self.counters.add(name, 0)

    # ---------------------------------------------------------------- time
    def clock_s(self) -> float:
        """The process clock in s (sim time under --sim-time, wall otherwise)."""
        return self.runtime.now_ns() / 1e9

    # ---------------------------------------------------------------- commands (Zenoh thread)
    def on_command(self, command: messages.VelocityCommand) -> None:
        wall = time.monotonic()
        now_ns = self.runtime.now_ns()
        if self.sim_time and now_ns == 0:  # no sim clock yet: nothing to judge it by, and nothing drives
            self.counters.add("commands_before_clock")
            return
        problem = stamp_problem(command.stamp_ns, now_ns, self.max_age_ns, self.max_ahead_ns)
        if problem is not None:
            counter, why = problem
            self.counters.add(f"{counter}_commands_refused")
            self.counters.add("rejected_commands")
            self.warn.warning(counter, "refused a command from %r: %s", command.source, why)
            return
        with self.gate_lock:
            reason = self.gate.offer(command, self.clock_s() if self.sim_time else wall, wall)
            if reason is None and self.sim_time:
                self._fresh = command
        if reason is None:
            self.counters.add("accepted_commands")
            age_ms = (now_ns - command.stamp_ns) / 1e6
            if age_ms > self._oldest_accepted_ms:  # the stalest command it acted on, by the robot's clock
                self._oldest_accepted_ms = age_ms
                self.runtime.info["oldest_accepted_command_ms"] = f"{age_ms:.1f}"
            if self.sim_time:
                with contextlib.suppress(OSError):
                    os.write(self._wake_w, b"c")
        else:
            self.counters.add("rejected_commands")
            self.warn.warning("command", "rejected a command: %s", reason)

    # ---------------------------------------------------------------- the loop
    def run(self) -> None:
        self.runtime.state = "running"
        while not self.runtime.stop_event.is_set():
            now = time.monotonic()
            if self.port is None:
                if now >= self._next_open_s:
                    self._open(now)
                if self.port is None:
                    self._tick_without_port(now)
                    self.runtime.stop_event.wait(CHECK_PERIOD_S * 4)
                    continue
            try:
                self._serve_port()
            except (serial.SerialException, OSError) as exc:
                self._close_port(f"port error: {exc}")
            except Exception:  # a bug must not take the last line of safety down: log, go on
                self.counters.add("loop_errors")
                self.log.exception("driver loop failed; continuing")
                self.runtime.stop_event.wait(CHECK_PERIOD_S)
        self._shutdown()

    def _open(self, now: float) -> None:
        self._next_open_s = now + self.args.reopen_s
        try:
            port = serial.Serial(self.args.port, self.args.baud, bytesize=serial.EIGHTBITS,
                                 parity=serial.PARITY_NONE, stopbits=serial.STOPBITS_ONE, timeout=0,
                                 write_timeout=0.1, xonxoff=False, rtscts=False, dsrdtr=False,
                                 exclusive=True)  # two drivers on one MCU would fight
        except (serial.SerialException, OSError, ValueError) as exc:
            self.warn.warning("open", "cannot open %s: %s (retrying every %.1f s)",
                              self.args.port, exc, self.args.reopen_s)
            self.counters.add("port_open_failures")
            return
        self.port = port
        self.counters.add("port_opens")
        self.parser.reset()
        self.log.info("opened %s", self.args.port)
        self._write_all(self.session.begin(now))
        self._sync_counts()

    def _close_port(self, why: str) -> None:
        self.log.warning("closing %s: %s; reopening", self.args.port, why)
        self.counters.add("port_errors")
        if self.port is not None:
            with contextlib.suppress(Exception):  # closing a vanished device may fail too
                self.port.close()
        self.port = None
        self._next_open_s = time.monotonic() + min(0.2, self.args.reopen_s)
        self.session.end()  # forget the ids; they are rebuilt in the next session
        self.odometer.relatch()
        self._publish_status(force=True)

    def _serve_port(self) -> None:
        port = self.port
        assert port is not None
        while not self.runtime.stop_event.is_set() and self.port is port:
            now = time.monotonic()
            wait = CHECK_PERIOD_S
            if not self.sim_time:
                wait = min(wait, max(0.0, self._last_drive_wall_s + self.period_s - now))
            ready, _, _ = select.select([port.fileno(), self._wake_r], [], [], wait)
            now = time.monotonic()
            if self._wake_r in ready:
                with contextlib.suppress(OSError):
                    os.read(self._wake_r, 4096)
            if port.fileno() in ready:
                data = port.read(4096)
                if data:
                    self._on_bytes(data, now)
            self._write_all(self.session.poll(now, self.clock_s() if self.sim_time else now))
            self._drive_fresh_command(now)
            self._drive(now)
            self._housekeeping(now)

    def _tick_without_port(self, now: float) -> None:
        with self.gate_lock:
            self._tripped = self.gate.output(self.clock_s() if self.sim_time else now, now).tripped
        self._housekeeping(now)

    def _write_all(self, frames: list[bytes]) -> None:
        if self.port is None:
            return
        for frame in frames:
            try:
                self.port.write(frame)  # one write per frame (ros_lib's 20 ms window)
            except serial.SerialTimeoutException:
                self.counters.add("write_timeouts")
                self.warn.warning("write", "write to %s timed out", self.args.port)

    # ---------------------------------------------------------------- frames in
    def _on_bytes(self, data: bytes, now: float) -> None:
        clock = self.clock_s() if self.sim_time else now
        for frame in self.parser.feed(data):
            reaction = self.session.on_frame(frame, now, self.runtime.now_ns(), clock)
            if self.session.synced != self._latched:  # a session starts: odometry from zero, before its
                self._latched = self.session.synced  # first Feedback, wherever that falls in the bytes read
                if self._latched:
                    self.odometer.relatch()
            self._write_all(reaction.writes)
            if reaction.error:
                self.warn.warning("decode", "dropped a malformed payload: %s", reaction.error)
            for message in reaction.messages:
                if isinstance(message, jm.Feedback):
                    self._on_feedback(message)
                elif isinstance(message, jm.Status):
                    self._status, self._status_clock_s = message, clock
                elif isinstance(message, jm.Imu):
                    self._imu_clock_s = clock
                    self.odometer.add_gyro(message.header.stamp.to_ns() * 1e-9, message.angular_velocity[2])
                elif isinstance(message, jm.Log):
                    self.log.info("MCU %s: %s", jm.LOG_LEVELS[min(message.level, 4)], message.msg)
        if self.session.counts["unknown_topic_frames"] > self._reported["unknown_topic_frames"]:
            self.warn.warning("unknown", "frames on unknown topic ids (%d so far)",
                              self.session.counts["unknown_topic_frames"])
        if self.parser.counts["resyncs"] > self._reported["resyncs"]:
            self.warn.warning("resync", "serial resync (checksum errors %d, garbage bytes %d)",
                              self.parser.counts["length_checksum_errors"]
                              + self.parser.counts["body_checksum_errors"],
                              self.parser.counts["garbage_bytes"])

    def _on_feedback(self, feedback: jm.Feedback) -> None:
        stamp_ns = feedback.header.stamp.to_ns() if self.mcu_stamps else self.runtime.now_ns()
        self._feedback = feedback
        jumps = self.odometer.jumps
        rejected = self.odometer.rejected_samples
        est = self.odometer.update(feedback.left.measured_travel, feedback.right.measured_travel,
                                   feedback.left.measured_velocity, feedback.right.measured_velocity,
                                   feedback.header.stamp.to_ns() * 1e-9)
        if self.odometer.jumps > jumps:
            self.counters.add("encoder_jumps", self.odometer.jumps - jumps)
            self.warn.warning("jump", "encoder jump ≥ %.1f rad dropped (%d so far)",
                              self.odometer.jump_threshold_rad, self.odometer.jumps)
        if self.odometer.rejected_samples > rejected:
            self.counters.add("odometry_rejected_samples")
            self.warn.warning("nan", "non-finite encoder sample dropped")
            return
        try:
            self.odom_pub.put(messages.WheelOdometry(
                self.odom_pub.next_seq(), stamp_ns, "odom", est.x_m, est.y_m, est.yaw_rad, est.vx_mps,
                est.omega_radps, est.left_travel_m, est.right_travel_m, est.left_speed_mps,
                est.right_speed_mps))
        except messages.MessageError as exc:  # e.g. absurd float32 values: count, never crash
            self.warn.warning("odom", "odometry not published: %s", exc)

    # ---------------------------------------------------------------- frames out
    def _drive(self, now: float) -> None:
        clock = self.clock_s() if self.sim_time else now
        with self.gate_lock:
            out = self.gate.output(clock, now)
        estop = self._status is not None and self._status.driver_external_stop_stopped
        hold_zero = out.tripped or estop
        newly_tripped = out.tripped and not self._tripped
        if out.tripped != self._tripped:
            self._tripped = out.tripped
            if out.tripped:
                self.counters.add("watchdog_trips")
                self.log.info("watchdog: no fresh command for %.0f ms: zero wheels", out.age_s * 1e3)
            else:
                self.log.info("watchdog: commands from %r again", out.source)
        due = now - self._last_drive_wall_s >= self.period_s - 1e-4 or (
            self.sim_time and clock - self._last_drive_clock_s >= self.period_s - 1e-6)
        if not (due or newly_tripped):
            return
        dt = (clock - self._last_drive_clock_s) if self.sim_time else (now - self._last_drive_wall_s)
        if hold_zero:
            self.limiter.reset()
            vx = omega = 0.0
        elif self.sim_time:  # commands step the limiter as they come (_drive_fresh_command); repeat it
            vx, omega = self.limiter.vx_mps, self.limiter.omega_radps
        else:
            vx, omega = self.limiter.step(out.vx_mps, out.omega_radps, dt)
        self._write_wheels(vx, omega)
        # the wall schedule keeps its phase unless it fell behind by a whole period
        if now - self._last_drive_wall_s < 2 * self.period_s:
            self._last_drive_wall_s += self.period_s
        else:
            self._last_drive_wall_s = now
        self._last_drive_clock_s = clock

    def _write_wheels(self, vx_mps: float, omega_radps: float) -> None:
        """One drive frame to the MCU: the wheel speeds of (vx, ω), zero if either is not finite."""
        left, right = wheel_targets(vx_mps, omega_radps)
        if not (math.isfinite(left) and math.isfinite(right)):  # cannot happen; never let it through
            left = right = 0.0
        if self.port is not None:
            frame = self.session.drive_frame(left, right)
            if frame is not None:
                self._write_all([frame])
                self.counters.add("drive_frames")

    def _drive_fresh_command(self, now: float) -> None:
        """Sim time: write the newest accepted command at once, the limiter stepped by the time
        between command stamps (not by when it happened to be written), and report its stamp."""
        with self.gate_lock:
            command, self._fresh = self._fresh, None
            out = self.gate.output(self.clock_s(), now) if command is not None else None
        if command is None or out is None:
            return
        estop = self._status is not None and self._status.driver_external_stop_stopped
        previous = self._last_command_stamp_ns
        self._last_command_stamp_ns = command.stamp_ns
        if out.tripped or estop:
            self.limiter.reset()
            vx = omega = 0.0
        else:
            dt = self.period_s if previous is None else (command.stamp_ns - previous) * 1e-9
            vx, omega = self.limiter.step(command.vx_mps, command.omega_radps, dt if dt > 0 else self.period_s)
        self._write_wheels(vx, omega)
        self._last_drive_clock_s = self.clock_s()
        self.pace.update(handled_ns=command.stamp_ns)

    def _housekeeping(self, now: float) -> None:
        synced = self.session.synced
        if synced != self._was_synced:
            self._was_synced = synced
            if synced:
                self.log.info("session up: cmd_drive=%s feedback=%s status=%s",
                              self.session.subscribers["cmd_drive"].topic_id,
                              self.session.publishers["feedback"].topic_id,
                              getattr(self.session.publishers.get("status"), "topic_id", None))
                self.pace.announce()
            else:
                self.log.warning("session down (%s)", self.session.state)
                self._status_clock_s = self._imu_clock_s = None  # what the next session says counts
            self.runtime.info["session"] = self.session.state
        if synced and self.session.missing:
            self.warn.warning("missing", "the MCU has not announced %s: asking again",
                              ", ".join(self.session.missing))
        if self.session.state == REFUSED:
            self.warn.warning("md5", "refusing to drive: md5 mismatch on %s", ", ".join(self.session.mismatches))
            self.runtime.info["session"] = "refused: md5 mismatch on " + ",".join(self.session.mismatches)
        if now >= self._next_wifi_s and self.port is not None:
            self._next_wifi_s = now + 1.0
            frame = self.session.wifi_frame(True)
            if frame:
                self._write_all([frame])
        self._publish_status()
        self._sync_counts()

    # ---------------------------------------------------------------- status
    def robot_status(self, now: float) -> tuple[bool, str, float, tuple[str, ...], bool, bool]:
        """The base's state as the rest of the stack sees it: (estop, mode, battery_v, faults,
        mcu_connected, watchdog_tripped)."""
        faults: list[str] = []
        status, feedback = self._status, self._feedback
        connected = self.port is not None and self.session.synced and not self.session.feedback_stale(now)
        estop = bool(status and status.driver_external_stop_stopped)
        battery = status.measured_battery if status and math.isfinite(status.measured_battery) else 0.0
        if self.port is None:
            faults.append("port_closed")
        elif not self.session.synced:
            faults.append("no_session")
        elif self.session.feedback_stale(now):
            faults.append("feedback_stale")
        faults += [f"md5_mismatch:{name}" for name in self.session.mismatches]
        if self.session.synced:
            clock = self.clock_s() if self.sim_time else now
            if self._status_clock_s is None or clock - self._status_clock_s > STATUS_TIMEOUT_S:
                faults.append("no_status")  # e-stop, drivers and battery unknown
            if self.odometer.heading_from_gyro and (
                    self._imu_clock_s is None or clock - self._imu_clock_s > IMU_TIMEOUT_S):
                faults.append("no_imu")  # the heading falls back to the wheels
        if estop:
            faults.append("estop")
        if status is not None and not status.drivers_active:
            faults.append("drivers_inactive")
        if feedback is not None and self.session.synced:
            if feedback.left.driver_fault:
                faults.append("driver_fault_left")
            if feedback.right.driver_fault:
                faults.append("driver_fault_right")
            if feedback.actual_mode != feedback.commanded_mode:
                faults.append("mode_mismatch")
        if status is not None and 1.0 < battery < BATTERY_WARN_V:
            faults.append("battery_low")
        mode = (jm.MODE_NAMES.get(feedback.actual_mode, str(feedback.actual_mode))
                if feedback is not None and connected else "disconnected")
        return estop, mode, round(float(battery), 1), tuple(faults), connected, self._tripped

    def _publish_status(self, force: bool = False) -> None:
        """RobotStatus at 1 Hz and at once on any change."""
        now = time.monotonic()
        fields = self.robot_status(now)
        if not force and fields == self._last_robot_status and now < self._next_status_s:
            return
        self._last_robot_status = fields
        self._next_status_s = now + STATUS_PERIOD_S
        estop, mode, battery_v, faults, connected, tripped = fields
        self.status_pub.put(messages.RobotStatus(
            self.status_pub.next_seq(), self.runtime.now_ns(), "base_link", estop, mode, battery_v,
            faults, connected, tripped))

    def _sync_counts(self) -> None:
        """Mirror the codec's and the session's counters into the process counters."""
        current = collections.Counter(self.session.counts)
        current.update(self.parser.counts)
        current["checksum_errors"] = (self.parser.counts["length_checksum_errors"]
                                      + self.parser.counts["body_checksum_errors"])
        if self.odometer.heading_from_gyro:
            current["gyro_fallbacks"] = self.odometer.gyro_fallbacks
            current["gyro_gaps"] = self.odometer.gyro_gaps
        for name, value in current.items():
            delta = value - self._reported[name]
            if delta:
                self.counters.add(name, delta)
                self._reported[name] = value

    def _shutdown(self) -> None:
        """Leave the wheels at zero: a few zero Drives, then close the port."""
        for fd in (self._wake_r, self._wake_w):
            with contextlib.suppress(OSError):
                os.close(fd)
        if self.port is not None:
            frame = self.session.drive_frame(0.0, 0.0)
            for _ in range(3):
                if frame is not None:
                    try:
                        self._write_all([frame])
                    except (serial.SerialException, OSError):
                        break
            with contextlib.suppress(Exception):
                self.port.close()
            self.port = None


def main(argv: list[str] | None = None) -> int:
    """Run the driver until SIGINT/SIGTERM."""
    args = build_parser().parse_args(argv)
    runtime = Node(SPEC, args)
    try:
        JackalDriver(runtime, args).run()
    finally:
        runtime.close()
    return 0
