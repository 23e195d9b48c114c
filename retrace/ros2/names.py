"""ROS 2 names and the Zenoh keys they travel on, for the two wire profiles.

* ``rmw_zenoh`` (ROS 2 Jazzy and later): ``<domain>/<fully qualified name without the leading
  slash>/<DDS type name>/<RIHS01 type hash>``, e.g. ``0/j100_0001/cmd_vel/geometry_msgs::msg::
  dds_::TwistStamped_/RIHS01_5f0f…``.
* ``ros2dds`` (zenoh-bridge-ros2dds, e.g. on Humble): the name without its leading slash, under
  the bridge's own ``namespace`` setting if it has one: ``j100_0001/cmd_vel``.
"""

from __future__ import annotations

import re

from retrace.ros2 import types

RMW_ZENOH = "rmw_zenoh"
ROS2DDS = "ros2dds"
PROFILES = (RMW_ZENOH, ROS2DDS)

#: A name token of ROS 2 (letters, digits, underscores; not starting with a digit).
_TOKEN = re.compile(r"^[A-Za-z_][A-Za-z0-9_]*$")


def _tokens(name: str, what: str) -> list[str]:
    parts = [p for p in name.strip("/").split("/") if p] if name.strip("/") else []
    if "//" in name or any(not _TOKEN.match(p) for p in parts):
        raise ValueError(f"{what} {name!r}: use letters, digits and _ between single slashes")
    return parts


def namespace(text: str) -> str:
    """A node namespace in its absolute form: ``""``/``"/"`` → ``"/"``, ``j100_0001`` → ``/j100_0001``."""
    return "/" + "/".join(_tokens(text, "namespace"))


def qualified_name(ns: str, topic: str) -> str:
    """The fully qualified name of ``topic`` in namespace ``ns`` (an absolute topic stays as it is)."""
    parts = _tokens(topic, "topic")
    if not parts:
        raise ValueError("a topic name cannot be empty")
    if topic.startswith("/"):
        return "/" + "/".join(parts)
    return "/" + "/".join([*_tokens(ns, "namespace"), *parts])


def rmw_zenoh_key(domain_id: int, name: str, msgtype: str) -> str:
    """rmw_zenoh's data key of topic ``name`` (fully qualified) carrying ``msgtype``."""
    if not 0 <= domain_id <= 232:
        raise ValueError(f"ROS domain id {domain_id} out of range 0…232")
    return f"{domain_id}/{name.strip('/')}/{types.dds_type_name(msgtype)}/{types.type_hash(msgtype)}"


def ros2dds_key(name: str, bridge_namespace: str = "/") -> str:
    """zenoh-bridge-ros2dds's key of topic ``name`` under the bridge's ``namespace`` setting."""
    prefix = namespace(bridge_namespace).strip("/")
    return f"{prefix}/{name.strip('/')}" if prefix else name.strip("/")


def topic_key(profile: str, name: str, msgtype: str, domain_id: int = 0, bridge_namespace: str = "/") -> str:
    """The key of topic ``name`` under ``profile``."""
    if profile == RMW_ZENOH:
        return rmw_zenoh_key(domain_id, name, msgtype)
    if profile == ROS2DDS:
        return ros2dds_key(name, bridge_namespace)
    raise ValueError(f"wire profile {profile!r} not one of {PROFILES}")
