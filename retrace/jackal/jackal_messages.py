"""The ROS1-serialised messages on the Jackal's rosserial link, byte for byte (docs/jackal-rosserial.md §5).

ROS1 serialisation: little-endian, no padding, fields in order; ``string`` = uint32 length +
bytes; ``time``/``duration`` = two 32-bit words; fixed arrays have no length prefix. Decoders
are strict: a payload that is short, long or otherwise malformed raises :class:`RosDecodeError`.
"""

from __future__ import annotations

import dataclasses
import hashlib
import struct

# MD5 sums of the message definitions (§5.2: computed with the genmsg rule from the public
# jackal_msgs / std_msgs / rosserial_msgs .msg files).
MD5_DRIVE = "601cf097cd47c174590c366c6ddd5fb3"
MD5_DRIVE_FEEDBACK = "8dd0b7a3cfa20cfc5c054ddd9763609b"
MD5_FEEDBACK = "3bdabb0ef46338ee5672d1b82220ab49"
MD5_STATUS = "c851ebcf9a6e20b196bc7894e285b4f6"
MD5_TIME = "cd7166c74c552c311fbcc2fe5a7bc289"
MD5_BOOL = "8b94c1b53db61fb6aed406028ad6332a"
MD5_HEADER = "2176decaecbce78abc3b96ef049fabed"
MD5_TOPIC_INFO = "0ad51f88fc44892f8c10684077646005"
MD5_LOG = "11abd731c25933261cd6183bd12d6295"
MD5_IMU = "6a62c6daae103f4ff57a132d6f95cec2"
MD5_NMEA_SENTENCE = "9f221efc5f4b3bac7ce4af102b32308b"

# Drive modes (jackal_msgs/Drive.msg, §6).
MODE_NONE = -1
MODE_VELOCITY = 0
MODE_PWM = 1
MODE_EFFORT = 2
MODE_NAMES = {MODE_NONE: "none", MODE_VELOCITY: "velocity", MODE_PWM: "pwm", MODE_EFFORT: "effort"}

LOG_LEVELS = ("debug", "info", "warn", "error", "fatal")


class RosDecodeError(ValueError):
    """A payload that does not have the layout of the message it claims to be."""


def genmsg_md5(definition_lines: list[str]) -> str:
    """MD5 of a message definition by the genmsg rule: constants, then ``type name`` fields."""
    return hashlib.md5("\n".join(definition_lines).encode()).hexdigest()


class _Reader:
    """Sequential reader over a payload that raises RosDecodeError instead of struct.error."""

    def __init__(self, payload: bytes, what: str) -> None:
        self.data, self.pos, self.what = payload, 0, what

    def take(self, fmt: str) -> tuple:
        size = struct.calcsize(fmt)
        if self.pos + size > len(self.data):
            raise RosDecodeError(f"{self.what}: payload ends at byte {len(self.data)}, "
                                 f"needs {self.pos + size}")
        values = struct.unpack_from(fmt, self.data, self.pos)
        self.pos += size
        return values

    def string(self) -> str:
        (n,) = self.take("<I")
        if self.pos + n > len(self.data):
            raise RosDecodeError(f"{self.what}: string of {n} B runs past the payload")
        text = self.data[self.pos:self.pos + n].decode("utf-8", errors="replace")
        self.pos += n
        return text

    def done(self) -> None:
        if self.pos != len(self.data):
            raise RosDecodeError(f"{self.what}: {len(self.data) - self.pos} B left over "
                                 f"after {self.pos} B")


def _string(text: str) -> bytes:
    raw = text.encode()
    return struct.pack("<I", len(raw)) + raw


