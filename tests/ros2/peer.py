"""An independent ROS 2 side for the tests, written from rmw_zenoh's design document (the design note in the
folder of ros2/rmw_zenoh, jazzy branch: "Topic and Service name mapping to Zenoh key expressions",
"Graph Cache", "Publishers") with rosbags' own CDR on a raw zenoh-python session. It uses
nothing of ``retrace.ros2`` or ``retrace.bus``: keys are formatted from the document, hashes are
the values ROS 2 Jazzy ships, attachments are packed byte by byte, tokens are split by hand.
"""

from __future__ import annotations

import dataclasses
import json
import struct
import threading
import time
from typing import Any

import xxhash
import zenoh
from rosbags.typesys import Stores, get_typestore

STORE = get_typestore(Stores.ROS2_JAZZY)

#: RIHS01 hashes as ROS 2 Jazzy installs them (share/<pkg>/msg/<Type>.json, "type_hashes"; the
#: String one is also the design document's example). Quoted from public ROS 2 material; see docs/ros2.md.
PUBLISHED_HASHES = {
    "std_msgs/msg/String": "RIHS01_df668c740482bbd48fb39d76a70dfd4bd59db1288021743503259e948f6b1a18",
    "std_msgs/msg/Bool": "RIHS01_feb91e995ff9ebd09c0cb3d2aed18b11077585839fb5db80193b62d74528f6c9",
    "geometry_msgs/msg/Twist": "RIHS01_9c45bf16fe0983d80e3cfe750d6835843d265a9a6c46bd2e609fcddde6fb8d2a",
    "geometry_msgs/msg/TwistStamped": "RIHS01_5f0fcd4f81d5d06ad9b4c4c63e3ea51b82d6ae4d0558f1d475229b1121db6f64",
    "geometry_msgs/msg/PoseStamped": "RIHS01_10f3786d7d40fd2b54367835614bff85d4ad3b5dab62bf8bca0cc232d73b4cd8",
    "nav_msgs/msg/Odometry": "RIHS01_3cc97dc7fb7502f8714462c526d369e35b603cfc34d946e3f2eda2766dfec6e0",
    "nav_msgs/msg/Path": "RIHS01_1957a5bb3cee5da65c4e52e52b65a93df227efce4c20f8458b36e73066ca334b",
    "sensor_msgs/msg/Image": "RIHS01_d31d41a9a4c4bc8eae9be757b0beed306564f7526c88ea6a4588fb9582527d47",
    "sensor_msgs/msg/CompressedImage": "RIHS01_15640771531571185e2efc8a100baf923961a4d15d5569652e6cb6691e8e371a",
    "sensor_msgs/msg/BatteryState": "RIHS01_4bee5dfce981c98faa6828b868307a0a73f992ed0789f374ee96c8f840e69741",
}
#: "::,10:,:,:,," — reliable, volatile, keep last 10, the rest default (the design document's form).
QOS_KEEP_LAST_10 = "::,10:,:,:,,"


def dds_type(msgtype: str) -> str:
    """``pkg/msg/Name`` → the DDS name the document's examples show (``std_msgs::msg::dds_::String_``)."""
    package, _msg, name = msgtype.split("/")
    return f"{package}::msg::dds_::{name}_"


def data_key(domain: int, topic: str, msgtype: str) -> str:
    """``<domain_id>/<fully_qualified_name>/<type_name>/<type_hash>`` with the published hash."""
    return f"{domain}/{topic.strip('/')}/{dds_type(msgtype)}/{PUBLISHED_HASHES[msgtype]}"


def pack_attachment(sequence: int, stamp_ns: int, gid: bytes) -> bytes:
    """8 bytes sequence number (LE), 8 bytes timestamp (LE), 1 byte GID length (16), 16 bytes GID."""
    assert len(gid) == 16
    return struct.pack("<q", sequence) + struct.pack("<q", stamp_ns) + bytes([16]) + gid


def unpack_attachment(data: bytes) -> tuple[int, int, bytes]:
    """(sequence, timestamp ns, GID) of an attachment of exactly the document's 33 bytes."""
    assert len(data) == 33, f"attachment of {len(data)} B"
    assert data[16] == 16, f"GID length byte {data[16]}"
    return struct.unpack("<q", data[:8])[0], struct.unpack("<q", data[8:16])[0], data[17:]


def token_gid(token: str) -> bytes:
    """rmw_zenoh's GID of an entity: XXH3-128 of its token (low 64 bits first), liveliness_utils.cpp."""
    value = xxhash.xxh3_128_intdigest(token.encode())
    return struct.pack("<QQ", value & (2**64 - 1), value >> 64)


def split_token(key: str) -> dict[str, str]:
    """The fields of a liveliness token, named as in the design document."""
    parts = key.split("/")
    fields = ["admin", "domain_id", "session_id", "node_id", "entity_id", "entity_kind", "mangled_enclave",
              "mangled_namespace", "node_name"]
    if len(parts) > len(fields):
        fields += ["mangled_qualified_name", "type_name", "type_hash", "qos"]
    assert len(parts) == len(fields), f"{key}: {len(parts)} chunks"
    return dict(zip(fields, parts, strict=True))


@dataclasses.dataclass
class Received:
    key: str
    payload: bytes
    attachment: bytes | None
    wall_ns: int

    def message(self, msgtype: str) -> Any:
        assert self.payload[:4] == b"\x00\x01\x00\x00", self.payload[:4].hex()  # CDR little-endian header
        return STORE.deserialize_cdr(self.payload, msgtype)


