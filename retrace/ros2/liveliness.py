"""rmw_zenoh's graph tokens: the liveliness keys that make a node, its publishers and its
subscriptions appear in ``ros2 node list`` / ``ros2 topic list``, and the GIDs derived from them.

Node: ``@ros2_lv/<domain>/<zid>/<node id>/<node id>/NN/<enclave>/<namespace>/<node name>``.
Publisher (``MP``) or subscription (``MS``): ``@ros2_lv/<domain>/<zid>/<node id>/<entity id>/<kind>/
<enclave>/<namespace>/<node name>/<topic>/<DDS type>/<type hash>/<qos>``. Names are "mangled":
each ``/`` becomes ``%``. The QoS chunk lists reliability, durability, history and depth, deadline,
lifespan and liveliness, leaving empty every value equal to rmw_zenoh's default.
"""

from __future__ import annotations

import dataclasses

import xxhash

from retrace.ros2 import types

ADMIN_SPACE = "@ros2_lv"
NODE, PUBLISHER, SUBSCRIPTION, SERVICE, CLIENT = "NN", "MP", "MS", "SS", "SC"
KINDS = (NODE, PUBLISHER, SUBSCRIPTION, SERVICE, CLIENT)

# rmw/types.h enum values as they appear in the QoS chunk.
RELIABLE, BEST_EFFORT = 1, 2
TRANSIENT_LOCAL, VOLATILE = 1, 2
KEEP_LAST, KEEP_ALL = 1, 2
#: rmw_zenoh's defaults (qos.cpp): reliable, volatile, keep last 42, everything else infinite/automatic.
DEFAULT_RELIABILITY, DEFAULT_DURABILITY, DEFAULT_HISTORY, DEFAULT_DEPTH = RELIABLE, VOLATILE, KEEP_LAST, 42

_NODE_PARTS, _ENDPOINT_PARTS = 9, 13


class LivelinessError(ValueError):
    """A key that is not an rmw_zenoh graph token; the text says why."""


def mangle(name: str) -> str:
    """``/`` → ``%`` (a token chunk cannot hold a slash)."""
    return name.replace("/", "%")


def demangle(chunk: str) -> str:
    """``%`` → ``/``."""
    return chunk.replace("%", "/")


@dataclasses.dataclass(frozen=True)
class Qos:
    """The QoS of an endpoint; None for a value left at rmw_zenoh's default (written empty)."""

    reliability: int = RELIABLE
    durability: int = VOLATILE
    history: int = KEEP_LAST
    depth: int = 10
    deadline: tuple[int | None, int | None] = (None, None)  # (s, ns)
    lifespan: tuple[int | None, int | None] = (None, None)
    liveliness: int | None = None
    lease: tuple[int | None, int | None] = (None, None)

    def keyexpr(self) -> str:
        """The QoS chunk, e.g. ``::,10:,:,:,,`` for reliable, volatile, keep last 10."""

        def value(v: int | None, default: int | None = None) -> str:
            return "" if v is None or v == default else str(v)

        return ":".join((
            value(self.reliability, DEFAULT_RELIABILITY),
            value(self.durability, DEFAULT_DURABILITY),
            f"{value(self.history, DEFAULT_HISTORY)},{value(self.depth, DEFAULT_DEPTH)}",
            ",".join(value(v) for v in self.deadline),
            ",".join(value(v) for v in self.lifespan),
            ",".join((value(self.liveliness), *(value(v) for v in self.lease))),
        ))

    @classmethod
    def parse(cls, chunk: str) -> Qos:
        """The QoS of a chunk (empty values are rmw_zenoh's defaults); LivelinessError if malformed."""
        parts = chunk.split(":")
        if len(parts) != 6:
            raise LivelinessError(f"QoS {chunk!r}: {len(parts)} parts separated by ':', not 6")
        groups = [p.split(",") for p in parts]
        if [len(g) for g in groups] != [1, 1, 2, 2, 2, 3]:
            raise LivelinessError(f"QoS {chunk!r}: wrong number of ',' fields")

        def number(text: str, default: int | None = None) -> int | None:
            if not text:
                return default
            if not text.isdigit():
                raise LivelinessError(f"QoS {chunk!r}: {text!r} is not a number")
            return int(text)

        reliability = number(groups[0][0], DEFAULT_RELIABILITY)
        durability = number(groups[1][0], DEFAULT_DURABILITY)
        history = number(groups[2][0], DEFAULT_HISTORY)
        depth = number(groups[2][1], DEFAULT_DEPTH)
        assert reliability is not None and durability is not None and history is not None and depth is not None
        return cls(reliability, durability, history, depth,
                   (number(groups[3][0]), number(groups[3][1])), (number(groups[4][0]), number(groups[4][1])),
                   number(groups[5][0]), (number(groups[5][1]), number(groups[5][2])))