# ------------------------------------------------------------------------------------------
# std_msgs / rosserial_msgs
# ------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Time:
    """std_msgs/Time: the rosserial time request (MCU→PC, zeros) and reply (PC→MCU, now)."""

    sec: int = 0
    nsec: int = 0

    def encode(self) -> bytes:
        return struct.pack("<II", self.sec & 0xFFFFFFFF, self.nsec & 0xFFFFFFFF)

    @classmethod
    def decode(cls, payload: bytes) -> Time:
        r = _Reader(payload, "std_msgs/Time")
        sec, nsec = r.take("<II")
        r.done()
        return cls(sec, nsec)

    @classmethod
    def from_ns(cls, stamp_ns: int) -> Time:
        return cls(stamp_ns // 1_000_000_000, stamp_ns % 1_000_000_000)

    def to_ns(self) -> int:
        return self.sec * 1_000_000_000 + self.nsec


@dataclasses.dataclass(frozen=True)
class Bool:
    """std_msgs/Bool (``wifi_connected``)."""

    data: bool

    def encode(self) -> bytes:
        return b"\x01" if self.data else b"\x00"

    @classmethod
    def decode(cls, payload: bytes) -> Bool:
        r = _Reader(payload, "std_msgs/Bool")
        (value,) = r.take("<B")
        r.done()
        return cls(value != 0)


@dataclasses.dataclass(frozen=True)
class TopicInfo:
    """rosserial_msgs/TopicInfo: how the MCU announces one of its publishers or subscribers."""

    topic_id: int
    topic_name: str
    message_type: str
    md5sum: str
    buffer_size: int = 512

    @property
    def name(self) -> str:
        """Topic name without a leading slash (firmware strings are unverified, §2)."""
        return self.topic_name.lstrip("/")

    def encode(self) -> bytes:
        return (struct.pack("<H", self.topic_id) + _string(self.topic_name) + _string(self.message_type)
                + _string(self.md5sum) + struct.pack("<i", self.buffer_size))

    @classmethod
    def decode(cls, payload: bytes) -> TopicInfo:
        r = _Reader(payload, "rosserial_msgs/TopicInfo")
        (topic_id,) = r.take("<H")
        name, kind, md5 = r.string(), r.string(), r.string()
        (buffer_size,) = r.take("<i")
        r.done()
        return cls(topic_id, name, kind, md5, buffer_size)


@dataclasses.dataclass(frozen=True)
class Log:
    """rosserial_msgs/Log: a log line from the MCU (topic 7)."""

    level: int
    msg: str

    def encode(self) -> bytes:
        return struct.pack("<B", self.level) + _string(self.msg)

    @classmethod
    def decode(cls, payload: bytes) -> Log:
        r = _Reader(payload, "rosserial_msgs/Log")
        (level,) = r.take("<B")
        msg = r.string()
        r.done()
        return cls(level, msg)


@dataclasses.dataclass(frozen=True)
class Header:
    """std_msgs/Header: 16 + len(frame_id) bytes."""

    seq: int = 0
    stamp: Time = Time()
    frame_id: str = ""

    def encode(self) -> bytes:
        return struct.pack("<I", self.seq & 0xFFFFFFFF) + self.stamp.encode() + _string(self.frame_id)

    @classmethod
    def read(cls, r: _Reader) -> Header:
        seq, sec, nsec = r.take("<III")
        return cls(seq, Time(sec, nsec), r.string())


_IMU_BODY = "<4d9d3d9d3d9d"


@dataclasses.dataclass(frozen=True)
class Imu:
    """sensor_msgs/Imu (MCU→PC on ``imu/data_raw``, 312 + n bytes, §5.7): the raw IMU; retrace
    uses ``angular_velocity`` z (rad/s, body frame) for a gyro heading."""

    header: Header = Header()
    orientation: tuple[float, float, float, float] = (0.0, 0.0, 0.0, 1.0)
    orientation_covariance: tuple[float, ...] = (-1.0,) + (0.0,) * 8  # −1: no orientation estimate
    angular_velocity: tuple[float, float, float] = (0.0, 0.0, 0.0)
    angular_velocity_covariance: tuple[float, ...] = (0.0,) * 9
    linear_acceleration: tuple[float, float, float] = (0.0, 0.0, 0.0)
    linear_acceleration_covariance: tuple[float, ...] = (0.0,) * 9

    def encode(self) -> bytes:
        return self.header.encode() + struct.pack(
            _IMU_BODY, *self.orientation, *self.orientation_covariance, *self.angular_velocity,
            *self.angular_velocity_covariance, *self.linear_acceleration, *self.linear_acceleration_covariance)

    @classmethod
    def decode(cls, payload: bytes) -> Imu:
        r = _Reader(payload, "sensor_msgs/Imu")
        header = Header.read(r)
        v = r.take(_IMU_BODY)
        r.done()
        return cls(header, v[0:4], v[4:13], v[13:16], v[16:25], v[25:28], v[28:37])


# ------------------------------------------------------------------------------------------
# jackal_msgs
# ------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Drive:
    """jackal_msgs/Drive (PC→MCU, 9 bytes ``<b2f``): mode and the two sides' set-points."""

    mode: int
    left: float
    right: float

    def encode(self) -> bytes:
        return struct.pack("<b2f", self.mode, self.left, self.right)

    @classmethod
    def decode(cls, payload: bytes) -> Drive:
        r = _Reader(payload, "jackal_msgs/Drive")
        mode, left, right = r.take("<b2f")
        r.done()
        return cls(mode, left, right)


_DRIVE_FEEDBACK = "<6f?"


@dataclasses.dataclass(frozen=True)
class DriveFeedback:
    """jackal_msgs/DriveFeedback (25 bytes): one motor driver's current, temperatures, encoder."""

    current: float = 0.0
    duty_cycle: float = 0.0
    bridge_temperature: float = 0.0
    motor_temperature: float = 0.0
    measured_velocity: float = 0.0  # rad/s of the wheel
    measured_travel: float = 0.0  # rad, cumulative wheel angle
    driver_fault: bool = False

    def encode(self) -> bytes:
        return struct.pack(_DRIVE_FEEDBACK, self.current, self.duty_cycle, self.bridge_temperature,
                           self.motor_temperature, self.measured_velocity, self.measured_travel,
                           self.driver_fault)

    @classmethod
    def read(cls, r: _Reader) -> DriveFeedback:
        values = r.take(_DRIVE_FEEDBACK)
        return cls(*values[:6], bool(values[6]))


@dataclasses.dataclass(frozen=True)
class Feedback:
    """jackal_msgs/Feedback (MCU→PC, 76 + n bytes): both drivers, temperatures and modes."""

    header: Header
    left: DriveFeedback
    right: DriveFeedback
    pcb_temperature: float = 0.0
    mcu_temperature: float = 0.0
    commanded_mode: int = MODE_NONE
    actual_mode: int = MODE_NONE

    def encode(self) -> bytes:
        return (self.header.encode() + self.left.encode() + self.right.encode()
                + struct.pack("<2f2b", self.pcb_temperature, self.mcu_temperature,
                              self.commanded_mode, self.actual_mode))

    @classmethod
    def decode(cls, payload: bytes) -> Feedback:
        r = _Reader(payload, "jackal_msgs/Feedback")
        header = Header.read(r)
        left, right = DriveFeedback.read(r), DriveFeedback.read(r)
        pcb, mcu, commanded, actual = r.take("<2f2b")
        r.done()
        return cls(header, left, right, pcb, mcu, commanded, actual)


@dataclasses.dataclass(frozen=True)
class Status:
    """jackal_msgs/Status (MCU→PC, 79 + n + h bytes): e-stop loop, rails, currents, energy."""

    header: Header = Header()
    hardware_id: str = ""
    mcu_uptime: tuple[int, int] = (0, 0)  # duration: sec, nsec
    connection_uptime: tuple[int, int] = (0, 0)
    drivers_active: bool = True
    driver_external_stop_present: bool = False
    driver_external_stop_stopped: bool = False
    measured_battery: float = 26.0
    measured_12v: float = 12.0
    measured_5v: float = 5.0
    drive_current: float = 0.0
    user_current: float = 0.0
    computer_current: float = 0.0
    total_current: float = 0.0
    total_current_peak: float = 0.0
    total_power_consumed: float = 0.0  # Wh since power-on

    def encode(self) -> bytes:
        return (self.header.encode() + _string(self.hardware_id)
                + struct.pack("<2i2i3?8fd", *self.mcu_uptime, *self.connection_uptime,
                              self.drivers_active, self.driver_external_stop_present,
                              self.driver_external_stop_stopped, self.measured_battery,
                              self.measured_12v, self.measured_5v, self.drive_current,
                              self.user_current, self.computer_current, self.total_current,
                              self.total_current_peak, self.total_power_consumed))

    @classmethod
    def decode(cls, payload: bytes) -> Status:
        r = _Reader(payload, "jackal_msgs/Status")
        header = Header.read(r)
        hardware_id = r.string()
        v = r.take("<2i2i3?8fd")
        r.done()
        return cls(header, hardware_id, (v[0], v[1]), (v[2], v[3]), bool(v[4]), bool(v[5]), bool(v[6]),
                   *v[7:])


@dataclasses.dataclass(frozen=True)
class TopicSpec:
    """A topic as the Jackal firmware announces it: name, ROS type and md5."""

    name: str
    message_type: str
    md5sum: str


# What the host expects on the link (§2, §5.2).
CMD_DRIVE = TopicSpec("cmd_drive", "jackal_msgs/Drive", MD5_DRIVE)
WIFI_CONNECTED = TopicSpec("wifi_connected", "std_msgs/Bool", MD5_BOOL)
FEEDBACK = TopicSpec("feedback", "jackal_msgs/Feedback", MD5_FEEDBACK)
STATUS = TopicSpec("status", "jackal_msgs/Status", MD5_STATUS)
IMU = TopicSpec("imu/data_raw", "sensor_msgs/Imu", MD5_IMU)
NMEA = TopicSpec("navsat/nmea_sentence", "nmea_msgs/Sentence", MD5_NMEA_SENTENCE)
