"""Every message retrace puts on the wire, defined once: fields, SI units, schema version, codec.

Each message is a frozen dataclass. ``encode`` turns it into a msgpack map that carries its own
envelope (``type``, ``v``, ``seq``, ``stamp_ns``, ``frame_id``) so that an MCAP recording, which keeps
only payload bytes, replays with everything a receiver needs. ``decode`` is strict: a payload of
the wrong type, a missing field, a wrong schema version, a non-finite number or an oversized
payload raises :class:`MessageError` with a one-line reason, never a half-built message.

Units are in the field names where they are not obvious (``_m``, ``_rad``, ``_mps``, ``_radps``).
Evolution: adding a field with a default keeps ``v``; renaming or changing meaning bumps it.
"""

from __future__ import annotations

import dataclasses
import functools
import math
import types
import typing
from collections.abc import Callable
from typing import Any, ClassVar, TypeVar

import msgpack

M = TypeVar("M", bound="Message")

#: Payload limits in bytes: small control messages stay small; images may be big.
SMALL_PAYLOAD_BYTES = 64 * 1024
IMAGE_PAYLOAD_BYTES = 16 * 1024 * 1024


class MessageError(ValueError):
    """A payload that cannot become a message; the text says why in one line."""


@dataclasses.dataclass(frozen=True)
class Message:
    """Envelope common to every message: sequence number, stamp and frame."""

    SCHEMA: ClassVar[str] = ""
    VERSION: ClassVar[int] = 1
    MAX_BYTES: ClassVar[int] = SMALL_PAYLOAD_BYTES
    _FIELDS: ClassVar[tuple[tuple[str, Any, bool], ...]] = ()

    seq: int
    stamp_ns: int
    frame_id: str

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        if not cls.SCHEMA:
            cls.SCHEMA = f"retrace.{cls.__name__}"

    @classmethod
    def schema_name(cls) -> str:
        """Name and version as used in the Zenoh encoding string and MCAP schema name."""
        return f"{cls.SCHEMA}/{cls.VERSION}"

    @classmethod
    def fields_spec(cls) -> tuple[tuple[str, Any, bool], ...]:
        """(name, type, required) for every field, resolved once per class."""
        if "_FIELDS_RESOLVED" not in cls.__dict__:
            hints = typing.get_type_hints(cls)
            spec = []
            for f in dataclasses.fields(cls):
                required = f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
                spec.append((f.name, hints[f.name], required))
            cls._FIELDS_RESOLVED = tuple(spec)  # type: ignore[attr-defined]
        return cls._FIELDS_RESOLVED  # type: ignore[attr-defined]

    @classmethod
    def field_checks(cls) -> tuple[tuple[str, Callable[[str, Any], Any], bool], ...]:
        """(name, validator, required) for every field, built once per class."""
        if "_CHECKS" not in cls.__dict__:
            cls._CHECKS = tuple((name, _checker(tp), required)  # type: ignore[attr-defined]
                                for name, tp, required in cls.fields_spec())
        return cls._CHECKS  # type: ignore[attr-defined]

    def check(self) -> None:
        """Raise MessageError if fields are individually valid but inconsistent (override)."""

    def to_dict(self) -> dict[str, Any]:
        """The message as a plain dict of its fields (tuples stay tuples)."""
        return {name: getattr(self, name) for name, _, _ in self.fields_spec()}


def _type_error(name: str, expected: str, value: Any) -> MessageError:
    return MessageError(f"field {name!r}: expected {expected}, got {type(value).__name__}")