@dataclasses.dataclass(frozen=True)
class Entity:
    """A node (kind ``NN``) or one of its endpoints, as its graph token describes it."""

    domain_id: int
    zid: str
    node_id: int
    entity_id: int
    kind: str
    namespace: str
    node_name: str
    enclave: str = "/"
    topic: str | None = None  # fully qualified
    type_name: str | None = None  # DDS type name
    type_hash: str | None = None
    qos: Qos | None = None

    def token(self) -> str:
        """The liveliness key of this entity."""
        chunks = [ADMIN_SPACE, str(self.domain_id), self.zid, str(self.node_id), str(self.entity_id), self.kind,
                  mangle(self.enclave), mangle(self.namespace), mangle(self.node_name)]
        if self.kind != NODE:
            if self.topic is None or self.type_name is None or self.type_hash is None or self.qos is None:
                raise LivelinessError(f"a {self.kind} token needs a topic, type, hash and QoS")
            chunks += [mangle(self.topic), mangle(self.type_name), mangle(self.type_hash), self.qos.keyexpr()]
        return "/".join(chunks)

    def gid(self) -> bytes:
        """rmw_zenoh's GID of this entity: XXH3-128 of its token, low then high 64 bits, little-endian."""
        return xxhash.xxh3_128_intdigest(self.token().encode()).to_bytes(16, "little")

    @property
    def msgtype(self) -> str | None:
        """The ROS type (``pkg/msg/Name``) of the endpoint's DDS type name (None for a node or a foreign name)."""
        parts = (self.type_name or "").split("::")
        if len(parts) != 4 or parts[2] != "dds_":
            return None
        package, kind, _dds, name = parts
        return f"{package}/{kind}/{name.removesuffix('_')}"


def node(domain_id: int, zid: str, node_id: int, namespace: str, name: str) -> Entity:
    """A node entity (``namespace`` absolute, e.g. ``/j100_0001`` or ``/``)."""
    return Entity(domain_id, zid, node_id, node_id, NODE, namespace, name)


def endpoint(owner: Entity, entity_id: int, kind: str, topic: str, msgtype: str, qos: Qos | None = None) -> Entity:
    """A publisher or subscription of ``owner`` on fully qualified ``topic``."""
    if kind not in (PUBLISHER, SUBSCRIPTION):
        raise LivelinessError(f"endpoint kind {kind!r} is not {PUBLISHER} or {SUBSCRIPTION}")
    return dataclasses.replace(owner, entity_id=entity_id, kind=kind, topic=topic,
                               type_name=types.dds_type_name(msgtype), type_hash=types.type_hash(msgtype),
                               qos=qos or Qos())


def parse_token(key: str) -> Entity:
    """The entity a graph token describes; LivelinessError for anything else."""
    parts = key.split("/")
    if len(parts) < _NODE_PARTS or any(not p for p in parts):
        raise LivelinessError(f"{key!r}: not {_NODE_PARTS} or {_ENDPOINT_PARTS} non-empty chunks")
    if parts[0] != ADMIN_SPACE:
        raise LivelinessError(f"{key!r}: not under {ADMIN_SPACE}")
    kind = parts[5]
    if kind not in KINDS:
        raise LivelinessError(f"{key!r}: entity kind {kind!r} not one of {KINDS}")
    expected = _NODE_PARTS if kind == NODE else _ENDPOINT_PARTS
    if len(parts) != expected:
        raise LivelinessError(f"{key!r}: a {kind} token has {expected} chunks, this one {len(parts)}")
    try:
        domain_id, node_id, entity_id = int(parts[1]), int(parts[3]), int(parts[4])
    except ValueError:
        raise LivelinessError(f"{key!r}: domain, node and entity ids must be numbers") from None
    entity = Entity(domain_id, parts[2], node_id, entity_id, kind, demangle(parts[7]), demangle(parts[8]),
                    demangle(parts[6]))
    if kind == NODE:
        return entity
    return dataclasses.replace(entity, topic=demangle(parts[9]), type_name=demangle(parts[10]),
                               type_hash=demangle(parts[11]), qos=Qos.parse(parts[12]))
