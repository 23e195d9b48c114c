"""An emulated Jackal motor-control MCU: a rosserial client (ros_lib semantics) on a real pty.

It answers the topic request with TopicInfo for its publishers and subscribers, requests time
every 2.5 s and unconfigures after 11 s without a reply, applies ``cmd_drive`` to a
:class:`~retrace.jackal.wheel_model.WheelModel` and publishes ``Feedback`` (50 Hz) and
``Status`` (1 Hz and on change) built from what the wheel model reports (docs/jackal-rosserial.md
§10). Every protocol timer runs on the ``now_s`` given to :meth:`McuEmulator.tick`, so a
simulator can drive it on sim time; :meth:`McuEmulator.run_in_thread` runs it standalone.

Faults are injected through :attr:`McuEmulator.faults` (an :class:`EmulatorFaults`).
"""

from __future__ import annotations

import collections
import contextlib
import dataclasses
import logging
import math
import os
import pty
import random
import select
import struct
import threading
import time
import tty
from collections.abc import Callable

from retrace.jackal import jackal_messages as jm
from retrace.jackal import rosserial
from retrace.jackal.kinematics import twist_from_wheel_speeds
from retrace.jackal.wheel_model import WheelModel

log = logging.getLogger("retrace.jackal.emulator")

UNKNOWN_TOPIC_ID = 250
FLOAT32_MAX = 3.4e38


@dataclasses.dataclass(frozen=True)
class EmulatorConfig:
    """Topic ids (configurable: the driver must learn them), rates and timeouts of the emulator."""

    feedback_id: int = 125
    status_id: int = 126
    imu_id: int = 127
    nmea_id: int = 128
    cmd_drive_id: int = 100
    wifi_id: int = 101
    announce_imu_nmea: bool = True  # announced like the real MCU (NMEA is never published)
    imu_rate_hz: float = 0.0  # > 0: publish imu/data_raw (the real MCU: 50 Hz); needs announce_imu_nmea
    feedback_rate_hz: float = 50.0
    status_rate_hz: float = 1.0
    time_request_period_s: float = 2.5  # ros_lib SYNC_SECONDS·500 ms
    unconfigure_after_s: float = 11.0  # ros_lib SYNC_SECONDS·2200 ms
    command_timeout_s: float = 0.5  # the emulator's own (the real MCU's is unknown)
    frame_timeout_s: float = 0.02  # ros_lib SERIAL_MSG_TIMEOUT for incoming frames
    pwm_scale_radps: float = 20.0  # MODE_PWM duty 1.0 ≈ this wheel speed (assumed)
    buffer_size: int = 512
    hardware_id: str = "retrace-mcu-emulator"
    battery_v: float = 26.0
    max_tx_backlog_bytes: int = 64 * 1024
    #: The host runs on the emulator's own clock (a simulator drives both on sim time): stamps are
    #: the tick's time with no sync offset, and Feedback falls on whole multiples of its period,
    #: so a run's odometry stamps do not depend on when the host happened to connect.
    clock_is_host_time: bool = False


@dataclasses.dataclass
class EmulatorFaults:
    """Injection hooks; counters are consumed one per outgoing frame (or per request)."""

    corrupt_length_checksum: int = 0  # next N outgoing frames get a bad length checksum
    corrupt_body_checksum: int = 0  # next N outgoing frames get a bad body checksum
    garbage_before_frames: int = 0  # next N outgoing frames are preceded by random garbage
    split_frames: int = 0  # next N outgoing frames are written in 3 pieces, one per tick
    unknown_topic_frames: int = 0  # send N frames on an id nobody announced
    md5_mismatch: set[str] = dataclasses.field(default_factory=set)  # topic names given a wrong md5
    corrupt_topic_info: set[str] = dataclasses.field(default_factory=set)  # their next TopicInfo is corrupted
    corrupt_fraction: float = 0.0  # each outgoing frame gets a bad body checksum with this probability
    ignore_topic_requests: int = 0  # ignore the next N topic requests
    estop: bool = False  # external stop asserting: drivers off, actual_mode −1
    drivers_active: bool = True
    driver_fault_left: bool = False
    driver_fault_right: bool = False
    overcurrent: bool = False  # motors off although commanded: actual_mode ≠ commanded_mode
    silent: bool = False  # answer nothing and publish nothing (hung firmware)
    stop_time_requests: bool = False
    ignore_time_replies: bool = False
    encoder_offset_left_rad: float = 0.0  # added to the reported measured_travel
    encoder_offset_right_rad: float = 0.0
    gyro_bias_radps: float = 0.0  # added to the IMU's yaw rate
    imu_silent: bool = False  # stop publishing imu/data_raw (a failed IMU)

    def jump_encoders(self, left_rad: float, right_rad: float) -> None:
        """Make the reported travel jump (an MCU reset or a float32 rollover)."""
        self.encoder_offset_left_rad += left_rad
        self.encoder_offset_right_rad += right_rad