class Peer:
    """A Zenoh session playing the robot: router (its rmw_zenohd) or client; records what it hears."""

    def __init__(self, endpoint: str, mode: str = "router") -> None:
        config = zenoh.Config()
        config.insert_json5("mode", json.dumps(mode))
        config.insert_json5("scouting/multicast/enabled", "false")
        if mode == "router":
            config.insert_json5("listen/endpoints", json.dumps([endpoint]))
        else:
            config.insert_json5("connect/endpoints", json.dumps([endpoint]))
        self.session = zenoh.open(config)
        self.zid = str(self.session.zid())
        self._keep: list[Any] = []
        self._lock = threading.Lock()
        self.heard: dict[str, list[Received]] = {}
        self._seq: dict[str, int] = {}

    def listen(self, key: str) -> list[Received]:
        """Record every sample on ``key`` (the returned list grows)."""
        got: list[Received] = []
        self.heard[key] = got

        def on_sample(sample: zenoh.Sample) -> None:
            attachment = sample.attachment.to_bytes() if sample.attachment is not None else None
            with self._lock:
                got.append(Received(str(sample.key_expr), sample.payload.to_bytes(), attachment, time.time_ns()))

        self._keep.append(self.session.declare_subscriber(key, on_sample))
        return got

    def snapshot(self, key: str) -> list[Received]:
        with self._lock:
            return list(self.heard[key])

    def announce(self, domain: int, namespace: str, node: str, kind: str = "", topic: str = "",
                 msgtype: str = "", entity_id: int = 0) -> str:
        """Declare a node token, or a publisher/subscription token of that node; the token."""
        ns = namespace.replace("/", "%") or "%"
        prefix = f"@ros2_lv/{domain}/{self.zid}/0/{entity_id if kind else 0}/{kind or 'NN'}/%/{ns}/{node}"
        token = prefix if not kind else (f"{prefix}/{topic.replace('/', '%')}/{dds_type(msgtype)}/"
                                         f"{PUBLISHED_HASHES[msgtype]}/{QOS_KEEP_LAST_10}")
        self._keep.append(self.session.liveliness().declare_token(token))
        return token

    def put(self, key: str, message: Any, gid: bytes | None, attachment: bytes | None = None) -> None:
        """Publish ``message`` as CDR on ``key``; with ``gid``, the next sequence number's attachment."""
        payload = bytes(STORE.serialize_cdr(message, message.__msgtype__))
        if gid is not None and attachment is None:
            self._seq[key] = self._seq.get(key, 0) + 1
            attachment = pack_attachment(self._seq[key], time.time_ns(), gid)
        if attachment is None:
            self.session.put(key, payload)
        else:
            self.session.put(key, payload, attachment=attachment)

    def tokens(self, key_expr: str = "@ros2_lv/**") -> list[str]:
        return sorted(str(r.ok.key_expr) for r in self.session.liveliness().get(key_expr, timeout=2.0)
                      if r.ok is not None)

    def close(self) -> None:
        self._keep.clear()
        self.session.close()


# ------------------------------------------------------------------------------------ messages
def ros_time(stamp_ns: int) -> Any:
    return STORE.types["builtin_interfaces/msg/Time"](sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9)


def header(stamp_ns: int, frame_id: str) -> Any:
    return STORE.types["std_msgs/msg/Header"](stamp=ros_time(stamp_ns), frame_id=frame_id)


def odometry(stamp_ns: int, x: float, y: float, yaw: float, vx: float, omega: float) -> Any:
    """A nav_msgs/Odometry as a ROS 2 Jackal's EKF publishes it (frame odom, child base_link)."""
    import math

    import numpy as np

    T = STORE.types
    point = T["geometry_msgs/msg/Point"](x=x, y=y, z=0.0)
    q = T["geometry_msgs/msg/Quaternion"](x=0.0, y=0.0, z=math.sin(yaw / 2), w=math.cos(yaw / 2))
    vector = T["geometry_msgs/msg/Vector3"]
    twist = T["geometry_msgs/msg/Twist"](linear=vector(x=vx, y=0.0, z=0.0), angular=vector(x=0.0, y=0.0, z=omega))
    return T["nav_msgs/msg/Odometry"](
        header=header(stamp_ns, "odom"), child_frame_id="base_link",
        pose=T["geometry_msgs/msg/PoseWithCovariance"](pose=T["geometry_msgs/msg/Pose"](position=point,
                                                                                         orientation=q),
                                                      covariance=np.zeros(36)),
        twist=T["geometry_msgs/msg/TwistWithCovariance"](twist=twist, covariance=np.zeros(36)))


def twist_stamped(stamp_ns: int, vx: float, omega: float) -> Any:
    T = STORE.types
    vector = T["geometry_msgs/msg/Vector3"]
    twist = T["geometry_msgs/msg/Twist"](linear=vector(x=vx, y=0.0, z=0.0), angular=vector(x=0.0, y=0.0, z=omega))
    return T["geometry_msgs/msg/TwistStamped"](header=header(stamp_ns, "base_link"), twist=twist)


def image(stamp_ns: int, pixels: Any, encoding: str = "rgb8") -> Any:
    """A sensor_msgs/Image of an H×W×3 uint8 array, rows padded by 4 bytes (step > width × 3)."""
    import numpy as np

    height, width = pixels.shape[:2]
    step = width * 3 + 4
    rows = np.zeros((height, step), np.uint8)
    rows[:, : width * 3] = pixels.reshape(height, width * 3)
    return STORE.types["sensor_msgs/msg/Image"](header=header(stamp_ns, "camera"), height=height, width=width,
                                                encoding=encoding, is_bigendian=0, step=step,
                                                data=rows.reshape(-1))
