"""A ROS 2 node on a Zenoh session, in one of two wire profiles (``retrace.ros2.names``):
``rmw_zenoh`` puts CDR with rmw_zenoh's attachment on its keys and announces the node and each
endpoint with a graph token; ``ros2dds`` (zenoh-bridge-ros2dds) puts plain CDR on the topic
name and announces nothing (the bridge finds the ROS side through DDS).

Received samples are checked like the rest of the bus: an rmw_zenoh sample without a valid
attachment is dropped as rmw_zenoh drops it, undecodable CDR or a value the callback refuses
(:class:`~retrace.ros2.types.Ros2Error`) is counted and logged, never raised into Zenoh.
"""

from __future__ import annotations

import contextlib
import logging
import threading
import time
from collections.abc import Callable
from typing import Any

import zenoh

from retrace.bus.config import BusConfig, build_zenoh_config
from retrace.bus.log_limit import RateLimitedLog
from retrace.bus.session import Counters
from retrace.ros2 import liveliness, names, types
from retrace.ros2.attachment import Attachment, AttachmentError, SequenceTracker, decode_attachment

log = logging.getLogger("retrace.ros2")


def ros2_config(mode: str, connect: tuple[str, ...], listen: tuple[str, ...] = (),
                config_file: str | None = None) -> zenoh.Config:
    """The Zenoh config of a ROS 2 session, apart from retrace's own (no rendezvous, no multicast);
    zenoh.ZError for a malformed endpoint."""
    return build_zenoh_config(BusConfig(mode=mode, connect=connect, listen=listen, config_file=config_file))


def open_ros2_session(mode: str, connect: tuple[str, ...], listen: tuple[str, ...] = (),
                      config_file: str | None = None) -> zenoh.Session:
    """A Zenoh session for the ROS 2 side (see :func:`ros2_config`)."""
    return zenoh.open(ros2_config(mode, connect, listen, config_file))


class Ros2Publisher:
    """Puts one ROS 2 message type on one topic; numbers its samples from 1 like rmw_zenoh."""

    def __init__(self, node: Ros2Node, topic: str, msgtype: str, entity: liveliness.Entity | None,
                 publisher: zenoh.Publisher) -> None:
        self.topic, self.msgtype, self.entity = topic, msgtype, entity
        self.key = str(publisher.key_expr)
        self.gid = entity.gid() if entity is not None else b""
        self._node, self._pub = node, publisher
        self._lock = threading.Lock()
        self._seq = 0

    def put(self, message: Any) -> Attachment | None:
        """Serialize and publish ``message``; the attachment it went with (None: ros2dds)."""
        payload = types.serialize(message)
        with self._lock:  # sequence numbers leave in the order they were taken
            if self.entity is None:
                self._pub.put(payload)
                attached = None
            else:
                self._seq += 1
                attached = Attachment(self._seq, time.time_ns(), self.gid)
                self._pub.put(payload, attachment=attached.encode())
        self._node.counters.add("ros2_published")
        return attached


class Ros2Node:
    """One ROS 2 node (name and namespace) on ``session``; its endpoints live as long as it does."""

    def __init__(self, session: zenoh.Session, counters: Counters, *, profile: str = names.RMW_ZENOH,
                 domain_id: int = 0, namespace: str = "/", node_name: str = "retrace",
                 bridge_namespace: str = "/") -> None:
        if profile not in names.PROFILES:
            raise ValueError(f"wire profile {profile!r} not one of {names.PROFILES}")
        self.session, self.counters, self.profile = session, counters, profile
        self.domain_id, self.bridge_namespace = domain_id, bridge_namespace
        self.namespace = names.namespace(namespace)
        self.zid = str(session.zid())
        self.entity = liveliness.node(domain_id, self.zid, 0, self.namespace, node_name)
        self._keep: list[Any] = []
        self._next_entity_id = 1
        self._limited_log = RateLimitedLog(log)
        self.tokens: list[str] = []
        if profile == names.RMW_ZENOH:
            self._declare_token(self.entity)

    def _declare_token(self, entity: liveliness.Entity) -> None:
        token = entity.token()
        self._keep.append(self.session.liveliness().declare_token(token))
        self.tokens.append(token)

    def _endpoint(self, kind: str, name: str, msgtype: str, qos: liveliness.Qos | None) -> liveliness.Entity | None:
        if self.profile != names.RMW_ZENOH:
            return None
        entity = liveliness.endpoint(self.entity, self._next_entity_id, kind, name, msgtype, qos)
        self._next_entity_id += 1
        self._declare_token(entity)
        return entity

    def key(self, name: str, msgtype: str) -> str:
        """The Zenoh key of fully qualified topic ``name`` under this node's profile."""
        return names.topic_key(self.profile, name, msgtype, self.domain_id, self.bridge_namespace)

    def resolve(self, topic: str) -> str:
        """``topic`` as a fully qualified name in this node's namespace."""
        return names.qualified_name(self.namespace, topic)

    def publisher(self, topic: str, msgtype: str, qos: liveliness.Qos | None = None,
                  express: bool = False) -> Ros2Publisher:
        """A publisher of ``msgtype`` on ``topic`` (relative names are in the node's namespace)."""
        name = self.resolve(topic)
        entity = self._endpoint(liveliness.PUBLISHER, name, msgtype, qos)
        pub = self.session.declare_publisher(self.key(name, msgtype), congestion_control=zenoh.CongestionControl.DROP,
                                             express=express)
        self._keep.append(pub)
        return Ros2Publisher(self, name, msgtype, entity, pub)

    def subscribe(self, topic: str, msgtype: str, callback: Callable[[Any, Attachment | None], None],
                  qos: liveliness.Qos | None = None) -> str:
        """``callback(message, attachment)`` for each valid sample on ``topic``; returns its key.

        Runs on a Zenoh thread. A :class:`~retrace.ros2.types.Ros2Error` from the callback (a
        value it refuses) is counted as ``ros2_rejected`` like undecodable bytes."""
        name = self.resolve(topic)
        self._endpoint(liveliness.SUBSCRIPTION, name, msgtype, qos)
        key = self.key(name, msgtype)
        tracker = SequenceTracker()

        def on_sample(sample: zenoh.Sample) -> None:
            if sample.kind != zenoh.SampleKind.PUT:
                return
            self.counters.add("ros2_received")
            attached = None
            if self.profile == names.RMW_ZENOH:
                if sample.attachment is None:
                    self._refuse("ros2_no_attachment", key, "a sample without rmw_zenoh's attachment")
                    return
                try:
                    attached = decode_attachment(sample.attachment.to_bytes())
                except AttachmentError as exc:
                    self._refuse("ros2_bad_attachment", key, str(exc))
                    return
                missing = tracker.see(attached)
                if missing:
                    self.counters.add("ros2_lost", missing)
            try:
                callback(types.deserialize(sample.payload.to_bytes(), msgtype), attached)
            except types.Ros2Error as exc:
                self._refuse("ros2_rejected", key, str(exc))
            except Exception:
                self.counters.add("callback_errors")
                log.exception("callback for %s failed", key)

        self._keep.append(self.session.declare_subscriber(key, on_sample))
        return key

    def _refuse(self, counter: str, key: str, why: str) -> None:
        self.counters.add(counter)
        self._limited_log.warning(counter + key, "dropped a sample on %s: %s (%s so far: %d)", key, why, counter,
                                  self.counters[counter])

    def close(self) -> None:
        """Undeclare the endpoints and tokens (the session is the caller's)."""
        for declared in reversed(self._keep):
            with contextlib.suppress(Exception):  # a closed session has undeclared them already
                declared.undeclare()
        self._keep.clear()