@dataclasses.dataclass(frozen=True)
class AppliedTarget:
    """Wheel targets the emulator handed to its wheel model, when and why."""

    time_s: float
    left_radps: float
    right_radps: float
    reason: str  # "drive", "timeout", "estop", "fault", "mode"


class McuEmulator:
    """The MCU side of the rosserial link on the master end of a pty."""

    def __init__(self, wheels: WheelModel, config: EmulatorConfig | None = None, seed: int = 0,
                 on_drive: Callable[[float, float, float], None] | None = None) -> None:
        self.wheels = wheels
        self.config = config or EmulatorConfig()
        self.faults = EmulatorFaults()
        self.on_drive = on_drive
        self.counts: collections.Counter[str] = collections.Counter()
        self.configured = False
        self.slave_path: str | None = None
        self._rng = random.Random(seed)
        self._lock = threading.RLock()
        self._parser = rosserial.FrameParser()
        self._partial_since_s: float | None = None
        self._master: int | None = None
        self._slave: int | None = None
        self._link: str | None = None
        self._tx: collections.deque[tuple[bytes, bool]] = collections.deque()  # (chunk, end-of-tick)
        self._applied: collections.deque[AppliedTarget] = collections.deque(maxlen=50_000)
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()
        # protocol state, all on the tick clock
        self._started_s: float | None = None
        self._configured_s = 0.0
        self._last_time_request_s = -1e18
        self._last_time_reply_s = 0.0
        self._time_offset_s = 0.0
        self._next_feedback_s: float | None = None
        self._feedback_tick = 0  # clock_is_host_time: index of the next Feedback on its grid
        self.last_feedback_s: float | None = None  # tick time of the newest Feedback sent
        self._next_imu_s: float | None = None
        self._next_status_s: float | None = None
        self._last_status_key: tuple[bool, bool] | None = None
        self._feedback_seq = self._status_seq = self._imu_seq = 0
        self.mode = jm.MODE_NONE
        self.targets_radps = (0.0, 0.0)  # as commanded
        self._last_command_s: float | None = None
        self._applied_now: tuple[float, float] | None = None

    # ---------------------------------------------------------------- pty
    def open(self, link: str | None = None) -> str:
        """Create the pty (raw mode on both ends); return the slave path, symlinked at ``link``."""
        master, slave = pty.openpty()
        tty.setraw(master)
        tty.setraw(slave)
        os.set_blocking(master, False)
        self._master, self._slave = master, slave
        self.slave_path = os.ttyname(slave)
        if link is not None:
            tmp = f"{link}.{os.getpid()}.tmp"
            if os.path.lexists(tmp):
                os.unlink(tmp)
            os.symlink(self.slave_path, tmp)
            os.replace(tmp, link)  # atomic: the driver never sees a half-made link
            self._link = link
        return self.slave_path

    def run_in_thread(self, now_s: Callable[[], float] = time.monotonic, period_s: float = 0.002) -> None:
        """Tick from a background thread every ``period_s`` (sooner when the host writes)."""
        if self._master is None:
            raise RuntimeError("open() the emulator before running it")
        self._stop.clear()

        def loop() -> None:
            while not self._stop.is_set():
                master = self._master
                if master is None:
                    return
                try:
                    select.select([master], [], [], period_s)
                except (OSError, ValueError):
                    return
                try:
                    self.tick(now_s())
                except Exception:
                    log.exception("emulator tick failed")
                    self.counts["tick_errors"] += 1

        self._thread = threading.Thread(target=loop, name="mcu-emulator", daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop the thread, close both ends of the pty and remove the link (the port vanishes)."""
        self._stop.set()
        if self._thread is not None and self._thread is not threading.current_thread():
            self._thread.join(2.0)
        self._thread = None
        with self._lock:
            for fd in (self._master, self._slave):
                if fd is not None:
                    with contextlib.suppress(OSError):
                        os.close(fd)
            self._master = self._slave = None
            if self._link is not None:
                try:
                    if os.path.islink(self._link) and os.readlink(self._link) == self.slave_path:
                        os.unlink(self._link)
                except OSError:
                    pass
                self._link = None
            self.configured = False

    close = stop

    @property
    def master_fd(self) -> int | None:
        """The pty's master end (readable when the host wrote), None once stopped."""
        return self._master

    # ---------------------------------------------------------------- records for tests
    def applied_targets(self) -> list[AppliedTarget]:
        """Every target handed to the wheel model so far (thread-safe copy)."""
        with self._lock:
            return list(self._applied)

    def counts_snapshot(self) -> dict[str, int]:
        """A consistent copy of :attr:`counts` (the tick thread updates them)."""
        with self._lock:
            return dict(self.counts)

    def inject_raw(self, data: bytes) -> None:
        """Write arbitrary bytes to the host at the next tick (fuzzing)."""
        with self._lock:
            self._tx.append((bytes(data), False))

    def inject_frame(self, topic_id: int, payload: bytes) -> None:
        """Send a valid frame with any topic id and payload (fuzzing)."""
        with self._lock:
            self._send(topic_id, payload)

    # ---------------------------------------------------------------- the work of one tick
    def tick(self, now_s: float) -> None:
        """Do everything due at ``now_s``: read and handle host bytes, timers, publish, write.
        Never blocks."""
        with self._lock:
            if self._master is None:
                return
            if self._started_s is None:
                self._started_s = now_s
                self._last_time_reply_s = now_s
            self._read(now_s)
            self._check_command_timeout(now_s)
            if not self.faults.silent:
                self._periodic(now_s)
            self._flush()

    def _read(self, now_s: float) -> None:
        assert self._master is not None
        data = bytearray()
        while True:
            try:
                chunk = os.read(self._master, 4096)
            except (BlockingIOError, InterruptedError):
                break
            except OSError:  # EIO: no process has the slave open (we keep ours, so rare)
                break
            if not chunk:
                break
            data += chunk
        parser = self._parser
        if (self._partial_since_s is not None and parser.pending_bytes
                and now_s - self._partial_since_s > self.config.frame_timeout_s):
            parser.reset()  # ros_lib drops a frame not complete within 20 ms of its start
            self.counts["frame_timeouts"] += 1
            self._partial_since_s = None
        if not data:
            return
        self.counts["bytes_in"] += len(data)
        was_pending = parser.pending_bytes > 0
        before = parser.counts["body_checksum_errors"] + parser.counts["length_checksum_errors"]
        frames = parser.feed(data)
        for frame in frames:
            self._handle(frame, now_s)
        self.counts["checksum_errors_in"] += (parser.counts["body_checksum_errors"]
                                              + parser.counts["length_checksum_errors"] - before)
        if not parser.pending_bytes:
            self._partial_since_s = None
        elif frames or not was_pending or self._partial_since_s is None:
            self._partial_since_s = now_s  # a new partial frame starts now

    def _handle(self, frame: rosserial.Frame, now_s: float) -> None:
        self.counts["frames_in"] += 1
        if self.faults.silent:
            return
        cfg = self.config
        if frame.topic_id == rosserial.ID_PUBLISHER:
            if self.faults.ignore_topic_requests > 0:
                self.faults.ignore_topic_requests -= 1
                self.counts["topic_requests_ignored"] += 1
                return
            self._negotiate(now_s)
        elif frame.topic_id == rosserial.ID_TIME:
            try:
                host_time = jm.Time.decode(frame.payload)
            except jm.RosDecodeError:
                self.counts["decode_errors"] += 1
                return
            if not self.faults.ignore_time_replies:
                self._time_offset_s = host_time.to_ns() / 1e9 - now_s
                self._last_time_reply_s = now_s
                self.counts["time_replies"] += 1
        elif frame.topic_id == rosserial.ID_TX_STOP:
            self.configured = False
        elif frame.topic_id == cfg.cmd_drive_id:
            try:
                drive = jm.Drive.decode(frame.payload)
            except jm.RosDecodeError:
                self.counts["decode_errors"] += 1
                return
            self._on_drive(drive, now_s)
        elif frame.topic_id == cfg.wifi_id:
            self.counts["wifi_frames"] += 1
        else:
            self.counts["unknown_topic_frames_in"] += 1

    def _negotiate(self, now_s: float) -> None:
        """ros_lib's answer to a topic request: time request, publishers, subscribers."""
        cfg = self.config
        self.counts["handshakes"] += 1
        self._send(rosserial.ID_TIME, jm.Time().encode())
        self._last_time_request_s = now_s
        publishers = [(cfg.feedback_id, jm.FEEDBACK), (cfg.status_id, jm.STATUS)]
        if cfg.announce_imu_nmea:
            publishers += [(cfg.imu_id, jm.IMU), (cfg.nmea_id, jm.NMEA)]
        subscribers = [(cfg.cmd_drive_id, jm.CMD_DRIVE), (cfg.wifi_id, jm.WIFI_CONNECTED)]
        for kind, topics in ((rosserial.ID_PUBLISHER, publishers), (rosserial.ID_SUBSCRIBER, subscribers)):
            for topic_id, spec in topics:
                md5 = "0" * 32 if spec.name in self.faults.md5_mismatch else spec.md5sum
                info = jm.TopicInfo(topic_id, spec.name, spec.message_type, md5, cfg.buffer_size)
                if spec.name in self.faults.corrupt_topic_info:  # this one frame is lost on the way
                    self.faults.corrupt_topic_info.discard(spec.name)
                    self.faults.corrupt_body_checksum += 1
                self._send(kind, info.encode())
        self.configured = True
        self._configured_s = now_s
        self._last_time_reply_s = now_s
        self._next_feedback_s = now_s
        if cfg.clock_is_host_time:
            self._feedback_tick = math.ceil(round(now_s * cfg.feedback_rate_hz, 6))
            self._next_feedback_s = self._feedback_tick / cfg.feedback_rate_hz
        self._next_imu_s = now_s if cfg.announce_imu_nmea and cfg.imu_rate_hz > 0 else None
        self._next_status_s = now_s

    def _on_drive(self, drive: jm.Drive, now_s: float) -> None:
        self.counts["drive_frames"] += 1
        left, right = drive.left, drive.right
        if not (math.isfinite(left) and math.isfinite(right)):
            self.counts["non_finite_drives"] += 1
            left = right = 0.0
        if drive.mode == jm.MODE_VELOCITY:
            targets = (left, right)
        elif drive.mode == jm.MODE_PWM:
            scale = self.config.pwm_scale_radps
            targets = (max(-1.0, min(1.0, left)) * scale, max(-1.0, min(1.0, right)) * scale)
        else:  # MODE_NONE releases the motors; MODE_EFFORT is not emulated
            targets = (0.0, 0.0)
        self.mode = drive.mode
        self.targets_radps = targets
        self._last_command_s = now_s
        self._apply(now_s, "drive", force=True)

    def _motors_enabled(self, now_s: float) -> bool:
        f = self.faults
        return not (f.estop or not f.drivers_active or f.overcurrent or self._timed_out(now_s))

    def _timed_out(self, now_s: float) -> bool:
        return self._last_command_s is None or now_s - self._last_command_s > self.config.command_timeout_s

    def _check_command_timeout(self, now_s: float) -> None:
        if self._applied_now is not None and self._applied_now != (0.0, 0.0):
            reason = ("estop" if self.faults.estop else "timeout" if self._timed_out(now_s) else "fault")
            self._apply(now_s, reason)

    def _apply(self, now_s: float, reason: str, force: bool = False) -> None:
        """Hand the effective targets to the wheel model (zeros when the motors are off)."""
        if self._motors_enabled(now_s) and self.mode in (jm.MODE_VELOCITY, jm.MODE_PWM):
            targets = self.targets_radps
        else:
            targets = (0.0, 0.0)
            if reason == "drive":
                reason = "estop" if self.faults.estop else "fault" if self.mode != jm.MODE_NONE else "mode"
        if not force and targets == self._applied_now:
            return
        self.wheels.read(now_s)  # bring the model to now before the targets change
        self.wheels.set_targets(*targets)
        self._applied_now = targets
        self._applied.append(AppliedTarget(now_s, targets[0], targets[1], reason))
        if self.on_drive is not None:
            self.on_drive(now_s, targets[0], targets[1])

    def _periodic(self, now_s: float) -> None:
        cfg, f = self.config, self.faults
        if not self.configured:
            return
        if not f.stop_time_requests and now_s - self._last_time_request_s >= cfg.time_request_period_s:
            self._send(rosserial.ID_TIME, jm.Time().encode())
            self._last_time_request_s = now_s
            self.counts["time_requests"] += 1
        if now_s - self._last_time_reply_s > cfg.unconfigure_after_s:
            self.configured = False  # ros_lib: lost sync, stop publishing until asked again
            self.counts["unconfigured"] += 1
            return
        while f.unknown_topic_frames > 0:
            f.unknown_topic_frames -= 1
            self._send(UNKNOWN_TOPIC_ID, bytes(self._rng.randrange(256) for _ in range(12)))
        if self._next_feedback_s is not None and now_s >= self._next_feedback_s:
            self._send(cfg.feedback_id, self._feedback(now_s).encode())
            self.counts["feedback_sent"] += 1
            self.last_feedback_s = now_s
            period = 1.0 / cfg.feedback_rate_hz
            if cfg.clock_is_host_time:  # on the grid, by index (no float drift); never a burst
                self._feedback_tick = max(self._feedback_tick + 1,
                                          math.floor(round(now_s * cfg.feedback_rate_hz, 6)) + 1)
                self._next_feedback_s = self._feedback_tick / cfg.feedback_rate_hz
            else:
                self._next_feedback_s += period
                if self._next_feedback_s < now_s:  # fell behind: do not burst
                    self._next_feedback_s = now_s + period
        if self._next_imu_s is not None and now_s >= self._next_imu_s and not f.imu_silent:
            self._send(cfg.imu_id, self._imu(now_s).encode())
            self.counts["imu_sent"] += 1
            self._next_imu_s = max(self._next_imu_s + 1.0 / cfg.imu_rate_hz, now_s)  # no bursts
        status_key = (f.estop, f.drivers_active)
        due = self._next_status_s is not None and now_s >= self._next_status_s
        changed = self._last_status_key is not None and status_key != self._last_status_key
        if due or changed:
            self._send(cfg.status_id, self._status(now_s).encode())
            self._last_status_key = status_key
            self.counts["status_sent"] += 1
        if due and self._next_status_s is not None:
            self._next_status_s += 1.0 / cfg.status_rate_hz
            if self._next_status_s < now_s:
                self._next_status_s = now_s + 1.0 / cfg.status_rate_hz

    def _stamp(self, now_s: float) -> jm.Time:
        if self.config.clock_is_host_time:
            return jm.Time.from_ns(max(0, round(now_s * 1e9)))
        t_ns = max(0, int((now_s + self._time_offset_s) * 1e9))
        return jm.Time.from_ns(t_ns)

    def _feedback(self, now_s: float) -> jm.Feedback:
        reading = self.wheels.read(now_s)
        f = self.faults
        actual = self.mode if self._motors_enabled(now_s) else jm.MODE_NONE
        self._feedback_seq += 1

        def side(travel: float, velocity: float, offset: float, fault: bool) -> jm.DriveFeedback:
            reported = max(-FLOAT32_MAX, min(FLOAT32_MAX, travel + offset))
            current = min(30.0, abs(velocity) * 0.2)
            return jm.DriveFeedback(current, max(-1.0, min(1.0, velocity / 30.0)), 35.0, 30.0,
                                    velocity, reported, fault)

        return jm.Feedback(
            jm.Header(self._feedback_seq, self._stamp(now_s), ""),
            side(reading.left_travel_rad, reading.left_velocity_radps, f.encoder_offset_left_rad,
                 f.driver_fault_left),
            side(reading.right_travel_rad, reading.right_velocity_radps, f.encoder_offset_right_rad,
                 f.driver_fault_right),
            40.0, 45.0, self.mode, actual,
        )

    def _imu(self, now_s: float) -> jm.Imu:
        """The gyro's yaw rate: the wheel model's true one if it has it (simulation), else what
        the wheels turn the body at; plus the injected bias."""
        true_rate = getattr(self.wheels, "yaw_rate_radps", None)
        if true_rate is not None:
            yaw_rate = true_rate(now_s)
        else:
            reading = self.wheels.read(now_s)
            yaw_rate = twist_from_wheel_speeds(reading.left_velocity_radps, reading.right_velocity_radps)[1]
        self._imu_seq += 1
        return jm.Imu(jm.Header(self._imu_seq, self._stamp(now_s), "imu_link"),
                      angular_velocity=(0.0, 0.0, yaw_rate + self.faults.gyro_bias_radps),
                      linear_acceleration=(0.0, 0.0, 9.81))

    def _status(self, now_s: float) -> jm.Status:
        f = self.faults
        self._status_seq += 1
        started = self._started_s if self._started_s is not None else now_s

        def duration(seconds: float) -> tuple[int, int]:
            seconds = max(0.0, seconds)
            return int(seconds), int((seconds % 1.0) * 1e9)

        return jm.Status(
            jm.Header(self._status_seq, self._stamp(now_s), ""), self.config.hardware_id,
            duration(now_s - started), duration(now_s - self._configured_s),
            f.drivers_active and not f.estop, True, f.estop,
            self.config.battery_v, 12.0, 5.0, 0.5, 0.2, 1.5, 2.2, 3.0, 0.0,
        )

    # ---------------------------------------------------------------- frames out
    def _send(self, topic_id: int, payload: bytes) -> None:
        """Frame and queue one message, applying the armed output faults."""
        f = self.faults
        frame = bytearray(rosserial.encode_frame(topic_id, payload))
        if f.corrupt_length_checksum > 0:
            f.corrupt_length_checksum -= 1
            frame[4] ^= 0x5A
            self.counts["corrupted_length"] += 1
        elif f.corrupt_body_checksum > 0 or (f.corrupt_fraction > 0 and self._rng.random() < f.corrupt_fraction):
            f.corrupt_body_checksum = max(0, f.corrupt_body_checksum - 1)
            frame[-1] ^= 0xA5
            self.counts["corrupted_body"] += 1
        if f.garbage_before_frames > 0:
            f.garbage_before_frames -= 1
            self._tx.append((self._garbage(), False))
        if f.split_frames > 0 and len(frame) >= 3:
            f.split_frames -= 1
            a, b = len(frame) // 3, 2 * len(frame) // 3
            for piece in (frame[:a], frame[a:b], frame[b:]):
                self._tx.append((bytes(piece), True))
            self.counts["split_frames"] += 1
            return
        self._tx.append((bytes(frame), False))

    def _garbage(self) -> bytes:
        """Random bytes salted with sync bytes and a fake header that claims a long payload."""
        rng = self._rng
        junk = bytearray(rng.randrange(256) for _ in range(rng.randrange(4, 40)))
        fake_len = 300
        fake = bytes((0xFF, 0xFE)) + struct.pack("<H", fake_len) + bytes((rosserial.length_checksum(fake_len),))
        junk[rng.randrange(len(junk)):0] = fake
        junk += b"\xff"
        return bytes(junk)

    def _flush(self) -> None:
        master = self._master
        if master is None:
            return
        while self._tx:
            chunk, end_of_tick = self._tx[0]
            try:
                written = os.write(master, chunk)
            except BlockingIOError:
                written = 0
            except OSError:
                self._tx.clear()
                return
            if written < len(chunk):
                self._tx[0] = (chunk[written:], end_of_tick)
                backlog = sum(len(c) for c, _ in self._tx)
                if backlog > self.config.max_tx_backlog_bytes:  # nobody reads: drop, like a UART
                    self.counts["tx_dropped_bytes"] += backlog
                    self._tx.clear()
                return
            self._tx.popleft()
            self.counts["bytes_out"] += written
            if end_of_tick:
                return