def _check_float(name: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _type_error(name, "a number", value)
    value = float(value)
    if not math.isfinite(value):
        raise MessageError(f"field {name!r}: {value} is not finite")
    return value


def _check_int(name: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise _type_error(name, "an integer", value)
    return value


def _check_bool(name: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise _type_error(name, "a boolean", value)
    return value


def _check_str(name: str, value: Any) -> str:
    if not isinstance(value, str):
        raise _type_error(name, "a string", value)
    return value


def _check_bytes(name: str, value: Any) -> bytes:
    if isinstance(value, (bytearray, memoryview)):
        value = bytes(value)
    if not isinstance(value, bytes):
        raise _type_error(name, "bytes", value)
    return value


_SCALAR_CHECKERS: dict[Any, Callable[[str, Any], Any]] = {
    float: _check_float, int: _check_int, bool: _check_bool, str: _check_str, bytes: _check_bytes,
}


@functools.cache
def _checker(tp: Any) -> Callable[[str, Any], Any]:
    """The validator of one annotation, built once per type (decoding is on every message's path)."""
    if tp in _SCALAR_CHECKERS:
        return _SCALAR_CHECKERS[tp]
    origin = typing.get_origin(tp)
    if origin is tuple:
        (item_tp, _ellipsis) = typing.get_args(tp)
        item = _checker(item_tp)

        def check_tuple(name: str, value: Any) -> tuple:
            if not isinstance(value, (list, tuple)):
                raise _type_error(name, "a list", value)
            return tuple(item(f"{name}[{i}]", v) for i, v in enumerate(value))
        return check_tuple
    if origin is dict:
        key_check, value_check = (_checker(t) for t in typing.get_args(tp))

        def check_dict(name: str, value: Any) -> dict:
            if not isinstance(value, dict):
                raise _type_error(name, "a map", value)
            return {key_check(f"{name} key", k): value_check(f"{name}[{k!r}]", v) for k, v in value.items()}
        return check_dict
    if origin in (typing.Union, types.UnionType):
        options = typing.get_args(tp)
        optional = type(None) in options
        checks = [_checker(option) for option in options if option is not type(None)]

        def check_union(name: str, value: Any) -> Any:
            if value is None and optional:
                return None
            errors = []
            for check in checks:
                try:
                    return check(name, value)
                except MessageError as exc:
                    errors.append(str(exc))
            raise MessageError(errors[0] if errors else f"field {name!r}: invalid value")
        return check_union
    raise TypeError(f"unsupported field type {tp!r}")  # a programming error


def validate(message: M) -> M:
    """Check a message built in code against its schema (same rules as decode); return it."""
    for name, check, _ in message.field_checks():
        check(name, getattr(message, name))
    message.check()
    return message


def encode(message: Message) -> bytes:
    """Message → msgpack bytes, envelope included. Refuses NaN/inf and oversize, like decode."""
    body: dict[str, Any] = {"type": message.SCHEMA, "v": message.VERSION}
    for name, check, _ in message.field_checks():
        body[name] = check(name, getattr(message, name))
    message.check()
    payload = msgpack.packb(body, use_bin_type=True)
    if len(payload) > message.MAX_BYTES:
        raise MessageError(f"{message.SCHEMA}: payload of {len(payload)} B exceeds {message.MAX_BYTES} B")
    return payload


def decode(cls: type[M], payload: bytes | bytearray | memoryview) -> M:
    """msgpack bytes → a validated message of ``cls``; raises MessageError with the reason."""
    if len(payload) > cls.MAX_BYTES:
        raise MessageError(f"{cls.SCHEMA}: payload of {len(payload)} B exceeds {cls.MAX_BYTES} B")
    try:
        body = msgpack.unpackb(payload, raw=False, strict_map_key=True)
    except Exception as exc:  # msgpack raises several unrelated exception types
        raise MessageError(f"{cls.SCHEMA}: not msgpack ({type(exc).__name__}: {exc})") from None
    if not isinstance(body, dict):
        raise MessageError(f"{cls.SCHEMA}: expected a map, got {type(body).__name__}")
    kind = body.get("type")
    if kind != cls.SCHEMA:
        raise MessageError(f"expected a {cls.SCHEMA}, got type {kind!r}")
    version = body.get("v")
    if version != cls.VERSION:
        raise MessageError(f"{cls.SCHEMA}: schema version {version!r}, this build reads {cls.VERSION}")
    values: dict[str, Any] = {}
    for name, check, required in cls.field_checks():
        if name not in body:
            if required:
                raise MessageError(f"{cls.SCHEMA}: missing field {name!r}")
            continue
        try:
            values[name] = check(name, body[name])
        except MessageError as exc:
            raise MessageError(f"{cls.SCHEMA}: {exc}") from None
    message = cls(**values)
    try:
        message.check()
    except MessageError as exc:
        raise MessageError(f"{cls.SCHEMA}: {exc}") from None
    return message


def peek_envelope(payload: bytes | bytearray | memoryview) -> tuple[int, int] | None:
    """``(seq, stamp_ns)`` of a payload without validating the rest; None if it has none (cheap:
    for matching outputs to inputs, not for trusting them)."""
    try:
        body = msgpack.unpackb(payload, raw=False)
    except Exception:
        return None
    if not isinstance(body, dict):
        return None
    seq, stamp = body.get("seq"), body.get("stamp_ns")
    if type(seq) is not int or type(stamp) is not int:
        return None
    return seq, stamp


def peek_type(payload: bytes | bytearray | memoryview) -> str | None:
    """The ``type`` of a payload without validating it (for recorders, echo); None if unreadable."""
    try:
        body = msgpack.unpackb(payload, raw=False)
    except Exception:
        return None
    kind = body.get("type") if isinstance(body, dict) else None
    return kind if isinstance(kind, str) else None


# --------------------------------------------------------------------------------------------
# Sensors
# --------------------------------------------------------------------------------------------

IMAGE_ENCODINGS = {"mono8": 1, "bgr8": 3, "jpeg": 0}


@dataclasses.dataclass(frozen=True)
class Image(Message):
    """A camera frame: raw ``mono8``/``bgr8`` rows (no padding) or a ``jpeg`` byte stream."""

    MAX_BYTES: ClassVar[int] = IMAGE_PAYLOAD_BYTES

    width: int
    height: int
    encoding: str
    data: bytes
    # The camera's settings for the planner: horizontal field of view (0: not known) and the
    # fractions of rows to drop at the top and bottom before comparing frames.
    fov_deg: float = 0.0
    crop_top: float = 0.0
    crop_bottom: float = 0.0

    def check(self) -> None:
        if not (0 <= self.crop_top < 1 and 0 <= self.crop_bottom < 1 and self.crop_top + self.crop_bottom < 1):
            raise MessageError(f"image crop {self.crop_top}/{self.crop_bottom} leaves no rows")
        if not 0 <= self.fov_deg < 360:
            raise MessageError(f"image fov_deg {self.fov_deg} out of range")
        if self.encoding not in IMAGE_ENCODINGS:
            raise MessageError(f"image encoding {self.encoding!r} not one of {sorted(IMAGE_ENCODINGS)}")
        if not (0 < self.width <= 8192 and 0 < self.height <= 8192):
            raise MessageError(f"image size {self.width}x{self.height} out of range")
        channels = IMAGE_ENCODINGS[self.encoding]
        if channels and len(self.data) != self.width * self.height * channels:
            raise MessageError(
                f"{self.encoding} image {self.width}x{self.height} needs "
                f"{self.width * self.height * channels} B, got {len(self.data)}"
            )


@dataclasses.dataclass(frozen=True)
class WheelOdometry(Message):
    """Pose integrated from wheel travel in the ``odom`` frame, body velocities, per-wheel state."""

    x_m: float
    y_m: float
    yaw_rad: float
    vx_mps: float
    omega_radps: float
    left_travel_m: float
    right_travel_m: float
    left_speed_mps: float
    right_speed_mps: float


@dataclasses.dataclass(frozen=True)
class GroundTruth(Message):
    """The simulated robot's true pose and body velocities in the ``world`` frame."""

    x_m: float
    y_m: float
    yaw_rad: float
    vx_mps: float
    vy_mps: float
    omega_radps: float
    terrain: str = ""


@dataclasses.dataclass(frozen=True)
class Clock(Message):
    """Simulated (or replayed) time; ``stamp_ns`` is "now". ``rate`` is the real-time factor the
    clock runs at between messages; 0 means it moves only with the messages (lockstep, or as fast
    as possible), so no process runs its clock on past the newest stamp."""

    rate: float = 1.0


#: ``Pace.hold_ns`` of a participant that holds nothing.
NO_HOLD_NS = 2**63 - 1


@dataclasses.dataclass(frozen=True)
class Pace(Message):
    """A lockstep participant's word to the simulator (``sim/pace``): how far sim time may go.

    ``hold_ns``: the simulator does not step past this time on this participant's account (the
    camera's next frame; NO_HOLD_NS for none). ``sent_ns``: the stamp of the newest message it
    published on ``sent_key`` (the camera's last frame on ``camera/image``). ``handled_ns``: the
    stamp of the newest input on ``upstream`` it has finished with; the simulator does not step
    more than ``window_ns`` past anything sent on ``upstream`` until it is handled (``upstream``
    "sim": the MCU's odometry, which the driver handles by writing the command that answers it).
    ``leaving``: stop waiting for me.
    """

    participant: str
    hold_ns: int = NO_HOLD_NS
    sent_key: str = ""
    sent_ns: int = 0
    upstream: str = ""
    handled_ns: int = 0
    window_ns: int = 0
    leaving: bool = False

    def check(self) -> None:
        if min(self.hold_ns, self.sent_ns, self.handled_ns, self.window_ns) < 0:
            raise MessageError("pace times must not be negative")


# --------------------------------------------------------------------------------------------
# Commands and robot state
# --------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class VelocityCommand(Message):
    """Body-frame velocity command and the controller (or layer) that produced it."""

    vx_mps: float
    omega_radps: float
    source: str

    def check(self) -> None:
        if abs(self.vx_mps) > 10.0 or abs(self.omega_radps) > 20.0:
            raise MessageError(f"absurd command vx={self.vx_mps} m/s omega={self.omega_radps} rad/s")


@dataclasses.dataclass(frozen=True)
class ActiveController(Message):
    """Which controller the selection layer forwards to the driver ("" = none) and why."""

    name: str
    reason: str = ""


@dataclasses.dataclass(frozen=True)
class RobotStatus(Message):
    """Driver's view of the base: e-stop, drive mode, battery, faults, link state."""

    estop: bool
    mode: str
    battery_v: float
    faults: tuple[str, ...] = ()
    mcu_connected: bool = True
    watchdog_tripped: bool = False


# --------------------------------------------------------------------------------------------
# Planner
# --------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Reference(Message):
    """A sample of the desired trajectory for the controller, in the ``odom`` frame.

    Desired pose (x, y, θ), desired linear and angular speed and their time derivatives, with
    the route position it came from. ``stop`` asks controllers to command zero (lost/finished).
    """

    x_m: float
    y_m: float
    yaw_rad: float
    vx_mps: float
    omega_radps: float
    ax_mps2: float
    alpha_radps2: float
    route_index: int
    progress: float
    stop: bool = False


FRAME_HANDLINGS = ("judged", "ignored", "skipped")


@dataclasses.dataclass(frozen=True)
class Correction(Message):
    """One frame's image corrections: heading, along-path and sideways (the offset filter's; 0
    without it, and absent from older recordings), with the evidence behind them."""

    heading_correction_rad: float
    along_path_correction_m: float
    matched_keyframe: int
    keyframe_indices: tuple[int, ...]
    offsets_px: tuple[int, ...]
    correlations: tuple[float, ...]
    lateral_correction_m: float = 0.0  # > 0: the belief moved left
    #: "judged" (the localiser used it), "ignored: why" (it could not: finished, no odometry yet…)
    #: or "skipped: why" (never given to it: the planner fell behind)
    handling: str = "judged"
    #: 0: taken in stamp order (once odometry ``window`` past the frame's stamp had come); else the
    #: frame arrived late and was taken right after the odometry stamped this
    late_after_odom_ns: int = 0
    # Where the planner believes the robot is after this frame: its position along the route in
    # keyframes (segment + fraction; -1: unknown, older recordings) and the taught route's frame
    # in the odometry frame (the pose of the route's origin in ``odom``), for drawing the route.
    belief_lambda: float = -1.0
    route_x_m: float = 0.0
    route_y_m: float = 0.0
    route_yaw_rad: float = 0.0

    def check(self) -> None:
        if not self.handling.startswith(FRAME_HANDLINGS):
            raise MessageError(f"frame handling {self.handling!r} is not one of {FRAME_HANDLINGS}")
        n = len(self.keyframe_indices)
        if len(self.offsets_px) != n or len(self.correlations) != n:
            raise MessageError("keyframe_indices, offsets_px and correlations differ in length")


PLANNER_STATES = ("idle", "teaching", "repeating", "lost", "finished")


@dataclasses.dataclass(frozen=True)
class PlannerSetup(Message):
    """What a repeating planner runs with (``planner/setup``, at start and every few seconds), so
    that ``retrace replay REC --check`` can start the same planner: the route folder, a digest of
    its content, and every planner setting (as given to ``retrace repeat --config``)."""

    route: str
    route_sha256: str
    settings_toml: str
    loop: bool = False


@dataclasses.dataclass(frozen=True)
class PlannerState(Message):
    """The planner's mode, sent on change: idle, teaching, repeating, lost or finished."""

    state: str
    route: str = ""
    reason: str = ""
    keyframe_index: int = -1
    keyframe_count: int = 0

    def check(self) -> None:
        if self.state not in PLANNER_STATES:
            raise MessageError(f"planner state {self.state!r} not one of {PLANNER_STATES}")


# --------------------------------------------------------------------------------------------
# Diagnostics and services
# --------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class Ping(Message):
    """Round-trip probe; ``padding`` sizes the payload for throughput runs."""

    padding: bytes = b""


@dataclasses.dataclass(frozen=True)
class Pong(Message):
    """Answer to a Ping: its sequence number and stamp echoed back."""

    ping_seq: int
    ping_stamp_ns: int


@dataclasses.dataclass(frozen=True)
class ProcessStatus(Message):
    """A process's answer to a status request: identity, state, message counters."""

    kind: str
    name: str
    instance: str
    pid: int
    host: str
    started_ns: int
    state: str
    counters: dict[str, int]
    info: dict[str, str] = dataclasses.field(default_factory=dict)


@dataclasses.dataclass(frozen=True)
class ServiceReply(Message):
    """Answer to a command request: accepted or refused, with the reason and any values."""

    ok: bool
    message: str
    values: dict[str, str] = dataclasses.field(default_factory=dict)


LOG_LEVELS = ("DEBUG", "INFO", "WARNING", "ERROR", "CRITICAL")


@dataclasses.dataclass(frozen=True)
class LogRecord(Message):
    """One line of a process's log, as it also went to the process's stderr: level, the logger
    (``retrace.planner``), the process (``planner/repeat``) and the text. Stamped on the process clock."""

    level: str
    logger: str
    process: str
    text: str

    def check(self) -> None:
        if self.level not in LOG_LEVELS:
            raise MessageError(f"log level {self.level!r} not one of {LOG_LEVELS}")


#: Every message type by schema name, for recorders, echo and replay.
MESSAGE_TYPES: dict[str, type[Message]] = {
    cls.SCHEMA: cls
    for cls in (
        Image, WheelOdometry, GroundTruth, Clock, Pace, VelocityCommand, ActiveController, RobotStatus,
        Reference, Correction, PlannerState, PlannerSetup, Ping, Pong, ProcessStatus, ServiceReply, LogRecord,
    )
}


def decode_any(payload: bytes | bytearray | memoryview) -> Message:
    """Decode a payload of any known type (by its ``type`` field); MessageError otherwise."""
    kind = peek_type(payload)
    cls = MESSAGE_TYPES.get(kind or "")
    if cls is None:
        raise MessageError(f"unknown message type {kind!r}")
    return decode(cls, payload)
