"""ROS 2 message types by name: construction, CDR bytes, DDS type names and RIHS01 type hashes.

All of it comes from rosbags' typestore of ROS 2 Jazzy (the hashes of the types used here are
the same for Humble, Jazzy and Kilted). A payload is CDR with its 4-byte encapsulation header,
as both rmw_zenoh and DDS put it on the wire.
"""

from __future__ import annotations

import functools
from typing import Any

from rosbags.typesys import Stores, get_typestore
from rosbags.typesys.store import Typestore

TWIST = "geometry_msgs/msg/Twist"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"
POSE_STAMPED = "geometry_msgs/msg/PoseStamped"
ODOMETRY = "nav_msgs/msg/Odometry"
PATH = "nav_msgs/msg/Path"
IMAGE = "sensor_msgs/msg/Image"
COMPRESSED_IMAGE = "sensor_msgs/msg/CompressedImage"
BATTERY_STATE = "sensor_msgs/msg/BatteryState"
BOOL = "std_msgs/msg/Bool"

#: CDR encapsulation identifiers (first two bytes of a payload): big- and little-endian plain CDR.
CDR_BE, CDR_LE = b"\x00\x00", b"\x00\x01"
ENCAPSULATION_BYTES = 4


class Ros2Error(ValueError):
    """Bytes or values that cannot become the ROS 2 message asked for; the text says why."""


@functools.cache
def typestore() -> Typestore:
    """The message definitions of ROS 2 Jazzy."""
    return get_typestore(Stores.ROS2_JAZZY)


def _known(msgtype: str) -> None:
    if msgtype not in typestore().fielddefs:
        raise Ros2Error(f"unknown ROS 2 message type {msgtype!r}")


def dds_type_name(msgtype: str) -> str:
    """``pkg/msg/Name`` → ``pkg::msg::dds_::Name_``, the type name DDS and rmw_zenoh use."""
    package, kind, name = msgtype.split("/")
    return f"{package}::{kind}::dds_::{name}_"


def type_hash(msgtype: str) -> str:
    """The RIHS01 type hash of ``msgtype`` (REP 2011), e.g. ``RIHS01_df668c74…`` for String."""
    _known(msgtype)
    return typestore().hash_rihs01(msgtype)


def msgdef(msgtype: str) -> str:
    """The ``ros2msg`` text of ``msgtype`` with its dependencies (an MCAP schema)."""
    _known(msgtype)
    return typestore().generate_msgdef(msgtype, ros_version=2)[0]


def new(msgtype: str, **fields: Any) -> Any:
    """A message object of ``msgtype`` with ``fields``."""
    _known(msgtype)
    return typestore().types[msgtype](**fields)


def serialize(message: Any) -> bytes:
    """``message`` as little-endian CDR, encapsulation header included."""
    return bytes(typestore().serialize_cdr(message, message.__msgtype__))


def deserialize(payload: bytes | bytearray | memoryview, msgtype: str) -> Any:
    """CDR bytes (with their encapsulation header) → a ``msgtype`` object; Ros2Error otherwise."""
    _known(msgtype)
    data = bytes(payload)
    if len(data) < ENCAPSULATION_BYTES or data[:2] not in (CDR_BE, CDR_LE):
        raise Ros2Error(f"{msgtype}: not plain CDR (encapsulation {data[:4].hex() or 'missing'})")
    try:
        return typestore().deserialize_cdr(data, msgtype)
    except Exception as exc:  # rosbags raises several unrelated types on truncated or garbled bytes
        raise Ros2Error(f"{msgtype}: malformed CDR ({type(exc).__name__}: {exc})") from None
