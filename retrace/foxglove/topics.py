"""Foxglove topic and frame names (shared by the bridge and the layout).

A retrace stream ``camera/image`` becomes the Foxglove topic ``/camera/image``: topics carry no
robot name, so one layout fits every namespace.
"""

from __future__ import annotations

WORLD, ODOM, BASE_LINK, ROUTE = "world", "odom", "base_link", "route"

TF = "/tf"
LOG = "/log"
ROUTE_KEYFRAMES = "/route/keyframes"
ROUTE_SCENE = "/route/scene"
MATCHED_KEYFRAME_IMAGE = "/route/matched_keyframe"
BELIEF_POSE = "/planner/belief/pose"
#: Topics sent again to a viewer that subscribes late (they change rarely or never).
LATCHED = (ROUTE_KEYFRAMES, ROUTE_SCENE)


def topic(stream: str) -> str:
    """The Foxglove topic of a retrace stream (relative key)."""
    return "/" + stream.lstrip("/")


def pose_topic(stream: str) -> str:
    """The PoseInFrame topic of a pose-carrying stream (``/odom/pose``)."""
    return topic(stream) + "/pose"


def path_topic(stream: str) -> str:
    """The PosesInFrame trail of a pose-carrying stream (``/odom/path``)."""
    return topic(stream) + "/path"
